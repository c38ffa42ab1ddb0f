import subprocess
import sys

import pytest

from timebound.cli import build_parser, main


def test_help_for_every_subcommand(capsys):
    parser = build_parser()
    subcommands = parser._subparsers._group_actions[0].choices
    assert {"reproduce", "simulate", "scenarios"} <= set(subcommands)
    for name in subcommands:
        with pytest.raises(SystemExit) as info:
            main([name, "--help"])
        assert info.value.code == 0
        assert "usage" in capsys.readouterr().out


def test_reproduce_demo_writes_reports(tmp_path, capsys):
    assert main(["reproduce", "demo", "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "demo (" in out and "2 hold" in out and "D1" not in out  # one headline; no table without a regression
    assert main(["reproduce", "demo", "--claims", "--out", str(tmp_path)]) == 0
    assert "D1" in capsys.readouterr().out  # --claims prints every claim
    index = (tmp_path / "index.md").read_text()
    assert "| [demo](demo/report.md) | D1 |" in index
    assert "![exact_model](demo/exact_model.png)" in index
    report = (tmp_path / "demo" / "report.md").read_text()
    assert "**Claims: 2 hold.**" in report
    assert (tmp_path / "demo" / "exact_model.nc").exists() and (tmp_path / "demo" / "exact_model.png").exists()


def test_unknown_paper_and_bad_scenario(tmp_path, capsys):
    assert main(["reproduce", "no_such_paper", "--out", str(tmp_path)]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text('id = "x"\ntitle = "t"\n')
    assert main(["simulate", str(bad)]) == 2
    assert "plant" in capsys.readouterr().err


def test_console_script_entry_point():
    out = subprocess.run([sys.executable, "-m", "timebound.cli", "--help"], capture_output=True, text=True, check=True)
    assert "reproduce" in out.stdout


def test_expected_violation_is_shown_and_not_a_regression(tmp_path):
    import pandas as pd

    from timebound.report import MetricTable, PaperReport, evaluate_claim
    from timebound.scenarios.schema import Claim

    table = MetricTable()
    table.add("r", "x", 2.0)
    rule = {"metric": "x", "run": "r", "tolerance": {"type": "compare", "op": "<", "value": 1.0}}  # 2 < 1: fails
    held = evaluate_claim(Claim(id="A", text="holds", checks=[rule]), table)
    expected = evaluate_claim(Claim(id="B", text="the paper's bound", expect="violated", checks=[rule]), table)
    assert held.regression and not expected.regression
    assert (held.shown_verdict, expected.shown_verdict) == ("fail", "fail (expected: violated)")
    rep = PaperReport("x", "X", "cite", [held, expected], pd.DataFrame())
    assert [c.id for c in rep.regressions] == ["A"]
    text = rep.write(tmp_path).read_text()
    assert "| fail (expected: violated) |" in text
    assert pd.read_csv(tmp_path / "claims.csv")["verdict"].tolist() == ["fail", "fail"]
