"""Verdicts over many seeds: the statistical rules at given counts, ``hil run --seeds`` end to end (exit codes,
the worst seed's command reproducing its recording, the same results on 1 and 2 workers), the pooled NIS
test, noise-robust step-response checks, acceptance syntax errors, and the default scenario over 10 seeds."""

from __future__ import annotations

import hashlib
import json
import math
import re
import shlex
import xml.etree.ElementTree as ET
from pathlib import Path

import msgspec
import numpy as np
import pytest
from scipy.stats import chi2

from hil.checks import ArrayStore, CheckResult, evaluate
from hil.checks.acceptance import Acceptance
from hil.checks.consistency import Pooled, pooled_test
from hil.checks.montecarlo import FAIL, INCONCLUSIVE, PASS, judge, overall
from hil.checks.spec import Check
from hil.scenario.errors import ScenarioError
from hil.scenario.loader import load
from hil.sweep.grid import parse_seeds
from tests.conftest import ROOT, hil_cli
from tests.test_sweep import NOISY


def _check(**kw) -> Check:
    return msgspec.convert({"kind": "settling_time", "signal": "p/y", "target": 1.0, "max": "0.4s", **kw}, Check)


def _results(values: list[float], limit: float = 0.4) -> list[CheckResult]:
    return [CheckResult(name="c", kind="settling_time", signal="p/y", passed=v <= limit, value=v, limit="<= 0.4 s",
                        unit="s", message="") for v in values]


def _judge(values, **rule):
    check = _check(**({"acceptance": rule} if rule else {}))
    return judge(check, list(range(1, len(values) + 1)), _results(values))


# --- the verdict logic -------------------------------------------------------------------------------


def test_default_rule_passes_only_when_every_seed_passes():
    assert _judge([0.1] * 50).verdict == PASS
    v = _judge([0.1] * 49 + [0.5])
    assert v.verdict == FAIL and v.passed == 49 and v.worst_seed == 50 and v.worst_value == 0.5
    assert "every seed passes" in v.rule


@pytest.mark.parametrize("passed, runs, verdict", [
    (59, 59, PASS),           # lower bound 0.05**(1/59) = 0.9505 >= 0.95
    (50, 50, INCONCLUSIVE),   # 0.05**(1/50) = 0.9418: fifty clean seeds cannot show 95 % at 90 % confidence
    (40, 50, FAIL),           # upper bound 0.89 < 0.95
    (3, 3, INCONCLUSIVE),
])
def test_pass_rate_rule_at_given_counts(passed, runs, verdict):
    v = _judge([0.1] * passed + [0.9] * (runs - passed), pass_rate=0.95, confidence=0.9)
    assert v.verdict == verdict
    assert v.rate_low == pytest.approx(0.0 if passed == 0 else (0.05 ** (1 / runs) if passed == runs else v.rate_low))
    assert "pass rate >= 95 % at 90 % confidence" == v.rule


def test_metric_rules_quantile_mean_and_worst():
    rng = np.random.default_rng(1)
    values = list(0.2 + 0.02 * rng.standard_normal(80))
    assert _judge(values, metric="p95", max="0.4s").verdict == PASS     # 80 of 80 below: lower bound 0.955
    assert _judge(values[:50], metric="p95", max="0.4s").verdict == INCONCLUSIVE
    assert _judge(values, metric="p95", max="0.19s").verdict == FAIL    # about a third below
    assert _judge(values, metric="mean", max="0.25s").verdict == PASS
    assert _judge(values, metric="mean", max="0.2s").verdict == INCONCLUSIVE  # the mean's interval straddles it
    assert _judge(values, metric="mean", max="0.15s").verdict == FAIL
    assert _judge(values, metric="max", max="0.4s").verdict == PASS
    assert _judge(values + [math.inf], metric="max", max="0.4s").verdict == FAIL
    assert overall([_judge(values, metric="max", max="0.4s"), _judge(values[:50], metric="p95", max="0.4s")]) == INCONCLUSIVE


def test_pooled_test_is_the_chi_square_interval_of_the_summed_degrees_of_freedom():
    runs = [Pooled(total=950.0, count=1000, independent=1000.0, dof=1000.0),
            Pooled(total=1020.0, count=1000, independent=1000.0, dof=1000.0)]
    inside, mean, lo, hi = pooled_test(runs, 0.95)
    assert mean == pytest.approx(1970 / 2000)
    assert (lo, hi) == pytest.approx(tuple(chi2.ppf([0.025, 0.975], 2000) / 2000))
    assert inside
    # A filter 7 % over-conservative passes each run's wide interval; ten runs pooled expose it.
    biased = Pooled(total=930.0, count=1000, independent=1000.0, dof=1000.0)
    assert pooled_test([biased], 0.95)[0]
    assert not pooled_test([biased] * 10, 0.95)[0]


# --- noise-robust step responses ---------------------------------------------------------------------


def test_one_noise_sample_moves_raw_settling_by_more_than_0_4_s_and_the_robust_one_by_under_0_05_s():
    t = np.arange(0, 2.0, 0.001)
    rng = np.random.default_rng(3)
    y = np.where(t < 0.1, 0.0, 1.0 - np.exp(-(t - 0.1) / 0.03)) + 0.005 * rng.standard_normal(t.size)
    spiked = y.copy()
    spiked[int(1.5 / 0.001)] += 0.2  # one sample far outside the 5 % band, late
    ns = (t * 1e9).astype(np.int64)

    def settle(series, filt):
        store = ArrayStore({"p/y.value": (ns, series)})
        check = msgspec.convert({"kind": "settling_time", "signal": "p/y", "target": 1.0, "window": [0.1, 2.0],
                                 "tolerance": "5%", "filter": filt}, Check)
        r = evaluate([check], store)[0]
        return r.value, r

    raw_clean, raw_spiked = settle(y, "none")[0], settle(spiked, "none")[0]
    (robust_clean, r), robust_spiked = settle(y, "20ms"), settle(spiked, "20ms")[0]
    assert raw_spiked - raw_clean > 0.4
    assert abs(robust_spiked - robust_clean) < 0.05
    assert abs(robust_clean - raw_clean) < 0.05  # on a clean stretch the median is the signal itself
    assert r.definition == "20ms centred median" and "20ms centred median" in r.message
    assert settle(y, "none")[1].definition == "raw samples"
    default = msgspec.convert({"kind": "settling_time", "signal": "p/y", "target": 1.0}, Check)
    assert default.filter_ns() == 20_000_000


# --- acceptance syntax -------------------------------------------------------------------------------


@pytest.mark.parametrize("rule, path, words", [
    ("{pass_rate: 1.5}", "checks[0].acceptance", "pass_rate"),
    ("{metric: p95}", "checks[0].acceptance", "max: the bound on p95 is missing"),
    ("{metric: p95, max: 0.4x}", "checks[0].acceptance.max", "expected a number"),  # an rmse's max is a number
    ("{metric: p42, max: 0.1}", "checks[0].acceptance.metric", "p95"),
    ("{pass_rate: 0.9, confidence: 2}", "checks[0].acceptance", "confidence"),
    ("{pass_rate: 0.9, colour: red}", "checks[0].acceptance", "colour"),
])
def test_acceptance_errors_name_file_line_and_path(write_scenario, rule, path, words):
    text = NOISY.replace("max: 0.3}", f"max: 0.3, acceptance: {rule}}}")
    with pytest.raises(ScenarioError) as err:
        load(write_scenario(text))
    msg = str(err.value)
    line = 1 + text.splitlines().index(next(x for x in text.splitlines() if "acceptance" in x))
    assert f"s.yaml:{line}: " in msg, msg  # the line of the check
    assert path in msg and words in msg, msg


def test_scenario_wide_acceptance_is_a_pass_rate(write_scenario):
    with pytest.raises(ScenarioError) as err:
        load(write_scenario(NOISY + "acceptance: {metric: p95, max: 0.1}\n"))
    assert f"s.yaml:{len(NOISY.splitlines()) + 1}: acceptance.metric" in str(err.value) and "belongs to its check" in str(err.value)
    ok = load(write_scenario(NOISY + "acceptance: {pass_rate: 0.9, confidence: 0.8}\n"))
    assert ok.scenario.acceptance == Acceptance(pass_rate=0.9, confidence=0.8)


def test_parse_seeds():
    assert parse_seeds("5") == [1, 2, 3, 4, 5]
    assert parse_seeds("3-5,9,4") == [3, 4, 5, 9]
    for bad in ("0-", "5-3", "a", ""):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)


# --- hil run --seeds end to end ----------------------------------------------------------------------


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _outcome(out: Path) -> list[tuple]:
    rows = [json.loads(line) for line in (out / "points.jsonl").read_text().splitlines()]
    return sorted((r["point"]["seed"], r["exit_code"], [(c["name"], c["value"]) for c in r["results"]], r["digest"])
                  for r in rows)


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    path = tmp_path_factory.mktemp("seeds") / "noisy.yaml"
    path.write_text(NOISY.replace("outputs: {report: false}", "outputs: {report: true}"))
    return path


@pytest.fixture(scope="module")
def one_worker(noisy, tmp_path_factory):
    out = tmp_path_factory.mktemp("w1") / "o"
    proc = hil_cli("run", noisy, "--seeds", "2-5", "--workers", "1", "--out", out)
    return proc, out


def test_seeds_pass_with_a_merged_report_and_junit(one_worker):
    proc, out = one_worker
    assert proc.returncode == 0, proc.stderr
    assert "PASS over 4 seeds" in proc.stdout
    assert sorted(p.name for p in (out / "seeds").iterdir()) == ["seed-2", "seed-3", "seed-4", "seed-5"]
    report = (out / "report.md").read_text()
    assert "**Result: PASS**" in report and "every seed passes (no acceptance rule)" in report
    assert "4/4 [39.8, 100.0] %" in report  # Clopper-Pearson, 95 %: (0.025 ** (1/4), 1)
    cases = ET.parse(out / "junit.xml").getroot().findall(".//testcase")
    assert [c.get("name") for c in cases] == ["tracks"] and cases[0].find("failure") is None


def test_worst_seed_command_reproduces_its_recording_alone(one_worker, tmp_path):
    proc, out = one_worker
    command = re.search(r"alone: `([^`]+)`", (out / "report.md").read_text()).group(1)
    args = shlex.split(command)
    assert args[:2] == ["hil", "run"] and "--seed" in args
    seed = args[args.index("--seed") + 1]
    alone = tmp_path / "alone"
    again = hil_cli(*args[1:], "--out", alone, "-q")
    assert again.returncode == 0, again.stderr
    assert _digest(alone / "recording.mcap") == _digest(out / "seeds" / f"seed-{seed}" / "recording.mcap")


def test_results_do_not_depend_on_how_seeds_are_spread(one_worker, noisy, tmp_path):
    proc, out = one_worker
    two = tmp_path / "w2"
    proc2 = hil_cli("run", noisy, "--seeds", "2-5", "--workers", "2", "--out", two)
    assert proc2.returncode == 0, proc2.stderr
    assert _outcome(two) == _outcome(out)
    table = lambda p: (p / "report.md").read_text().split("## Checks over seeds")[1].split("## Every seed")[0]
    assert table(two) == table(out)


def test_exit_codes_fail_and_inconclusive(noisy, tmp_path):
    failed = hil_cli("run", noisy, "--seeds", "3", "--workers", "1", "--set", "checks.tracks.max=0.01",
                     "--out", tmp_path / "f", "-q")
    assert failed.returncode == 1, failed.stderr
    assert "worst seed" in failed.stdout and "--set checks.tracks.max=0.01 --seed" in failed.stdout
    unsure = hil_cli("run", noisy, "--seeds", "3", "--workers", "1", "--set",
                     "checks.tracks.acceptance={pass_rate: 0.9, confidence: 0.9}", "--out", tmp_path / "i", "-q")
    assert unsure.returncode == 5, unsure.stderr
    assert "INCONCLUSIVE" in unsure.stdout
    cases = ET.parse(tmp_path / "i" / "junit.xml").getroot().findall(".//testcase")
    assert cases[0].find("skipped") is not None
    bad = hil_cli("run", noisy, "--seeds", "9-3", "--out", tmp_path / "b")
    assert bad.returncode == 2 and "--seeds" in bad.stderr


def test_a_single_run_mentions_acceptance_rules_but_ignores_them(noisy, tmp_path):
    proc = hil_cli("run", noisy, "--set", "checks.tracks.acceptance={pass_rate: 0.9}", "--out", tmp_path / "o")
    assert proc.returncode == 0, proc.stderr
    assert "--seeds" in proc.stderr and "acceptance" in proc.stderr
    assert "acceptance" in (tmp_path / "o" / "report.md").read_text()


def test_pooled_nis_over_seeds(tmp_path):
    out = tmp_path / "kf"
    proc = hil_cli("run", ROOT / "scenarios" / "motor_speed_kf.yaml", "--seeds", "3", "--workers", "1",
                   "--set", "duration=1s", "--set", "checks.kf innovations (NIS).window=[0.1s, 1s]", "--out", out, "-q")
    assert proc.returncode in (0, 1), proc.stderr
    rows = [json.loads(line) for line in (out / "points.jsonl").read_text().splitlines()]
    pooled = [Pooled(**next(c for c in r["results"] if c["kind"] == "nis")["pooled"]) for r in rows]
    inside, mean, lo, hi = pooled_test(pooled, 0.999)  # the check's own confidence (motor_speed_kf.yaml)
    dof = sum(p.dof for p in pooled)
    assert dof == sum(p.count for p in pooled) > 2000  # one-dimensional updates: N runs x k updates
    report = (out / "report.md").read_text()
    line = next(x for x in report.splitlines() if x.startswith("- ") and "`kf innovations (NIS)`" in x)
    assert "pooled NIS: averaged over the 3 runs" in line and f"({dof:.0f} degrees of freedom)" in line
    assert f"[{lo:.6g}, {hi:.6g}]" in line and ("**PASS**" if inside else "**FAIL**") in line


def test_default_scenario_passes_on_ten_seeds(tmp_path):
    proc = hil_cli("run", ROOT / "scenarios" / "motor_speed_pid.yaml", "--seeds", "10", "--workers", "1",
                   "--out", tmp_path / "o", timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "PASS over 10 seeds: 6 PASS of 6 checks" in proc.stdout


def test_sweep_with_seeds_judges_each_combination_and_names_its_worst_seed(noisy, tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text(noisy.read_text() + "sweep:\n  params: {rig.nodes.pid.params.kp: [1.0, 4.0]}\n  seeds: 3\n")
    out = tmp_path / "o"
    proc = hil_cli("sweep", path, "--workers", "1", "--out", out, "-q")
    assert proc.returncode == 1, proc.stderr  # kp 1 fails on every seed
    assert "kp=1.0: FAIL over its seeds" in proc.stdout and "kp=4.0: PASS over its seeds" in proc.stdout
    report = (out / "report.md").read_text()
    command = re.search(r"- kp=1\.0 `tracks` \*\*FAIL\*\*.*alone: `([^`]+)`", report).group(1)
    args = shlex.split(command)
    seed = int(args[args.index("--seed") + 1])
    alone = tmp_path / "alone"
    assert hil_cli(*args[1:], "--out", alone, "-q").returncode == 1
    digests = {r["point"]["seed"]: r["digest"] for r in map(json.loads, (out / "points.jsonl").read_text().splitlines())}
    assert _digest(alone / "recording.mcap") == digests[seed]


def test_pooled_nees_judges_a_slightly_over_conservative_filter_on_ten_runs():
    """Errors 7 % smaller than the filter's covariance: most runs of 500 estimates pass alone, the NEES
    averaged over ten runs (5000 estimates, 10000 degrees of freedom) does not."""
    from tests.test_checks import NEES, _estimates

    check = msgspec.convert(NEES, Check)
    seeds = list(range(1, 11))
    results = [evaluate([check], ArrayStore(_estimates(500, 0.93, seed=s)))[0] for s in seeds]
    assert all(r.pooled is not None and r.pooled.dof == pytest.approx(2 * r.pooled.independent) for r in results)
    assert sum(r.passed for r in results) >= 7
    v = judge(check, seeds, results)
    assert v.verdict == FAIL and v.rule.startswith("pooled NEES: averaged over the 10 runs")
    inside, mean, lo, hi = pooled_test([r.pooled for r in results], 0.95)
    assert not inside and mean < lo and f"below [{lo:.6g}, {hi:.6g}]" in v.statistic
    consistent = [evaluate([check], ArrayStore(_estimates(500, 1.0, seed=s)))[0] for s in seeds]
    assert judge(check, seeds, consistent).verdict == PASS
