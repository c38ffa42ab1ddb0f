"""verify on loops whose plant switches parameters (the Panda scenarios, zhao2010 Case 3): the
guarantee context holds the plant that acts over the campaign's horizon, and the packaged
Panda RFTSC campaign (panda-rftsc, 1 kHz) is built with its bound stated."""

from __future__ import annotations

import numpy as np
import pytest

from timebound.plants.base import ParameterSwitch
from timebound.scenarios import load_scenario
from timebound.verify.providers import context_for, loop_guarantee, plant_over


def test_context_holds_the_plant_acting_over_the_horizon():
    # zhao2010 Case 3: payload switch at t = 5 s (before: plant without, after: with the payload)
    system, x0, _ = load_scenario("zhao2010/case3").case("rftsc").build()
    plant = system.plant
    assert isinstance(plant, ParameterSwitch) and float(plant.t_switch) == 5.0
    assert plant_over(plant, 0.0, 4.0) is plant.before  # the switch lies after the horizon
    assert plant_over(plant, 5.0, 8.0) is plant.after  # active from t_switch on (t >= t_switch)
    assert plant_over(plant, 0.0, 5.0) is plant  # the last RK4 stage at t1 = t_switch sees `after`
    assert plant_over(plant, 0.0, 10.0) is plant
    ctx = context_for(system, 0.0, 4.0, 1e-3)
    assert ctx.plant is plant.before
    # the before plant's bias at rest is its gravity torque: the active model's, not the switch's
    q = np.array([0.3, -0.2])
    np.testing.assert_array_equal(np.asarray(ctx.plant.bias(q, np.zeros(2))), np.asarray(plant.active(0.0).bias(q, np.zeros(2))))


def test_rftsc_guarantee_on_a_switching_plant_reports_the_gravity_mismatch_of_the_acting_plant():
    # RFTSC (17)'s Theorem 2 asks the plant for its gravity at the set-point; a ParameterSwitch
    # plant has no `bias`, so before the fix building any verify campaign on a payload scenario
    # (panda/rftsc, zhao2010 Case 3) raised AttributeError. Over [0, 4] s the acting plant is
    # Case 3's payload-free arm: the reported mismatch is ||G0(q_d) - G_before(q_d)||.
    from timebound.scenarios.schema import parse_scenario

    data = load_scenario("zhao2010/case3").case("rftsc").model_dump()
    data["reference"]["params"]["delay"] = [0.0, 0.0]  # Theorem 2 needs a set-point (A4)
    system, x0, _ = parse_scenario(data, source="case3 set-point").build()
    g = loop_guarantee(system, x0[None, :], 0.0, 4.0, 1e-3)
    assert g.theorem == "zhao2010 Theorem 2"
    (a3,) = [h for h in g.hypotheses if h.name == "(A3) covers the model error"]
    qd, zero = np.array([1.0, 1.0]), np.zeros(2)
    model, plant = system.controller.model, system.plant
    rho_before = float(np.linalg.norm(np.asarray(model.bias(qd, zero)) - np.asarray(plant.before.bias(qd, zero))))
    rho_after = float(np.linalg.norm(np.asarray(model.bias(qd, zero)) - np.asarray(plant.after.bias(qd, zero))))
    assert f"{rho_before:.4g}" != f"{rho_after:.4g}"  # the two plants are told apart
    assert f"||rho|| = {rho_before:.4g} (gravity mismatch)" in a3.detail[0]
    assert not bool(a3.holds[0])  # the model is not the plant: (A3) is not guaranteed


def test_panda_rftsc_campaign_regulates_the_ready_pose():
    # the campaign sets the move's goal to its start (a set-point, A4): the Franka ready pose
    # (0, -pi/4, 0, -3 pi/4, 0, pi/2, pi/4) to 3 decimals, as panda/rftsc.toml states it
    import tomllib
    from pathlib import Path

    from timebound.verify.packaged import panda_rftsc

    toml = Path(__file__).resolve().parents[1] / "src/timebound/scenarios/data/panda/rftsc.toml"
    start = tomllib.loads(toml.read_text())["reference"]["params"]["start"]
    for fast in (False, True):
        assert panda_rftsc(fast=fast).overrides == {"reference.params.goal": start}
    np.testing.assert_allclose(start, np.pi * np.array([0.0, -0.25, 0.0, -0.75, 0.0, 0.5, 0.25]), atol=5e-4)


@pytest.mark.slow
@pytest.mark.requires_robots
def test_packaged_panda_rftsc_campaign_at_1khz_settles_every_run(tmp_path):
    # panda-rftsc (fast: 24 runs, 12 radii 0.0013..1.3 rad) at the Panda's 1 kHz rate within its
    # torque limits: every run stays bounded and ends inside 1e-2 rad (at 1 ms the sampled
    # unit-vector term chatters; with the ideal actuator 3 of 1000 runs ended just outside P1's
    # 1e-3 rad, so 1e-3 is not asserted per run); the bound is not applicable and the report
    # says why ((A3) would have to cover the 20 % model error)
    from timebound.verify import Campaign, run_verify
    from timebound.verify.packaged import panda_rftsc

    spec = panda_rftsc(fast=True)
    full = panda_rftsc()
    assert (full.runs, full.dt, full.t1, spec.dt) == (10_000, 1e-3, 3.0, 1e-3)
    out = run_verify(Campaign.from_spec(spec), tmp_path, progress=False)
    df = out.summary
    assert (df["status"] == "ok").all() and (df["verdict"] == "no_bound").all()
    assert df["final_err"].max() < 1e-2 and (df["band_reached"] <= 1e-2).all()
    assert "(A3) would have to cover the model error" in df["bound_reason"].iloc[0]
