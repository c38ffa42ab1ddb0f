"""Claims as data: the typed tolerances against hand-computed cases, the verdict rules, the
validation of claim tables in scenario files, the report headline and the index merge."""

# rewrite_citations: skip (this module feeds internal references to the report text cleaner)
from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from timebound.report import MetricTable, PaperOutput, PaperReport, evaluate_claim, headline, report, update_index
from timebound.report.claims import ClaimResult
from timebound.scenarios import ScenarioError, load_scenario, packaged_scenarios, parse_scenario
from timebound.scenarios.claims import Claim


def _claim(*checks, expect="hold", combine="all") -> Claim:
    return Claim.model_validate({"id": "X", "text": "t", "expect": expect, "combine": combine, "checks": list(checks)})


def _verdict(table: MetricTable, *checks, **kw) -> str:
    return evaluate_claim(_claim(*checks, **kw), table).verdict


def _table(**values) -> MetricTable:
    t = MetricTable()
    for k, v in values.items():
        t.add("r", k, v)
    return t


# ------------------------------------------------------------------ tolerance types, hand-computed
@pytest.mark.parametrize(
    ("x", "verdict"),
    [(1.75, "pass"), (1.25, "pass"), (1.5, "pass"), (1.8125, "fail"), (1.1875, "fail"), (np.nan, "fail")],
)
def test_absolute(x, verdict):
    # |x - 1.5| <= 0.25; 1.75 and 1.25 sit on the boundary (exact in binary), 1.8125 is 0.0625 outside
    chk = {"metric": "m", "run": "r", "paper_value": 1.5, "tolerance": {"type": "absolute", "tol": 0.25}}
    assert _verdict(_table(m=x), chk) == verdict


def test_absolute_vector_paper_value_is_per_entry():
    # C9-like: printed 184 and 104 N m, +-1 N m each; 105.5 is 1.5 off
    chk = {"metric": "m", "run": "r", "paper_value": [184.0, 104.0], "tolerance": {"type": "absolute", "tol": 1.0}}
    assert _verdict(_table(m=[184.5, 103.25]), chk) == "pass"
    assert _verdict(_table(m=[184.5, 105.5]), chk) == "fail"
    assert _verdict(_table(m=[104.0, 184.0]), chk) == "fail"  # entries are not interchangeable


@pytest.mark.parametrize(("x", "verdict"), [(210.0, "pass"), (190.0, "pass"), (210.5, "fail"), (-210.0, "fail")])
def test_relative(x, verdict):
    # |x - 200| <= 0.05 * 200 = 10
    chk = {"metric": "m", "run": "r", "paper_value": 200.0, "tolerance": {"type": "relative", "rtol": 0.05}}
    assert _verdict(_table(m=x), chk) == verdict


def test_relative_negative_paper_value_uses_its_magnitude():
    chk = {"metric": "m", "run": "r", "paper_value": -4.0, "tolerance": {"type": "relative", "rtol": 0.25}}
    assert _verdict(_table(m=-3.0), chk) == "pass"  # |-3 + 4| = 1 <= 0.25 * 4
    assert _verdict(_table(m=-2.75), chk) == "fail"  # 1.25 > 1


@pytest.mark.parametrize(
    ("tol", "x", "verdict"),
    [
        ({"lo": 1.0, "hi": 2.0}, 1.0, "pass"),
        ({"lo": 1.0, "hi": 2.0}, 2.0, "pass"),
        ({"lo": 1.0, "hi": 2.0}, float(np.nextafter(2.0, 3.0)), "fail"),  # boundary: one ulp above hi
        ({"lo": 1.0, "hi": 2.0}, float(np.nextafter(1.0, 0.0)), "fail"),
        ({"hi": 0.5}, [-7.0, 0.5], "pass"),
        ({"hi": 0.5}, [0.1, 0.6], "fail"),  # every entry must be inside
        ({"lo": 1.0}, 1e9, "pass"),
    ],
)
def test_interval(tol, x, verdict):
    chk = {"metric": "m", "run": "r", "tolerance": {"type": "interval", **tol}}
    assert _verdict(_table(m=x), chk) == verdict


@pytest.mark.parametrize(
    ("op", "x", "verdict"),
    [("<", 0.009, "pass"), ("<", 0.01, "fail"), ("<=", 0.01, "pass"), (">", 0.01, "fail"), (">=", 0.01, "pass"), (">", 0.02, "pass")],
)
def test_compare_with_a_value_strict_boundary(op, x, verdict):
    chk = {"metric": "m", "run": "r", "tolerance": {"type": "compare", "op": op, "value": 0.01}}
    assert _verdict(_table(m=x), chk) == verdict


def test_compare_with_another_metric_and_factor():
    # C5-like: final error of one law > 5 x that of the other, per joint
    t = MetricTable()
    t.add("a", "err", [6.0, 11.0])
    t.add("b", "err", [1.0, 2.0])
    chk = {"metric": "err", "run": "a", "tolerance": {"type": "compare", "op": ">", "metric": "err", "run": "b", "factor": 5}}
    assert _verdict(t, chk) == "pass"
    t2 = MetricTable()
    t2.add("a", "err", [6.0, 10.0])  # 10 > 5 * 2 is false: boundary fails
    t2.add("b", "err", [1.0, 2.0])
    assert _verdict(t2, chk) == "fail"


def test_compare_defaults_to_the_same_run():
    # C13-like: measured convergence <= the bound computed on the same run
    t = _table(conv=1.75, bound=1.854)
    chk = {"metric": "conv", "run": "r", "tolerance": {"type": "compare", "op": "<=", "metric": "bound"}}
    assert _verdict(t, chk) == "pass"
    assert _verdict(_table(conv=1.9, bound=1.854), chk) == "fail"


# ------------------------------------------------------------------ verdict rules
def test_combine_all_any_and_context_checks():
    t = _table(a=1.0, b=3.0, c=99.0)
    yes = {"metric": "a", "run": "r", "tolerance": {"type": "interval", "hi": 2.0}}
    no = {"metric": "b", "run": "r", "tolerance": {"type": "interval", "hi": 2.0}}
    shown = {"metric": "c", "run": "r", "label": "context", "unit": "s"}
    assert _verdict(t, yes, no) == "fail"
    assert _verdict(t, yes, no, combine="any") == "pass"
    res = evaluate_claim(_claim(yes, shown), t)
    assert res.verdict == "pass" and "context = 99 s" in res.measured and "x <= 2: yes" in res.measured


def test_expectations_map_outcomes_to_verdicts():
    t = _table(a=1.0)
    holds = {"metric": "a", "run": "r", "tolerance": {"type": "compare", "op": "<", "value": 2.0}}
    fails = {"metric": "a", "run": "r", "tolerance": {"type": "compare", "op": ">", "value": 2.0}}
    assert _verdict(t, holds, expect="finding") == "finding"
    assert _verdict(t, fails, expect="finding") == "fail"
    violated = evaluate_claim(_claim(fails, expect="violated"), t)
    assert (violated.verdict, violated.shown_verdict, violated.regression) == ("fail", "fail (expected: violated)", False)
    assert evaluate_claim(_claim(fails), t).regression
    nr = evaluate_claim(_claim({"metric": "a", "run": "r"}, expect="not_reproducible"), t)
    assert nr.verdict == "not_reproducible" and "a (r) = 1" in nr.measured


def test_a_long_measurement_is_summarised_with_its_worst_entry():
    # 1000 entries 0, 0.001, ..., 0.999 with entry 617 set to 5: the interval x <= 1 fails at #617 only
    x = np.arange(1000) / 1000.0
    x[617] = 5.0
    chk = {"metric": "m", "run": "r", "label": "T", "tolerance": {"type": "interval", "hi": 1.0}}
    res = evaluate_claim(_claim(chk), _table(m=x))
    assert res.verdict == "fail"
    assert res.measured.startswith("T = (1000 values: min 0, median 0.4995, max 5; worst #617 = 5;")  # median of 0.499, 0.5
    assert "claim_metrics.csv" in res.measured
    assert len(res.measured) < 200
    # x >= 0.1 (compare): the worst entry is the smallest, #0; a NaN entry counts as worst and is counted
    x[3] = np.nan
    chk = {"metric": "m", "run": "r", "tolerance": {"type": "compare", "op": ">=", "value": 0.1}}
    res = evaluate_claim(_claim(chk), _table(m=x))
    assert "worst #3 = nan" in res.measured and "1 not finite" in res.measured


def test_a_short_measurement_lists_every_entry():
    chk = {"metric": "m", "run": "r", "label": "T", "tolerance": {"type": "interval", "hi": 1.0}}
    res = evaluate_claim(_claim(chk), _table(m=[0.25, 0.5, 0.75]))
    assert res.measured == "T = 0.25, 0.5, 0.75 [x <= 1: yes]"


def test_missing_metric_names_it_and_the_known_ones():
    chk = {"metric": "nope", "run": "r", "tolerance": {"type": "interval", "hi": 1.0}}
    with pytest.raises(KeyError, match=r"'nope'.*\['a'\]"):
        _verdict(_table(a=1.0), chk)


def test_metric_table_refuses_a_second_value():
    t = _table(a=1.0)
    with pytest.raises(ValueError, match="already set"):
        t.add("r", "a", 2.0)
    assert t.frame().to_dict("records") == [{"run": "r", "metric": "a", "index": 0, "value": 1.0}]


# ------------------------------------------------------------------ validation in scenario files
_BASE = """
id = "s"
title = "t"
initial_state = [0.0, 0.0]
[plant]
type = "double_integrator"
[controller]
type = "pd"
[reference]
type = "constant"
[simulation]
t1 = 1.0
dt = 1e-3
[[claims]]
id = "C1"
text = "a claim"
"""


def _parse(extra: str):
    return parse_scenario(tomllib.loads(_BASE + extra), source="test")


@pytest.mark.parametrize(
    ("extra", "field", "words"),
    [
        ('[[claims.checks]]\nmetric = "m"\npaper_value = 1.0\ntolerance = { type = "absolute", tol = -0.1 }\n',
         "claims.0.checks.0.tolerance.absolute.tol", "greater than or equal to 0"),
        ('[[claims.checks]]\nmetric = "m"\ntolerance = { type = "absolute", tol = 0.1 }\n', "claims.0.checks.0", "paper_value"),
        ('[[claims.checks]]\nmetric = "m"\npaper_value = 0.0\ntolerance = { type = "relative", rtol = 0.1 }\n',
         "claims.0.checks.0", "nonzero paper_value"),
        ('[[claims.checks]]\nmetric = "m"\ntolerance = { type = "fuzzy", tol = 0.1 }\n', "claims.0.checks.0.tolerance", "fuzzy"),
        ('[[claims.checks]]\nmetric = "m"\ntolerance = { type = "interval" }\n', "claims.0.checks.0.tolerance.interval", "lo, hi"),
        ('[[claims.checks]]\nmetric = "m"\ntolerance = { type = "interval", lo = 2.0, hi = 1.0 }\n',
         "claims.0.checks.0.tolerance.interval", "must be <="),
        ('[[claims.checks]]\nmetric = "m"\ntolerance = { type = "compare", op = "<" }\n',
         "claims.0.checks.0.tolerance.compare", "exactly one of"),
        ('[[claims.checks]]\nmetric = "m"\ntolerance = { type = "compare", op = "!=", value = 1.0 }\n',
         "claims.0.checks.0.tolerance.compare.op", "'<'"),
        ('[[claims.checks]]\nmetric = "m"\n', "claims.0", "at least one check with a tolerance"),
        ('expect = "not_reproducible"\n[[claims.checks]]\nmetric = "m"\ntolerance = { type = "interval", hi = 1.0 }\n',
         "claims.0", "without tolerance"),
        ('[[claims.checks]]\nmetric = "m"\ntolerence = { type = "interval", hi = 1.0 }\n', "claims.0.checks.0.tolerence", "unknown key (did you mean 'tolerance'?)"),
    ],
)
def test_bad_claim_tables_give_a_scenario_error_naming_the_field(extra, field, words):
    with pytest.raises(ScenarioError) as info:
        _parse(extra)
    assert info.value.field == field
    assert words in str(info.value)


def test_a_good_claim_table_parses():
    scen = _parse('[[claims.checks]]\nmetric = "m"\nrun = "a"\npaper_value = [1.0, 2.0]\ntolerance = { type = "relative", rtol = 0.1 }\n')
    (chk,) = scen.claims[0].checks
    assert (chk.metric, chk.run, chk.paper_value, chk.tolerance.type, chk.tolerance.rtol) == ("m", "a", [1.0, 2.0], "relative", 0.1)


def test_every_packaged_claim_is_data():
    claims = [(n, c) for n in packaged_scenarios() for c in load_scenario(n).claims]
    assert len(claims) >= 70
    for n, c in claims:
        assert c.checks, (n, c.id)  # not_reproducible claims too: they show what was measured instead
        assert c.expect == "not_reproducible" or any(k.tolerance is not None for k in c.checks), (n, c.id)


def test_a_claim_without_checks_is_refused():
    with pytest.raises(ScenarioError, match="needs at least one check with a tolerance"):
        _parse("")


def test_every_paper_has_one_title_and_a_full_citation():
    from timebound.papers import all_papers

    for paper in all_papers():
        heads = [s for s in paper.scenarios if s.paper_title]
        assert len(heads) == 1, paper.id
        assert "DOI:" in paper.citation, (paper.id, paper.citation)

# ------------------------------------------------------------------ report text
#: the project's internal references, which must not reach a user's report: the numbers of the
#: seed texts and their reconstructions, and issue numbers
_INTERNAL = re.compile(r"\bseeds? \d{3}\b|\bspec-\d{3}\b|\bissues? \d+\b", re.I)


def test_no_text_that_reaches_a_report_has_internal_references():
    """Titles, citations, claims, flags and notes come from the scenario files and the paper
    modules as they are: the sources hold none of the project's internal references (the
    report prints them unchanged), checked on every packaged scenario file and module."""
    import timebound

    assert _INTERNAL.search("as in seed 002") and _INTERNAL.search("issue 15") and not _INTERNAL.search("seed 0, 1 run")
    root = Path(timebound.__file__).parent
    bad = [f"{p.relative_to(root)}:{i}" for p in sorted(root.rglob("*")) if p.suffix in (".toml", ".py")
           for i, line in enumerate(p.read_text().splitlines(), 1) if _INTERNAL.search(line)]
    assert not bad, bad


def _result(cid, verdict, expect="hold") -> ClaimResult:
    return ClaimResult(id=cid, text="t", source="s", paper_value="1", measured="1", tolerance="", verdict=verdict, expect=expect)


def test_headline_counts_by_verdict():
    claims = [_result(f"H{i}", "pass") for i in range(10)] + [_result("V", "fail", "violated"), _result("N", "not_reproducible", "not_reproducible")]
    claims += [_result(f"F{i}", "finding", "finding") for i in range(6)]
    assert headline(claims) == "10 hold · 1 expected violation · 1 not reproducible · 6 findings"
    assert headline([_result("A", "pass"), _result("B", "fail")]) == "1 hold · 1 fails (regression)"


def _scenario(paper_title="", citation="A. B. Title. Venue, 2000. DOI: none known."):
    text = _BASE.replace('title = "t"', f'title = "t"\npaper_title = "{paper_title}"\ncitation = "{citation}"')
    text += '[[claims.checks]]\nmetric = "m"\nrun = "r"\ntolerance = { type = "interval", hi = 1.0 }\n'
    return parse_scenario(tomllib.loads(text), source="test")


def test_report_evaluates_the_claims_and_takes_title_and_citation_from_the_scenarios():
    out = PaperOutput(values=_table(m=0.5), metrics=pd.DataFrame({"x": [1.0]}))
    rep = report("p", [_scenario("The paper")], out, fast=True)
    assert (rep.title, rep.citation, [c.verdict for c in rep.claims], rep.fast) == ("The paper", "A. B. Title. Venue, 2000. DOI: none known.", ["pass"], True)
    with pytest.raises(ValueError, match="exactly one scenario file must set paper_title"):
        report("p", [_scenario("")], out)


def _write(out, paper_id, verdicts, *, fast):
    claims = [_result(f"{paper_id}{i}", v) for i, v in enumerate(verdicts)]
    PaperReport(paper_id, f"Title {paper_id}", "cite", claims, pd.DataFrame(), wall_time_s=1.0, fast=fast).write(out / paper_id)
    return update_index(out)


def test_index_is_merged_per_paper_and_marks_fast_mode(tmp_path):
    _write(tmp_path, "alpha", ["pass", "pass"], fast=False)
    text = _write(tmp_path, "beta", ["pass"], fast=True).read_text()
    assert "| [alpha](alpha/report.md) | alpha0 |" in text and "| [beta](beta/report.md) | beta0 |" in text
    assert "| [alpha](alpha/report.md) | full | 2 hold |" in text and "| [beta](beta/report.md) | fast | 1 hold |" in text
    assert "**Fast mode**" in text and "for: beta." in text
    # reproducing alpha again replaces its lines only
    text = _write(tmp_path, "alpha", ["fail"], fast=True).read_text()
    assert "alpha1" not in text and "| [alpha](alpha/report.md) | alpha0 |" in text and "beta0" in text
    assert "for: alpha, beta." in text and "Regressions (claims expected to hold that failed): 1." in text
    claims = pd.read_csv(tmp_path / "alpha" / "claims.csv")
    assert claims["mode"].tolist() == ["fast"]
    assert json.loads((tmp_path / "beta" / "summary.json").read_text())["headline"] == "1 hold"
    report_md = (tmp_path / "alpha" / "report.md").read_text()
    assert "**Claims: 0 hold · 1 fails (regression).**" in report_md and "**Fast mode**" in report_md
