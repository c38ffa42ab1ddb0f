"""The physics paper ``panda_mujoco`` (papers/panda_mujoco.py): MuJoCo's friction and contact
torques against closed forms, the lumped disturbance it computes against the friction law, and its
claims on cases built to fail."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from timebound.papers import panda_mujoco as pm
from timebound.report import MetricTable, evaluate_claim
from timebound.scenarios import load_scenario
from timebound.sim import Result

pytestmark = [pytest.mark.requires_mujoco, pytest.mark.requires_robots]

PRESSED = np.array([0.0, -0.485, 0.0, -2.356, 0.0, 1.571, 0.785])  # the goal of the case table: flange at z = 0.488 m


def _claim(file: str, claim_id: str):
    return next(c for c in load_scenario(f"panda_mujoco/{file}").claims if c.id == claim_id)


def test_friction_torque_equals_frictionloss_when_sliding():
    """MuJoCo's dry friction (frictionloss, a box-constrained force per joint): while a joint slides
    fast enough for the box to be active, its constraint torque is -frictionloss * sign(q'), exactly."""
    from timebound.plants.mujoco import mujoco_plant

    friction = np.array([0.5, 1.0, 2.0, 3.0, 0.2, 0.3, 0.4])
    plant = mujoco_plant("panda", frictionloss=friction, armature=0.1)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = PRESSED + rng.uniform(-0.3, 0.3, 7)
        qd = rng.choice([-1.0, 1.0], 7) * rng.uniform(1.0, 2.0, 7)
        x = np.concatenate([q, qd])
        got = np.asarray(plant.constraint_torque(x, np.zeros(7)))
        np.testing.assert_allclose(got, -friction * np.sign(qd), rtol=0, atol=1e-12)


def test_static_contact_torque_is_jacobian_transpose_of_the_reported_contact_force():
    """On the table, at rest: qfrc_constraint = J_c(q)^T f with f = f_n n the force MuJoCo reports
    for the contact (mj_contactForce, its frame's normal n) and J_c the translational Jacobian of
    the contact point fixed to the flange, from the project's URDF kinematics (jax.jacfwd of
    frame_pose), not from MuJoCo."""
    import mujoco

    from timebound.plants import panda
    from timebound.plants.mujoco import mujoco_plant
    from timebound.plants.urdf import PANDA_FLANGE

    robot = panda()
    z = float(np.asarray(robot.frame_pose(PRESSED, PANDA_FLANGE)[1])[2])
    plant = mujoco_plant("panda", armature=0.1, table=True, table_height=z - 0.01)
    engine = plant.model
    engine.set_parameters(*[np.asarray(getattr(plant, f)) for f in (
        "armature", "damping", "frictionloss", "torque_limit", "payload_mass", "payload_com", "table_height", "contact_timeconst")])
    data = engine.py_data
    data.qpos[:], data.qvel[:], data.ctrl[:], data.qfrc_applied[:] = PRESSED, 0.0, 0.0, 0.0
    mujoco.mj_forward(engine.model, data)
    assert data.ncon == 1
    contact = data.contact[0]
    force = np.zeros(6)
    mujoco.mj_contactForce(engine.model, data, 0, force)
    normal = np.asarray(contact.frame[:3])
    # the force acts on geom2 (the end-effector sphere) along the normal, which points from geom1 to geom2
    assert contact.geom2 == engine.ee_geom and force[0] > 0
    rot0, pos0 = (np.asarray(a) for a in robot.frame_pose(PRESSED, PANDA_FLANGE))
    local = rot0.T @ (np.asarray(contact.pos) - pos0)

    def point(q):
        rot, pos = robot.frame_pose(q, PANDA_FLANGE)
        return pos + rot @ local

    jac = np.asarray(jax.jacfwd(point)(PRESSED))
    want = jac.T @ (force[0] * normal)
    got = np.asarray(plant.constraint_torque(np.concatenate([PRESSED, np.zeros(7)]), np.zeros(7)))
    np.testing.assert_allclose(got, np.asarray(data.qfrc_constraint), rtol=0, atol=1e-12)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.max(np.abs(want)))


def test_lumped_disturbance_of_an_exact_model_is_the_friction_law():
    """physics_signals' rho = M0 q'' + C0 q' + G0 - u with the controller's model equal to MuJoCo's
    rigid body (masses at 100 %, armature 0.2 as the case friction's): what is left is the joint
    friction, rho = -b q' - f sign(q') (viscous b = 0.5, dry f = 0.5) while every joint slides."""
    scen = load_scenario("panda_mujoco/ftsm_ftdo").case("friction").with_overrides({
        "controller.params.model.params": {"armature": 0.2, "mass_scale": 1.0}})
    system, _, cfg = scen.build()
    rng = np.random.default_rng(5)
    k = 40
    q = PRESSED + rng.uniform(-0.3, 0.3, (k, 7))
    qd = rng.choice([-1.0, 1.0], (k, 7)) * rng.uniform(1.0, 2.0, (k, 7))
    u = np.zeros((k, 7))
    time = np.linspace(0.0, 4.0, k)  # both sides of the (here empty) payload switch at 3 s
    res = Result(time, {"q": q, "qd": qd, "u": u}, {})
    run = pm.PhysicsRun("ftsm_ftdo", "friction", res, system, cfg, scen, fast=False)
    phys = pm.physics_signals(run, pm.nominal_terms())
    np.testing.assert_allclose(phys["rho"], -0.5 * qd - 0.5 * np.sign(qd), rtol=0, atol=1e-9)
    np.testing.assert_allclose(phys["constraint"], -0.5 * np.sign(qd), rtol=0, atol=1e-12)


def test_settling_claim_fails_on_an_error_above_the_band_and_passes_below():
    """The claim data of F2 (scenario file): max |e| after the move < 1e-3 rad on every joint and the
    run finished. An error of 2e-3 rad on one joint fails it (a regression: expected to hold)."""
    claim = _claim("ftsm_ftdo", "F2")

    def table(err):
        t = MetricTable()
        t.add("ftsm_ftdo.friction", "max_err_after_settle", err)
        t.add("ftsm_ftdo.friction", "run_ok", 1.0)
        t.add("ftsm_ftdo.friction", "settle_1e-3_max", 1.1)
        return t

    bad = evaluate_claim(claim, table([1e-4] * 6 + [2e-3]))
    assert bad.verdict == "fail" and bad.regression
    assert evaluate_claim(claim, table([9e-4] * 7)).verdict == "pass"


def test_observer_claim_reads_the_relative_error_against_ten_percent():
    claim = _claim("fxtidtc_fxtesdo", "O3")
    for rel, verdict in ((0.05, "pass"), (0.2, "fail")):
        t = MetricTable()
        for metric, value in (("dhat_contact_rel_rms", rel), ("dhat_rho_rel_rms", rel), ("contact_torque_peak", [1.0] * 7)):
            t.add("fxtidtc_fxtesdo.table", metric, value)
        assert evaluate_claim(claim, t).verdict == verdict


@pytest.mark.slow
def test_motors_weaker_than_gravity_fail_the_limits_claim():
    """A case built to fail: MuJoCo's motors limited to 1 N m on every joint, far below the
    gravity torque of the shoulder and elbow at the ready pose (tens of N m, from the project's
    URDF model): the arm cannot hold itself up, so claim L2 (max |e| < 1e-3 rad within the limits)
    fails, with an error of more than 0.25 rad on joint 2 or a run that did not finish."""
    from timebound.plants import panda
    from timebound.sim import simulate

    scen = pm.physics_scenario("ftsm_ftdo", "torque_limits", fast=True)
    x0 = np.asarray(scen.initial_state)
    gravity = np.asarray(panda(armature=[0.1] * 7).bias(x0[:7], np.zeros(7)))
    assert np.max(np.abs(gravity[[1, 3]])) > 10.0
    scen = scen.with_overrides({"plant.params.before.params.torque_limit": 1.0, "plant.params.after.params.torque_limit": 1.0})
    system, x0, cfg = scen.build()
    res = simulate(system, x0, cfg)
    run = pm.PhysicsRun("ftsm_ftdo", "torque_limits", res, system, cfg, scen, fast=True)
    values = pm.claim_values({run.name: run}, {run.name: pm.physics_signals(run, pm.nominal_terms())})
    err = values.get(run.name, "max_err_after_settle")
    assert not res.ok or err[1] > 0.25
    got = evaluate_claim(_claim("ftsm_ftdo", "L2"), values)
    assert got.verdict == "fail" and got.regression


@pytest.mark.slow
def test_fast_reproduction_reports_every_claim(tmp_path):
    """The whole paper, fast timeline: every claim evaluated; the table's settling claims fail (the
    goal is below the table: the error after the move is at least the gap the arm cannot close)
    and are not regressions (expect = violated)."""
    from timebound.papers import run_paper

    rep = run_paper("panda_mujoco", tmp_path, fast=True)
    verdicts = {c.id: c for c in rep.claims}
    assert set(verdicts) == {f"{x}{k}" for x in "FMTLH" for k in (1, 2, 3)} | {"O2", "O3"}
    for k in (1, 2, 3):
        assert verdicts[f"T{k}"].verdict == "fail" and not verdicts[f"T{k}"].regression
    assert not rep.regressions, [c.id for c in rep.regressions]  # every claim expected to hold holds on the fast timeline
    assert (tmp_path / "report.md").is_file() and (tmp_path / "panda_mujoco.png").is_file()
