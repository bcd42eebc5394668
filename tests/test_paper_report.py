"""The one paper-report mechanism (hil.report.paper): the side-by-side rows, the registry and the CLI's
errors. Each paper's own content is tested beside its scenarios (test_x3d_paper.py, ...)."""

import json
import math

import pytest

from hil.cli import main
from hil.report.paper import Row, comparison_table, merge_rows, paper_data, paper_module, papers


def test_rows_put_the_paper_beside_ours_with_the_difference_each_quantity_needs():
    assert Row("T_s (s)", 4.18, 4.3399).cells() == ["T_s (s)", "4.18", "4.34", "+4 %", ""]
    assert Row("OS", 2.5, 4.0, unit="%", diff="points").cells()[1:4] == ["2.5 %", "4 %", "+1.5 pt"]
    assert Row("max", 2.505, 2.1, unit="cm", diff="abs").difference() == "-0.405 cm"
    assert Row("T_s", 4.18, math.inf).cells()[2:4] == ["never", "—"]  # not settled: no difference
    assert Row("x", None, 1.0).cells()[1:4] == ["—", "1", "—"]  # the paper gives none
    assert Row("x", 0.0, 1.0).difference() == "—"  # no percent of zero
    assert Row(("LQR", "T_r"), 1.0, 1.0, note="⚠ 1").cells() == ["LQR", "T_r", "1", "1", "+0 %", "⚠ 1"]


def test_comparison_table_is_markdown_with_the_leading_columns_asked_for():
    lines = comparison_table([Row(("a", "b"), 1.0, 2.0)], first=("Controller", "Metric"))
    assert lines == ["| Controller | Metric | Paper | Ours | Difference | Note |", "|---|---|---|---|---|---|",
                     "| a | b | 1 | 2 | +100 % |  |"]


def test_over_seeds_ours_is_the_mean_its_interval_and_range_and_the_verdict_comes_from_the_interval():
    # mean 2.41, s = 0.0841, t(0.975, 3) = 3.182: half-width 0.134 -> [2.28, 2.54]
    row = Row("max", 2.43, [2.3, 2.5, 2.4, 2.44], unit="cm", diff="abs", digits=".2f")
    assert row.cells() == ["max", "2.43 cm", "2.41 ± 0.13 cm (range 2.30–2.50, 4 seeds)", "-0.02 cm", ""]
    assert row.verdict() == "within"
    assert Row("x", 1.0, [1.2, 1.21, 1.19]).verdict() == "above"  # the whole interval is above the paper's
    assert Row("x", 1.0, [0.5, 0.52, 0.51]).verdict() == "below"
    # one draw far from the paper's value but spread wide: not "above", one seed cannot say
    assert Row("x", 1.0, [1.3, 0.8]).verdict() == "within"
    assert Row("x", 1.0, [1.3]).verdict() == "—" and Row("x", 1.0, [1.3]).cells()[2] == "1.3 (1 seed)"
    never = Row("T_s", 4.0, [math.inf, 3.0, 5.0])
    assert never.verdict() == "—" and never.cells()[2:4] == ["never in 1 of 3 seeds; else 3–5", "—"]
    lines = comparison_table([row, Row("y", 5.0, 5.0)])
    assert lines[0] == "| Quantity | Paper | Ours | Difference | Ours vs paper (95 %) | Note |"
    assert lines[2].endswith("| -0.02 cm | within |  |") and lines[3] == "| y | 5 | 5 | +0 % | — |  |"


def test_merge_rows_folds_each_seeds_rows_into_one_row_per_quantity():
    seeds = [[Row("a", 1.0, v, note=f"rolled {v}"), Row("b", 2.0, "never"), Row("c", 3.0, v, note="⚠ 1")]
             for v in (1.0, 3.0)]
    a, b, c = merge_rows(seeds)
    assert a.ours == [1.0, 3.0] and a.note == "seed 1: rolled 1.0" and c.note == "⚠ 1"
    assert b.ours == "never"  # not a number: as the first seed has it
    some = merge_rows([[Row("a", 1.0, 1.0, note="")], [Row("a", 1.0, 2.0, note="not settled")]])
    assert some[0].note == "not settled (some seeds)"
    with pytest.raises(ValueError, match="not runs of the same scenario"):
        merge_rows([[Row("a", 1.0, 1.0)], [Row("b", 1.0, 1.0)]])


def test_every_registered_paper_has_its_writer_its_scenarios_and_its_sourced_data():
    for name, target in papers().items():
        module = paper_module(name)
        assert callable(getattr(module, target.partition(":")[2])), name
        assert isinstance(module.SCENARIOS, str), name
    assert "doi:10.3390/app12189254" in paper_data("x3d_shakeel2022", "hil.systems.x3d")["source"]


def test_data_without_a_source_is_refused(tmp_path, monkeypatch):
    import hil.report.paper as paper

    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "nosource.json").write_text(json.dumps({"tables": {}}))
    monkeypatch.setattr(paper, "files", lambda _pkg: tmp_path)
    with pytest.raises(ValueError, match="must carry its 'source'"):
        paper_data("nosource", "hil.systems.x3d")


def test_report_names_a_folder_that_is_not_a_run(tmp_path, capsys):
    assert main(["report", "x3d", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert "not a run folder" in capsys.readouterr().err


def test_an_unknown_paper_lists_the_ones_there_are(capsys):
    with pytest.raises(SystemExit):
        main(["report", "nosuchpaper"])
    assert "x3d" in capsys.readouterr().err


def test_run_folders_expand_a_sweep_and_a_folder_without_a_run_is_named(tmp_path):
    from hil.report.paper import read_scenario, run_folders

    for point in ("points/0001", "points/0000"):
        (tmp_path / "sweep" / point).mkdir(parents=True)
        (tmp_path / "sweep" / point / "recording.mcap").write_bytes(b"")
        (tmp_path / "sweep" / point / "scenario.yaml").write_text("name: s\nseed: 3\n")
    found = run_folders([tmp_path / "sweep"])
    assert [p.name for p in found] == ["0000", "0001"]
    assert read_scenario(found[0]) == {"name": "s", "seed": 3}
    with pytest.raises(ValueError, match="no such run folder"):
        run_folders([tmp_path / "nothing"])
    with pytest.raises(ValueError, match="not a run folder"):
        read_scenario(tmp_path / "sweep")
