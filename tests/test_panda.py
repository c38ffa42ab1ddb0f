"""Panda scenarios: paper designs on the 7-joint Franka Panda (example-robot-data URDF).

The acceptance criterion: every joint's tracking error below 1e-3 rad after settling,
through a 2 kg payload picked up at the flange and a windowed disturbance, with a nominal
model at 80 % mass. The default run checks that the scenarios build the stated models (payload at the
flange, 80 % nominal masses, the window); every closed-loop run is a slow test, since
compiling one 7-joint loop alone takes longer than the default run's 10 s budget per test
(74 s for the FTSM + FTDO loop on the reduced timeline on the shared machine).
"""

from __future__ import annotations

import numpy as np
import pytest

import timebound  # noqa: F401  (float64)
from timebound.papers import panda as P
from timebound.plants import ParameterSwitch

# every test needs the Panda URDF: skipped without example-robot-data, an error under CI (conftest.py)
pytestmark = pytest.mark.requires_robots


def test_scenarios_build_the_stated_models():
    """Plant = payload switch at the flange, nominal = 80 % masses: checked on the built blocks."""
    import jax.numpy as jnp

    for file in P.FILES:
        system, x0, cfg = P.panda_scenario(file).build()
        plant, ctrl = system.plant, system.controller
        assert isinstance(plant, ParameterSwitch) and float(plant.t_switch) == 4.0
        before, after = plant.before, plant.after
        # the payload adds 2 kg to the last body only
        np.testing.assert_allclose(np.asarray(after.mass - before.mass), [0, 0, 0, 0, 0, 0, 2.0], atol=1e-12)
        model = ctrl.model if hasattr(ctrl, "model") else ctrl.nominal.model
        np.testing.assert_allclose(np.asarray(model.mass), 0.8 * np.asarray(before.mass), rtol=1e-14)
        np.testing.assert_allclose(np.asarray(model.armature), 0.1, rtol=0)
        assert x0.shape == (14,) and cfg.t1 == 10.0
        w = system.disturbance(jnp.asarray(6.5), jnp.asarray(x0))
        np.testing.assert_allclose(np.asarray(w), 2.0 * np.sin(10.0 * 6.5), rtol=1e-12)
        assert np.all(np.asarray(system.disturbance(jnp.asarray(5.0), jnp.asarray(x0))) == 0)


def _check_run(run):
    err = P.max_error_after_settling(run)
    assert run.result.status == "ok"
    assert np.all(err < 1e-3), (run.file, err)
    # the payload did happen: it moves the error off its level of the 50 ms before the pick-up
    res, t_switch = run.result, run.timeline[1]
    before = np.abs(res["e"][(res.time >= t_switch - 0.05) & (res.time < t_switch)]).max()
    after = np.abs(res["e"][(res.time >= t_switch) & (res.time < t_switch + 0.5)]).max()
    assert after > 2 * before, (run.file, before, after)
    row = P.metrics_row(run)
    assert all(np.isfinite(v) for k, v in row.items() if k.startswith("max_err_"))
    return err


@pytest.mark.slow  # ~25 s unloaded, 74 s on the shared machine: the compile of the 7-joint loop dominates
def test_ftsm_ftdo_fast_timeline_tracks_below_1e3():
    """Integral FTSM + FTDO (wang2024) on the reduced timeline: |e| < 1e-3 rad after 1.5 s on every joint."""
    runs = P.run_designs(("ftsm_ftdo",), fast=True)
    _check_run(runs["ftsm_ftdo"])


def test_fxtidtc_fxtesdo_panda_gains_keep_the_seed_conditions():
    """The Panda gains of P3 (scenario flags): FxTIDTC (19) c1, c2 = 160, 80 (C3: A_c Hurwitz,
    exponents C4 of docs/papers/gao2021.md kept) and FxTESDO (6) gains with C2 of eq. (7) holding with a 3x margin,
    k1 k2 / (k3 lambda_M) = 150 * 15000 / (74600 * 10)."""
    system, _, _ = P.panda_scenario("fxtidtc_fxtesdo").build()
    ctrl, obs = system.controller, system.observer
    np.testing.assert_array_equal(np.asarray(ctrl.c1), 160.0)
    np.testing.assert_array_equal(np.asarray(ctrl.c2), 80.0)
    assert (ctrl.alpha_c, ctrl.beta_c) == (0.8, 1.2)
    np.testing.assert_allclose(obs.gain_margin(), 150 * 15000 / (74600 * 10), rtol=1e-12)
    assert obs.gain_margin() > 3.0


# P3 was a strict xfail with the paper gains (80, 40): 1.19e-3 rad (full) / 1.24e-3 rad (fast) on
# joint 4 for ~0.1 s after the payload. The Panda design doubles the controller gains (scenario flag).
DESIGNS = list(P.FILES)


@pytest.mark.slow
@pytest.mark.parametrize("file", [d for d in DESIGNS if d != "ftsm_ftdo"])
def test_other_designs_fast_timeline(file):
    _check_run(P.run_designs((file,), fast=True)[file])


@pytest.mark.slow
@pytest.mark.parametrize("file", DESIGNS)
def test_full_timeline_tracks_below_1e3(file):
    """Full 10 s scenarios: payload at 4 s, window 6-7 s, |e| < 1e-3 rad from 2 s on."""
    _check_run(P.run_designs((file,))[file])


@pytest.mark.slow
def test_verify_campaign_reduced(tmp_path):
    df = P.run_verify_campaign(tmp_path, fast=True)
    assert len(df) == 8
    assert set(df["status"]) == {"ok"}
    assert np.all(np.isfinite(df["settling"].to_numpy(dtype=float)))
    assert np.all(df["settling"].to_numpy(dtype=float) < 3.0)


@pytest.mark.slow
def test_reproduce_panda_fast(tmp_path):
    from timebound.papers import run_paper

    report = run_paper("panda", tmp_path, fast=True)
    assert {c.id for c in report.claims} == {"P1", "P2", "P3", "L1", "L2", "L3"}  # ideal actuator, then within the torque limits
    assert (tmp_path / "report.md").exists()
