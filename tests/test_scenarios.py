import copy
import tomllib
from importlib import resources

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from timebound.scenarios import ScenarioError, load_scenario, packaged_scenarios, parse_scenario

DEMO = tomllib.loads((resources.files("timebound.scenarios") / "data/demo/computed_torque.toml").read_text())


def test_packaged_scenarios_parse_and_build():
    names = packaged_scenarios()
    assert "demo/computed_torque" in names
    for name in names:
        scen = load_scenario(name)
        for case in [None] + scen.case_names():
            s = scen if case is None else scen.case(case)
            system, x0, cfg = s.build()
            assert x0.shape == (system.plant.n_states,)


def test_case_overrides_apply():
    scen = load_scenario("demo/computed_torque")
    system, _, _ = scen.case("exact_model").build()
    assert float(system.controller.model.m2) == 1.5
    system, _, _ = scen.case("mass_error").build()
    assert float(system.controller.model.m2) == 1.2


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d.pop("plant"), "plant"),
        (lambda d: d["plant"].update(type="no_such_arm"), "plant.type"),
        (lambda d: d["plant"]["params"].update(m1="heavy"), "plant.params.m1"),
        (lambda d: d["plant"]["params"].update(mass=3.0), "plant.params.mass"),
        (lambda d: d["simulation"].update(dt=-1.0), "simulation.dt"),
        (lambda d: d["simulation"].update(Ts=1.5e-3), "simulation.Ts"),
        (lambda d: d.update(initial_state=[0.0, 0.0]), "initial_state"),
        (lambda d: d["controller"]["params"]["model"].update(type="nope"), "controller.params.model.type"),
        (lambda d: d["cases"][0]["overrides"].update({"controller.nonexistent.x": 1}), "overrides"),
        (lambda d: d["claims"][0].update(expect="maybe"), "claims.0.expect"),
        (lambda d: d.update(bogus=1), "bogus"),
    ],
)
def test_config_errors_name_field(mutate, field):
    data = copy.deepcopy(DEMO)
    mutate(data)
    with pytest.raises(ScenarioError) as info:
        scen = parse_scenario(data)
        scen.build()
        for c in scen.case_names():
            scen.case(c).build()
    assert field in str(info.value), str(info.value)


def test_unknown_file_and_bad_toml(tmp_path):
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario("demo/does_not_exist")
    bad = tmp_path / "bad.toml"
    bad.write_text("id = [unclosed")
    with pytest.raises(ScenarioError, match="invalid TOML"):
        load_scenario(bad)


_json = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=12,
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_json)
def test_random_configs_give_clear_errors(data):
    try:
        scen = parse_scenario(data)
        scen.build()
    except ScenarioError as exc:
        assert exc.field and exc.rule
        assert str(exc).startswith(exc.field)


_paths = st.sampled_from(
    ["plant", "plant.params", "plant.params.m1", "plant.type", "controller.params.kp", "controller.params.model",
     "reference.params.amplitude", "simulation", "simulation.t1", "simulation.mode", "initial_state", "cases",
     "claims", "flags", "id", "title"]
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_paths, _json)
def test_malformed_demo_configs_never_traceback(path, value):
    data = copy.deepcopy(DEMO)
    cur = data
    keys = path.split(".")
    for k in keys[:-1]:
        cur = cur[k]
    cur[keys[-1]] = value
    try:
        scen = parse_scenario(data)
        system, x0, cfg = scen.build()
        for c in scen.case_names():
            scen.case(c).build()
    except ScenarioError as exc:
        assert exc.field and exc.rule
    else:
        # a mutation that is accepted must give a runnable system: a finite initial state of the
        # plant's size, and a finite positive step on a non-empty horizon
        assert x0.shape == (system.plant.n_states,), (path, value)
        assert np.all(np.isfinite(x0)), (path, value, x0)
        assert np.isfinite(cfg.dt) and cfg.dt > 0 and np.isfinite(cfg.t1) and cfg.t1 > cfg.t0, (path, value)
