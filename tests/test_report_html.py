"""report.html: self-contained, the same content as report.md, one plot a signal, a sweep's metric plot;
rendered by a real browser (headless Chromium: Debian's ``chromium``; the browser tests skip without it)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import pytest

from hil.report.html import render_html
from hil.runner.run import run
from hil.scenario import load
from tests.conftest import ROOT, hil_cli
from tests.test_sweep import NOISY, SWEEP

BROWSER = next((b for b in ("chromium", "chromium-browser", "google-chrome") if shutil.which(b)), None)
needs_browser = pytest.mark.skipif(BROWSER is None, reason="no Chromium here (apt-get install chromium; .ci/run "
                                                           "installs it when it can)")
#: Where the browser test leaves its screenshots (CI keeps the folder as an artifact).
ARTIFACTS = Path(os.environ.get("HIL_ARTIFACTS", ROOT / "build" / "artifacts"))


class _Page(HTMLParser):
    """What a page holds: its images' sources, its table cells, any network reference."""

    def __init__(self):
        super().__init__()
        self.images, self.cells, self.remote = [], [], []
        self._cell = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.images.append(a.get("src", ""))
        for key in ("src", "href"):
            if re.match(r"(https?:)?//", a.get(key) or ""):
                self.remote.append(a[key])
        if tag in ("td", "th"):
            self._cell = ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.cells.append(self._cell.strip())
            self._cell = None


def _parse(text: str) -> _Page:
    page = _Page()
    page.feed(text)
    return page


@pytest.fixture(scope="module")
def default_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "default"
    res = run(load(str(ROOT / "scenarios" / "motor_speed_pid.yaml")), out_dir=str(out))
    assert res.exit_code == 0, res.error
    return out


def test_the_default_runs_page_stands_alone_and_holds_the_markdown_reports_content(default_run):
    md = (default_run / "report.md").read_text()
    text = (default_run / "report.html").read_text()
    page = _parse(text)
    assert (default_run / "report.html").stat().st_size < 2_000_000
    assert page.remote == [] and "<link" not in text  # no network
    assert page.images and all(src.startswith("data:image/png;base64,") for src in page.images)
    # every plot of report.md, once each: pid/u is checked and also in outputs.plots
    md_plots = re.findall(r"!\[[^\]]*\]\((plots/[^)]+)\)", md)
    assert len(page.images) == len(md_plots) == len(set(md_plots)) == 3
    assert md.count("### pid/u.value") == 1
    # every table cell of report.md is a cell of the page
    md_cells = [c.strip().replace("\\|", "|").replace("**", "").replace("`", "")
                for line in md.splitlines() if line.startswith("|") and not line.startswith("|---")
                for c in re.split(r"(?<!\\)\|", line)[1:-1]]
    assert md_cells and md_cells == page.cells
    assert 'class="verdict passed"' in text and "Result: PASSED" in text
    assert "hil run " in text and "--seed 1" in text  # the command that reproduces the run
    assert "scenario.yaml, as run" in text and "name: motor_speed_pid" in text  # and what ran


def test_a_failed_check_is_marked_on_the_page(write_scenario, tmp_path):
    path = write_scenario(NOISY.replace("max: 0.3}", "max: 0.001}").replace("outputs: {report: false}", ""))
    out = tmp_path / "run"
    assert hil_cli("run", path, "--out", out, "-q").returncode == 1
    text = (out / "report.html").read_text()
    assert 'class="verdict failed"' in text and '<td class="fail">FAIL</td>' in text


def test_a_sweeps_page_plots_the_metric_over_the_parameter(write_scenario, tmp_path):
    path = write_scenario(NOISY + SWEEP.replace("seeds: 3", "seeds: 2"))
    out = tmp_path / "sweep"
    assert hil_cli("sweep", path, "--workers", "1", "--out", out).returncode == 1
    page = _parse((out / "report.html").read_text())
    assert len(page.images) == 1 and page.images[0].startswith("data:image/png;base64,")
    assert "❌ 0/2" in page.cells and "✅ 2/2" in page.cells  # the pass/fail matrix: failing points shown


def _chromium(args: list[str], timeout: float = 60) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run([BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                               "--no-first-run", "--disable-background-networking", "--disable-component-update",
                               "--disable-sync", f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=timeout)


def _rendered(path: Path) -> str:
    """The DOM after load, scripts run (the page's script records images decoded and errors on <html>)."""
    proc = _chromium(["--virtual-time-budget=5000", "--dump-dom", path.resolve().as_uri()])
    assert proc.returncode == 0 and "<html" in proc.stdout, proc.stderr[-2000:]
    return proc.stdout


@needs_browser
def test_chromium_renders_the_page_every_check_and_every_image(default_run):
    dom = _rendered(default_run / "report.html")
    root = re.search(r"<html[^>]*>", dom).group(0)
    total = int(re.search(r'data-images-total="(\d+)"', root).group(1))
    loaded = int(re.search(r'data-images-loaded="(\d+)"', root).group(1))
    assert total == 3 and loaded == total, root
    assert "data-errors" not in root, root
    assert int(re.search(r'data-loaded-ms="(\d+)"', root).group(1)) > 0  # (the figure: docs/PERFORMANCE.md)
    assert "Result: PASSED" in dom
    for name in ("settles 0-&gt;10 rad/s", "overshoot 0-&gt;10 rad/s", "steady state at 20 rad/s",
                 "tracks the ruckig profile", "command within supply"):
        assert name in dom, name
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTIFACTS / "report-motor_speed_pid.png"
    proc = _chromium(["--window-size=1200,2400", f"--screenshot={shot}", (default_run / "report.html").as_uri()])
    assert proc.returncode == 0 and shot.stat().st_size > 10_000, proc.stderr[-2000:]


@needs_browser
def test_the_browser_check_sees_a_broken_image_and_a_script_error(tmp_path):
    """The check above can fail: a page whose image does not decode and whose script throws is caught."""
    md = "# broken\n\n**Result: PASSED**\n\n![x](plots/x.png)\n"
    (tmp_path / "plots").mkdir()
    (tmp_path / "plots" / "x.png").write_bytes(b"not a png")
    page = render_html(md, tmp_path).replace("</body>", "<script>throw new Error('boom')</script></body>")
    (tmp_path / "report.html").write_text(page)
    root = re.search(r"<html[^>]*>", _rendered(tmp_path / "report.html")).group(0)
    assert 'data-images-loaded="0"' in root and 'data-images-total="1"' in root
    assert "boom" in root
