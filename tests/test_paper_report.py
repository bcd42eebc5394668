"""The one paper-report mechanism (hil.report.paper): the side-by-side rows, the registry and the CLI's
errors. Each paper's own content is tested beside its scenarios (test_x3d_paper.py, ...)."""

import json
import math

import pytest

from hil.cli import main
from hil.report.paper import PAPERS, Row, comparison_table, paper_data, paper_module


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


def test_every_registered_paper_has_its_writer_its_scenarios_and_its_sourced_data():
    for name, target in PAPERS.items():
        module = paper_module(name)
        assert callable(getattr(module, target.partition(":")[2])), name
        assert isinstance(module.SCENARIOS, str), name
    assert "doi:10.3390/app12189254" in paper_data("x3d_shakeel2022")["source"]


def test_data_without_a_source_is_refused(tmp_path, monkeypatch):
    import hil.report.paper as paper

    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "nosource.json").write_text(json.dumps({"tables": {}}))
    monkeypatch.setattr(paper, "files", lambda _pkg: tmp_path)
    with pytest.raises(ValueError, match="must carry its 'source'"):
        paper_data("nosource")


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
