"""`timebound reproduce auv2019` (auv2019): scenarios, the fast reproduction in the default run,
the full one (and a step-size check) as slow tests."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from timebound.papers import run_paper
from timebound.papers.auv2019 import prepare_loop
from timebound.scenarios import ScenarioError, load_scenario
from timebound.sim import simulate


@pytest.mark.parametrize("scen_id", ["auv2019/no_deadzone", "auv2019/deadzone"])
def test_every_case_builds(scen_id):
    scen = load_scenario(scen_id)
    assert len(scen.case_names()) >= 4 and scen.flags
    for name in scen.case_names():
        system, x0, cfg = scen.case(name).build()
        system = prepare_loop(system)
        ctrl = system.controller
        assert (ctrl.oracle is not None) == (ctrl.s_source == "oracle"), name
        if hasattr(system.observer, "aux"):
            assert system.observer.aux.reference is not None, name
        assert x0.shape == (3,)


def test_bad_option_names_the_field():
    scen = load_scenario("auv2019/no_deadzone")
    data = scen.model_dump()
    data["plant"]["params"]["disturbance_input"] = "newton"
    from timebound.scenarios import parse_scenario

    with pytest.raises(ScenarioError, match="disturbance_input"):
        parse_scenario(data).build()


def _claims(report):
    return {c.id: c for c in report.claims}


def test_reproduce_fast(tmp_path):
    rep = run_paper("auv2019", tmp_path, fast=True)
    c = _claims(rep)
    assert not rep.regressions, [(r.id, r.measured) for r in rep.regressions]
    # acceptance: depth < 1e-2 by 7 s, observer within 1 % by 2 s, dead-zone < 1e-2 after 15 s
    for cid in ("C1", "C2", "C3", "C4", "C6", "C9"):
        assert c[cid].verdict == "pass", (cid, c[cid].measured)
    for cid in ("F1", "F2", "F3", "F4", "F7", "F9"):
        assert c[cid].verdict == "finding", (cid, c[cid].measured)
    assert c["C5"].verdict == "not_reproducible"
    m = rep.metrics.set_index("case")
    assert m.loc["B_x001", "T_e1_1e-2"] <= 7.0 and m.loc["B_x111", "T_e1_1e-2"] <= 7.0
    assert m.loc["B_x001", "resid_15_20"] > 1e-2 > m.loc["B_eta10_x001", "resid_15_20"]
    for k in range(2, 11):
        assert list(tmp_path.glob(f"fig{k}_*.png")), k
    assert len(list(tmp_path.glob("*.nc"))) == len(m)


@pytest.mark.slow
def test_reproduce_full(tmp_path):
    rep = run_paper("auv2019", tmp_path, fast=False)
    c = _claims(rep)
    assert not rep.regressions, [(r.id, r.measured) for r in rep.regressions]
    for cid in ("C1", "C2", "C3", "C4", "C6", "C7", "C9", "C10"):
        assert c[cid].verdict == "pass", (cid, c[cid].measured)
    for cid in ("F1", "F2", "F3", "F4", "F5", "F6", "F7", "F8", "F9", "F10", "F11"):
        assert c[cid].verdict == "finding", (cid, c[cid].measured)
    m = rep.metrics.set_index("case")
    # the residual of eta = 6 < sup|D'| and its disappearance with eta = 10 (1e-3 of max|D|)
    assert m.loc["B_x001", "resid_15_20"] > 1e-2
    assert m.loc["B_eta10_x001", "resid_15_20"] < 1e-3 * m.loc["B_x001", "max_D"]
    # at the spec's dt = 1e-4 the residuals are the independent check's (docs/papers/auv2019.md §11: eta = 6: 0.033;
    # eta = 10: 0.0006, printed to one digit, so +-1e-4; phi1 = 21.01: 0.011, step-size limited, +-1e-3)
    assert m.loc["B_x001", "resid_15_20"] == pytest.approx(0.033, abs=1e-3)
    assert m.loc["B_eta10_x001", "resid_15_20"] == pytest.approx(6e-4, abs=1e-4)
    assert m.loc["B_bound12_valid_x001", "resid_15_20"] == pytest.approx(0.011, abs=1e-3)
    # the printed gamma order reproduces the spec's independent check (docs/papers/auv2019.md §11: 6.18/10.9 s, 6.01/10.5 s)
    assert m.loc["B_printed_gamma_x001", "T_e1_1e-2"] == pytest.approx(6.18, abs=0.05)
    assert m.loc["B_printed_gamma_x111", "T_e1_1e-3"] == pytest.approx(10.5, abs=0.1)


@pytest.mark.slow
def test_step_size_independence():
    """Depth and observer settling agree within 1 % between dt = 5e-4 and the scenario's 1e-4."""
    scen = load_scenario("auv2019/no_deadzone").case("B_x001")
    system, x0, cfg = scen.build()
    system = prepare_loop(system)
    T = []
    for dt, every in ((5e-4, 10), (1e-4, 50)):
        r = simulate(system, x0, dataclasses.replace(cfg, dt=dt, save_every=every))
        T.append(r.settling_online[:, 0])
    np.testing.assert_allclose(T[0], T[1], rtol=1e-2)


def test_the_bounds_follow_the_gains_of_the_scenario_file():
    """The bounds (12) and (18) of the claims read the observer's and controller's gains from
    the scenario file: with phi1 = 30 in the file, (12)'s condition phi1 > M h(phi1) holds for
    L = 0 (closed form: h = 1/phi1 + (2e/(m phi1))^(1/3), M = m = eta = 6), and (18) follows k."""
    import math

    import pandas as pd

    from timebound import bounds
    from timebound.papers.auv2019 import claim_values
    from timebound.scenarios import parse_scenario

    data = load_scenario("auv2019/no_deadzone").model_dump()
    data["observer"]["params"]["phi1"] = 30.0
    data["controller"]["params"]["k"] = [7.0, 12.0, 7.0]
    scen = parse_scenario(data)
    plants = {"B_x001": scen.case("B_x001").build()[0].plant}
    tab_a = pd.DataFrame({"case": ["B_x001", "B_x111"], "T_e1_1e-2": [6.0, 6.5]})
    tab_b = pd.DataFrame({"case": ["proposed_x001"], "T_e1_1e-2": [6.0]})
    v = claim_values(tab_a, tab_b, plants, fast=True, scen_a=scen)
    h = 1 / 30.0 + (2 * math.e / (6.0 * 30.0)) ** (1 / 3)
    assert v.get("bounds", "bound12_applicable_L0")[0] == 1.0
    assert v.get("bounds", "bound12_phi1_over_h_L0")[0] == pytest.approx(30.0 / h, rel=1e-14)
    assert 30.0 / h > 6.0
    want18 = bounds.bi_limit_chain_bound((7.0, 12.0, 7.0), (6.0, 11.0, 6.0), 0.95, 1.05).value
    assert v.get("bounds", "bound18")[0] == want18
    assert want18 != bounds.bi_limit_chain_bound((6.0, 11.0, 6.0), (6.0, 11.0, 6.0), 0.95, 1.05).value
