"""URDF -> JAX dynamics against independent references.

- Feng-Yu-Man arm URDF (written for timebound) against the closed-form ``TwoLinkArm``
  (Spong form, ``gravity_form="physical"``) to 1e-12.
- Franka Panda and UR5 URDFs of ``example-robot-data`` against Pinocchio (CRBA, RNEA,
  ``computeCoriolisMatrix``, ABA) to 1e-10 relative; Pinocchio is a test-only
  dependency and these tests skip when it (or example-robot-data) cannot be imported.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import timebound  # noqa: F401  (float64)
from timebound.plants import ParameterSwitch, feng_yu_man_arm
from timebound.plants.urdf import (
    PANDA_FINGERS,
    UrdfManipulator,
    example_robot_data_path,
    feng_yu_man_urdf_arm,
    feng_yu_man_urdf_path,
    panda,
    ur5,
)

try:
    import pinocchio as pin
except ImportError:  # pragma: no cover - the requires_pinocchio mark skips (or, under CI, fails) its tests
    pin = None

# central marks of conftest.py: skipped without the dependency, an error under CI
needs_erd = pytest.mark.requires_robots


def needs_pin(test):
    return pytest.mark.requires_pinocchio(pytest.mark.requires_robots(test))


def _rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def _batched(model, n_states, seed, span=2.0):
    rng = np.random.default_rng(seed)
    n = model.n_joints
    q = rng.uniform(-span, span, (n_states, n))
    qd = rng.uniform(-span, span, (n_states, n))
    tau = rng.uniform(-20.0, 20.0, (n_states, n))
    return q, qd, tau


@eqx.filter_jit
def _quantities_jit(model, q, qd, tau):
    def one(q, qd, tau):
        return (
            model.mass_matrix(q),
            model.coriolis_matrix(q, qd),
            model.coriolis_vector(q, qd),
            model.gravity(q),
            model.forward_dynamics(q, qd, tau),
        )

    return jax.vmap(one)(q, qd, tau)


def _quantities(model):
    """vmap'd M, C, C qd, G, forward dynamics; one compile per model structure (leaves are traced)."""
    return lambda q, qd, tau: _quantities_jit(model, q, qd, tau)


# --------------------------------------------------------------------- two-link URDF
def test_feng_yu_man_urdf_equals_closed_form():
    """URDF arm == closed-form Feng-Yu-Man arm (zhao2010, physical gravity) to 1e-12."""
    urdf = feng_yu_man_urdf_arm()
    closed = feng_yu_man_arm(gravity_form="physical")
    assert urdf.joint_names == ("joint1", "joint2")
    np.testing.assert_allclose(urdf.armature, [5.0, 5.0], rtol=0, atol=0)
    q, qd, tau = _batched(urdf, 64, seed=4, span=3.0)

    def ref(q, qd, tau):
        return (
            closed.mass_matrix(q),
            closed.coriolis_matrix(q, qd),
            closed.coriolis_matrix(q, qd) @ qd,
            closed.gravity(q),
            closed.forward_dynamics(q, qd, tau),
        )

    got = _quantities(urdf)(q, qd, tau)
    want = jax.jit(jax.vmap(ref))(q, qd, tau)
    for name, a, b in zip(("M", "C", "Cqd", "G", "qdd"), got, want):
        err = np.max(np.abs(np.asarray(a) - np.asarray(b)))
        assert err <= 1e-12 * max(1.0, float(np.max(np.abs(b)))), (name, err)
    pe = jax.vmap(urdf.potential_energy)(q)
    np.testing.assert_allclose(pe, jax.vmap(closed.potential_energy)(q), rtol=0, atol=1e-12)
    # tip frame = end of link 2 in the x-z plane (closed form: l1 cos q1 + l2 cos(q1+q2), ...)
    _, tip = urdf.frame_pose(q[0], "tip")
    x = 1.0 * np.cos(q[0, 0]) + 0.8 * np.cos(q[0, 0] + q[0, 1])
    z = 1.0 * np.sin(q[0, 0]) + 0.8 * np.sin(q[0, 0] + q[0, 1])
    np.testing.assert_allclose(tip, [x, 0.0, z], atol=1e-14)


def test_feng_yu_man_urdf_masses_are_leaves():
    """A mass change in the URDF model is a leaf change that tracks the closed form with other m1, m2."""
    urdf = feng_yu_man_urdf_arm()
    changed = eqx.tree_at(lambda s: s.mass, urdf, jnp.array([0.7, 2.5]))
    closed = feng_yu_man_arm(0.7, 2.5, gravity_form="physical")
    q = jnp.array([0.4, -1.2])
    np.testing.assert_allclose(changed.mass_matrix(q), closed.mass_matrix(q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(changed.gravity(q), closed.gravity(q), rtol=0, atol=1e-12)
    assert jax.tree.structure(changed) == jax.tree.structure(urdf)


def test_gravity_is_gradient_of_potential_and_mass_grad():
    """G = dV/dq (independent path: forward kinematics vs RNEA), and grad through a mass leaf."""
    arm = feng_yu_man_urdf_arm()
    q = jnp.array([0.9, 0.3])
    np.testing.assert_allclose(jax.jit(jax.grad(arm.potential_energy))(q), arm.gravity(q), rtol=0, atol=1e-12)
    # G is linear in the masses: dG/dm2 = G(m2 = 2) - G(m2 = 1) for the closed form (m2 = 0 is not a physical arm).
    def g_sum(m2):
        return jnp.sum(eqx.tree_at(lambda s: s.mass, arm, arm.mass.at[1].set(m2)).gravity(q))

    closed = lambda m2: jnp.sum(feng_yu_man_arm(0.5, m2, gravity_form="physical").gravity(q))  # noqa: E731
    np.testing.assert_allclose(jax.jit(jax.grad(g_sum))(1.5), closed(2.0) - closed(1.0), rtol=1e-12)


def test_skew_symmetry_two_link():
    """x^T (dM/dt - 2C) x = 0 with dM/dt from the closed form's M along qd (jvp)."""
    arm = feng_yu_man_urdf_arm()
    closed = feng_yu_man_arm(gravity_form="physical")
    q, qd = jnp.array([0.2, 1.1]), jnp.array([-0.7, 1.9])
    mdot = jax.jvp(closed.mass_matrix, (q,), (qd,))[1]
    s = mdot - 2 * eqx.filter_jit(arm.coriolis_matrix)(q, qd)
    np.testing.assert_allclose(s, -s.T, atol=1e-12)


def test_parser_errors_name_the_field():
    bad_type = """<robot name="r"><link name="a"/><link name="b"/>
      <joint name="j" type="floating"><parent link="a"/><child link="b"/></joint></robot>"""
    with pytest.raises(ValueError, match=r"joint\['j'\]\.type='floating'"):
        UrdfManipulator.from_urdf(bad_type)
    missing = """<robot name="r"><link name="a"/>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint></robot>"""
    with pytest.raises(ValueError, match="link 'b'"):
        UrdfManipulator.from_urdf(missing)
    bad_xyz = """<robot name="r"><link name="a"/><link name="b"/>
      <joint name="j" type="revolute"><origin xyz="0 1"/><parent link="a"/><child link="b"/></joint></robot>"""
    with pytest.raises(ValueError, match=r"origin\.xyz='0 1'"):
        UrdfManipulator.from_urdf(bad_xyz)
    with pytest.raises(FileNotFoundError, match="no such file"):
        UrdfManipulator.from_urdf("/nonexistent/robot.urdf")
    with pytest.raises(ValueError, match="locked_joints"):
        UrdfManipulator.from_urdf(feng_yu_man_urdf_path(), locked_joints={"nope": 0.0})
    with pytest.raises(ValueError, match="armature"):
        UrdfManipulator.from_urdf(feng_yu_man_urdf_path(), armature=[1.0])


# --------------------------------------------------------------------- Pinocchio
def _pin_model(path, locked=()):
    model = pin.buildModelFromUrdf(str(path))
    if locked:
        ids = [model.getJointId(name) for name in locked]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    return model


def _pin_config(model, names, q):
    """Pinocchio configuration from joint angles (continuous joints are (cos, sin))."""
    out = pin.neutral(model)
    for k, name in enumerate(names):
        j = model.joints[model.getJointId(name)]
        if j.nq == 2:
            out[j.idx_q : j.idx_q + 2] = [np.cos(q[k]), np.sin(q[k])]
        else:
            out[j.idx_q] = q[k]
    return out


def _velocity_order(model, names):
    return np.array([model.joints[model.getJointId(n)].idx_v for n in names])


def _pin_reference(model, names, q, qd, tau):
    data = model.createData()
    iv = _velocity_order(model, names)
    out = {"M": [], "C": [], "Cqd": [], "G": [], "qdd": [], "Mdot": []}
    for qi, vi, ti in zip(q, qd, tau):
        qp = _pin_config(model, names, qi)
        v = np.zeros(model.nv)
        v[iv] = vi
        t = np.zeros(model.nv)
        t[iv] = ti
        m = pin.crba(model, data, qp).copy()
        m = np.triu(m) + np.triu(m, 1).T
        g = pin.computeGeneralizedGravity(model, data, qp).copy()
        nle = pin.nonLinearEffects(model, data, qp, v).copy()
        c = pin.computeCoriolisMatrix(model, data, qp, v).copy()
        a = pin.aba(model, data, qp, v, t).copy()
        sel = np.ix_(iv, iv)
        out["M"].append(m[sel])
        out["C"].append(c[sel])
        out["Cqd"].append((nle - g)[iv])
        out["G"].append(g[iv])
        out["qdd"].append(a[iv])
        out["Mdot"].append((c + c.T)[sel])  # Pinocchio's C satisfies dM/dt = C + C^T
    return {k: np.array(v) for k, v in out.items()}


def _check_against_pinocchio(model, pin_model, seed, n_states=12):
    q, qd, tau = _batched(model, n_states, seed)
    ref = _pin_reference(pin_model, model.joint_names, q, qd, tau)
    m, c, cqd, g, qdd = _quantities(model)(q, qd, tau)
    errs = {
        "M": _rel(m, ref["M"]),
        "C": _rel(c, ref["C"]),
        "Cqd": _rel(cqd, ref["Cqd"]),
        "G": _rel(g, ref["G"]),
        "qdd": _rel(qdd, ref["qdd"]),
    }
    for name, err in errs.items():
        assert err < 1e-10, (name, err, errs)
    # C q' from the Christoffel matrix equals the RNEA velocity term
    np.testing.assert_allclose(jnp.einsum("bij,bj->bi", c, qd), cqd, rtol=0, atol=1e-10 * np.abs(cqd).max())
    # skew-symmetry of dM/dt - 2C, with dM/dt from Pinocchio (independent)
    s = ref["Mdot"] - 2 * np.asarray(c)
    assert np.max(np.abs(s + np.swapaxes(s, 1, 2))) < 1e-10 * np.abs(ref["Mdot"]).max()
    return errs


@needs_pin
def test_panda_matches_pinocchio():
    """Franka Panda (7 joints, fingers locked at 0 as in Pinocchio's buildReducedModel)."""
    model = panda()
    assert model.n_joints == 7
    path = example_robot_data_path("panda_description/urdf/panda.urdf")
    _check_against_pinocchio(model, _pin_model(path, PANDA_FINGERS), seed=7)


@needs_pin
def test_ur5_matches_pinocchio():
    model = ur5()
    assert model.n_joints == 6
    path = example_robot_data_path("ur_description/urdf/ur5_robot.urdf")
    _check_against_pinocchio(model, _pin_model(path), seed=5)


@needs_pin
def test_feng_yu_man_urdf_matches_pinocchio_with_armature():
    """Pinocchio reads the same URDF (ignoring the armature extension); with Model.armature = J it agrees."""
    model = feng_yu_man_urdf_arm()
    pm = _pin_model(feng_yu_man_urdf_path())
    np.testing.assert_array_equal(pm.armature, [0.0, 0.0])  # the extension is invisible to urdfdom
    pm.armature = np.array([5.0, 5.0])
    pm.gravity.linear = np.array([0.0, 0.0, -9.8])
    _check_against_pinocchio(model, pm, seed=3)


@needs_pin
def test_panda_payload_matches_pinocchio():
    """A 2.5 kg payload at an offset from the flange == Pinocchio inertia appended to joint 7."""
    com = np.array([0.01, -0.02, 0.05])
    inertia = np.diag([0.004, 0.005, 0.003])
    model = panda(payload_mass=2.5, payload_com=com, payload_inertia=inertia)
    pm = _pin_model(example_robot_data_path("panda_description/urdf/panda.urdf"), PANDA_FINGERS)
    frame = pm.frames[pm.getFrameId("panda_link8")]
    payload = pin.Inertia(2.5, com, inertia)
    pm.inertias[frame.parentJoint] = pm.inertias[frame.parentJoint] + frame.placement.act(payload)
    _check_against_pinocchio(model, pm, seed=11)  # same shapes as the Panda test: one compile


_m = eqx.filter_jit(lambda model, q: model.mass_matrix(q))
_g = eqx.filter_jit(lambda model, q: model.gravity(q))


@needs_erd
def test_payload_switch_and_mass_scale_are_leaf_changes():
    before = panda()
    after = panda(payload_mass=3.0)
    switch = ParameterSwitch(before, after, t_switch=1.0)  # same structure, only leaves differ
    q = jnp.full(7, 0.3)
    np.testing.assert_allclose(_g(switch.active(jnp.array(2.0)), q), _g(after, q), rtol=0, atol=0)
    # zero payload leaves the robot unchanged; uniform density scaling scales M and G exactly
    bare = UrdfManipulator.from_urdf(
        example_robot_data_path("panda_description/urdf/panda.urdf"),
        locked_joints={n: 0.0 for n in PANDA_FINGERS},
    )
    np.testing.assert_allclose(_m(before, q), _m(bare, q), rtol=1e-13, atol=1e-13)
    scaled = before.with_mass_scale(0.8)
    np.testing.assert_allclose(_m(scaled, q), 0.8 * _m(before, q), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(_g(scaled, q), 0.8 * _g(before, q), rtol=1e-13, atol=1e-13)
    # payload gravity torque on joint 2 at q = 0 posture... checked against statics:
    # G_payload = J_p(q)^T (m g e_z) with J_p the flange position Jacobian (autodiff of FK)
    m = 3.0
    flange = lambda qq: before.frame_pose(qq, "panda_link8")[1]  # noqa: E731
    jac = jax.jit(jax.jacfwd(flange))(q)
    expected = jac.T @ (m * jnp.array([0.0, 0.0, 9.81]))
    np.testing.assert_allclose(_g(after, q) - _g(before, q), expected, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="frame='panda_link0'"):
        before.with_payload(1.0, frame="panda_link0")


def test_panda_dynamics_trace_to_array_code_without_gathers():
    """The tree recursions are static-mask sums (issue 18): the Panda's forward dynamics traces
    to no gather, scatter or dynamic slice (which the C translation cannot take and which made
    XLA slow), and its lowered program keeps few reductions (a regression bound between the
    vectorised form's 34 and the body-by-body unrolled form's 107)."""
    from timebound.plants.urdf import panda

    model = panda()

    def fd(q, qd, tau):
        return model.forward_dynamics(q, qd, tau)

    closed = jax.make_jaxpr(fd)(jnp.zeros(7), jnp.zeros(7), jnp.zeros(7))
    seen = set()

    def walk(j):
        for e in j.eqns:
            seen.add(e.primitive.name)
            for v in e.params.values():
                for sub in v if isinstance(v, (tuple, list)) else (v,):
                    if hasattr(sub, "eqns"):
                        walk(sub)
                    elif hasattr(sub, "jaxpr") and hasattr(sub.jaxpr, "eqns"):
                        walk(sub.jaxpr)

    walk(closed.jaxpr)
    assert not seen & {"gather", "scatter", "scatter-add", "scatter_add", "dynamic_slice", "dynamic_update_slice"}, seen
    hlo = jax.jit(fd).lower(jnp.zeros(7), jnp.zeros(7), jnp.zeros(7)).as_text()
    # 34 reductions now; the body-by-body unrolled form (e595ca9) lowered to 107
    assert hlo.count("stablehlo.reduce") < 60, hlo.count("stablehlo.reduce")
