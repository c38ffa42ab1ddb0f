"""Error messages of scenario files name the misspelt or missing field itself (issue 14, item 6).

A misspelt parameter (``kpp``) is reported as ``kpp``, "not a parameter" of that block type,
with the closest accepted name (``kp``) and the accepted ones; a missing field shows
``(not given)``, never the whole table it is missing from nor a built block's repr. The
expected texts are written out here from the scenario that is fed in, not from the code.
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from timebound.cli import main
from timebound.scenarios import ScenarioError, load_scenario, parse_scenario
from timebound.scenarios.registry import NOT_GIVEN, build_block, suggest

DEMO = Path(__file__).resolve().parents[1] / "src/timebound/scenarios/data/demo/computed_torque.toml"
BASE = tomllib.loads(DEMO.read_text())


def _error(change) -> ScenarioError:
    data = copy.deepcopy(BASE)
    change(data)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data).build()
    return info.value


def test_misspelt_parameter_is_named_with_a_suggestion(tmp_path, capsys):
    text = DEMO.read_text()
    assert "kp = [25.0, 25.0]" in text
    path = tmp_path / "kpp.toml"
    path.write_text(text.replace("kp = [25.0, 25.0]", "kpp = [25.0, 25.0]"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path).build()
    err = info.value
    assert err.field == "controller.params.kpp" and err.value == [25.0, 25.0]
    assert err.rule == "not a parameter of controller type 'computed_torque_pd' (did you mean 'kp'?); its parameters: kd, kp, model"
    # the same from the command line: exit 2, one line, no module repr
    assert main(["simulate", str(path), "--out", str(tmp_path / "run.nc")]) == 2
    out = capsys.readouterr().err
    assert "kpp" in out and "'kp'" in out and "TwoLinkArm(" not in out and "f64[]" not in out
    assert out.count("\n") == 1 and not (tmp_path / "run.nc").exists()


def test_misspelt_parameter_of_a_nested_block():
    err = _error(lambda d: d["controller"]["params"]["model"]["params"].update(m22=1.0))
    assert (err.field, err.value) == ("controller.params.model.params.m22", 1.0)
    assert "not a parameter of plant type 'feng_yu_man_arm'" in err.rule and "(did you mean 'm2'?)" in err.rule


def test_missing_parameter_shows_not_given_and_the_accepted_names():
    with pytest.raises(ScenarioError) as info:
        build_block("controller", {"type": "pd", "params": {"kd": 10.0}}, "controller")
    err = info.value
    assert (err.field, err.value) == ("controller.params.kp", NOT_GIVEN)
    assert str(err) == "controller.params.kp = (not given): Field required: a required parameter of controller type 'pd'; its parameters: feedforward, kd, kp"


def test_missing_id_does_not_print_the_file():
    err = _error(lambda d: d.pop("id"))
    assert err.field == "id" and err.value is NOT_GIVEN
    assert str(err) == "id = (not given): Field required: every scenario file sets 'id' at its top level"
    assert "citation" not in str(err)  # no other key of the file is printed


@pytest.mark.parametrize(
    "change,field,hint",
    [
        (lambda d: d["simulation"].update(dtt=1e-3), "simulation.dtt", "(did you mean 'dt'?)"),
        (lambda d: d.update(titel="x"), "titel", "(did you mean 'title'?)"),
        (lambda d: d["controller"].update(typ="pd"), "controller.typ", "(did you mean 'type'?)"),
        (lambda d: d["claims"][0]["checks"][0]["tolerance"].update(hii=1.0), "claims.0.checks.0.tolerance.interval.hii", "(did you mean 'hi'?)"),
        (lambda d: d["cases"][0].update(overide={}), "cases.0.overide", "(did you mean 'overrides'?)"),
    ],
)
def test_unknown_keys_are_named_with_the_closest_key(change, field, hint):
    err = _error(change)
    assert err.field == field and err.rule.startswith("unknown key " + hint)


def test_wrong_choice_and_type_names_suggest_the_closest():
    err = _error(lambda d: d["plant"]["params"].update(gravity_form="physcal"))
    assert err.field == "plant.params.gravity_form" and err.rule.endswith("(did you mean 'physical'?)")
    err = _error(lambda d: d["controller"].update(type="computed_torque_pdd"))
    assert err.field == "controller.type" and "(did you mean 'computed_torque_pd'?)" in err.rule
    with pytest.raises(ScenarioError, match=r"unknown case \(did you mean 'exact_model'\?\)"):
        load_scenario(DEMO).case("exact_modl")
    with pytest.raises(ScenarioError, match=r"\(did you mean 'demo/computed_torque'\?\)"):
        load_scenario("demo/computed_torqe")
    with pytest.raises(ScenarioError, match=r"path does not exist at 'controler' \(did you mean 'controller'\?\)"):
        load_scenario(DEMO).with_overrides({"controler.params.kp": 1.0})


def test_a_table_value_is_summarised_not_printed():
    err = _error(lambda d: d["controller"].update(extra={"a": 1, "b": [1.0] * 500}))
    assert str(err) == "controller.extra = (a table with keys a, b): unknown key; allowed: params, type"


def test_suggest_only_close_names():
    assert suggest("kpp", ["kp", "kd", "model"]) == " (did you mean 'kp'?)"
    assert suggest("zzz", ["kp", "kd", "model"]) == ""
    assert suggest(3, ["kp"]) == ""


# ------------------------------------------------------------------ the mutated-file corpus (issue 25)
NAN = float("nan")


@pytest.mark.parametrize(
    "change, field, words",
    [
        (lambda d: d["claims"][0]["checks"][0].update(paper_value=NAN), "claims.0.checks.0.paper_value", "finite number"),
        (lambda d: d["claims"][0]["checks"][0]["tolerance"].update(hi=NAN), "claims.0.checks.0.tolerance.interval.hi", "not NaN"),
        (lambda d: d["claims"][1]["checks"][0]["tolerance"].update(value=NAN), "claims.1.checks.0.tolerance.compare.value", "not NaN"),
        (lambda d: d["claims"][1]["checks"][0]["tolerance"].update(factor=NAN), "claims.1.checks.0.tolerance.compare.factor", "finite number"),
        (lambda d: d["cases"][0]["overrides"].update(id="other"), "cases.0", "a case's id is '<scenario id>.exact_model' and cannot be overridden"),
        (lambda d: d["simulation"].update(dt=1e-300, Ts=1e10), "simulation.Ts", "Ts / dt = 1e+10 / 1e-300 overflows"),
        (lambda d: d.update(disturbance={"type": "held_gaussian_noise", "params": {"seed": 0, "std": 0.1, "hold": 1e-9, "t_max": 1e9, "n": 2}}),
         "disturbance.params.hold", "a table of 2e+18 values; at most 1e+07"),
        (lambda d: d.update(plant={"type": "parameter_switch", "params": {"before": d["plant"], "after": d["plant"], "t_switch": NAN}}),
         "plant.params.t_switch", "not NaN"),
    ],
)
def test_corpus_defects_are_clear_errors(change, field, words):
    err = _error(change)
    assert err.field == field and words in err.rule, str(err)


def test_compare_with_inf_stays_accepted():
    """``value = inf`` is a claim that a metric is finite (gao2021, auv2019 use it): not refused with NaN."""
    data = copy.deepcopy(BASE)
    data["claims"][1]["checks"][0]["tolerance"].update(value=float("inf"))
    parse_scenario(data)


def test_held_noise_beyond_the_size_limit_exits_2_without_aborting(tmp_path, capsys):
    text = DEMO.read_text() + '\n[disturbance]\ntype = "held_gaussian_noise"\nparams = { seed = 0, std = 0.1, hold = 1e-9, t_max = 1e9, n = 2 }\n'
    path = tmp_path / "held.toml"
    path.write_text(text)
    assert main(["simulate", str(path), "--out", str(tmp_path / "run.nc")]) == 2
    err = capsys.readouterr().err
    assert "disturbance.params.hold = 1e-09" in err and "Traceback" not in err
