"""Tests of the backstepping laws of Zhao et al. (zhao2010) and Hong et al.'s nonsmooth PD.

Independent sources: hand-computed torques from the paper's parameters (docs/papers/zhao2010.md §9.2, §12),
Lyapunov identities (14) and (23) evaluated through the *plant's* forward dynamics, the
closed form of the linear ASC loop (matrix exponential), a plain-NumPy RK4 integration of
the closed loop (9), and the Theorem 1 numbers derived in docs/papers/zhao2010.md §4.4.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

from timebound.controllers.backstepping import (
    ASC,
    FTSC,
    RFTSC,
    HongNonsmoothPD,
    RobustASC,
    SaturatedFTSC,
    robust_term,
    theorem_settling_time_bound,
    uncertainty_bound,
    virtual_control_rate,
)
from timebound.metrics import settling_time
from timebound.plants import Manipulator, feng_yu_man_arm
from timebound.signals import Step
from timebound.sim import ClosedLoop, SimConfig, simulate

ALPHA = 0.6
REF0 = jnp.zeros((1, 2))


def _sig(x, a):
    return np.sign(x) * np.abs(x) ** a


def _mass_numpy(m1, m2, q2, r1=1.0, r2=0.8, J1=5.0, J2=5.0):
    """docs/papers/zhao2010.md §9.1 inertia matrix, written out again (second implementation)."""
    a11 = (m1 + m2) * r1**2 + m2 * r2**2 + 2 * m2 * r1 * r2 * np.cos(q2) + J1
    a12 = m2 * r2**2 + m2 * r1 * r2 * np.cos(q2)
    a22 = m2 * r2**2 + J2
    return np.array([[a11, a12], [a12, a22]])


def _gravity_printed(m1, m2, q, g=9.8, r1=1.0, r2=0.8):
    g2 = m2 * r2 * np.cos(q[0] + q[1])
    return g * np.array([(m1 + m2) * r1 * np.cos(q[1]) + g2, g2])


# --------------------------------------------------------------------------- plant vs spec §9
def test_feng_yu_man_arm_matches_spec_section_9():
    arm = feng_yu_man_arm(0.4, 1.2, gravity_form="printed")
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(arm.mass_matrix(jnp.asarray(q)), _mass_numpy(0.4, 1.2, q[1]), rtol=1e-14)
    np.testing.assert_allclose(arm.gravity(jnp.asarray(q)), _gravity_printed(0.4, 1.2, q), rtol=1e-14)
    # spec §12 hand check at q = 0: alpha11 = 9.288, alpha12 = 1.728, alpha22 = 5.768
    np.testing.assert_allclose(arm.mass_matrix(jnp.zeros(2)), [[9.288, 1.728], [1.728, 5.768]], atol=1e-12)
    # spec §9.2: G0_1(0) = 9.8 (1.6 + 0.96) = 25.088
    assert float(arm.gravity(jnp.zeros(2))[0]) == pytest.approx(25.088, abs=1e-12)


# --------------------------------------------------------------------------- rule (8)
def test_virtual_control_rate_branches_of_rule_8():
    k1, delta = jnp.array([2.0, 2.0, 2.0]), jnp.array([1e-3, 1e-3, 1e-3])
    x1 = jnp.array([0.04, 0.0, 0.3])
    x1d = jnp.array([-0.5, 0.7, 0.0])
    lit = virtual_control_rate(x1, x1d, k1, ALPHA, delta, "literal")
    # branch 1: -k alpha |x|^(alpha-1) x'; branch 2: delta replaces |x|; branch 3: x' = 0 -> 0
    want = [-2 * ALPHA * 0.04 ** (ALPHA - 1) * -0.5, -2 * ALPHA * 1e-3 ** (ALPHA - 1) * 0.7, 0.0]
    np.testing.assert_allclose(lit, want, rtol=1e-13)
    # floor variant: max(|x|, delta); identical when |x| > delta
    x1s = jnp.array([1e-5, 0.0, 0.3])
    flo = virtual_control_rate(x1s, x1d, k1, ALPHA, delta, "floor")
    np.testing.assert_allclose(flo[:2], -2 * ALPHA * 1e-3 ** (ALPHA - 1) * np.array([-0.5, 0.7]), rtol=1e-13)
    lit_s = virtual_control_rate(x1s, x1d, k1, ALPHA, delta, "literal")
    # the literal rule keeps |x|^(alpha-1): larger by (1e-5 / 1e-3)^(alpha - 1) = 6.31 near 0
    assert float(lit_s[0] / flo[0]) == pytest.approx((1e-5 / 1e-3) ** (ALPHA - 1), rel=1e-12)


def test_virtual_control_rate_is_the_time_derivative_of_phi():
    """Away from 0, rule (8) equals d/dt of phi = -K1 sig(x1)^alpha (forward-mode autodiff)."""
    k1 = jnp.array([1.8, 0.7])
    x1, x1d = jnp.array([-0.8, 0.25]), jnp.array([0.3, -1.1])
    phi = lambda x: -k1 * jnp.sign(x) * jnp.abs(x) ** ALPHA  # noqa: E731
    _, dphi = jax.jvp(phi, (x1,), (x1d,))
    np.testing.assert_allclose(virtual_control_rate(x1, x1d, k1, ALPHA, jnp.full(2, 1e-3)), dphi, rtol=1e-12)


# --------------------------------------------------------------------------- printed peak torques at t = 0
def test_rftsc_initial_torque_matches_hand_computation():
    """docs/papers/zhao2010.md §9.2/§12: tau_1(0) = 9.288 * 3.561 + 25.09 + 0.86 = 59.03 N m (RFTSC, K = 1.8)."""
    nom = feng_yu_man_arm(0.4, 1.2)
    ctrl = RFTSC(nom, 1.8, 1.8, ALPHA, (0.9, 0.1, 0.1))
    ref = jnp.array([[1.0, 0.0]])
    tau = np.asarray(ctrl.control(0.0, None, jnp.zeros(4), ref, jnp.zeros(2)))
    M = _mass_numpy(0.4, 1.2, 0.0)
    demand = np.array([1 + 1.8 * 1.8**ALPHA, 0.0])  # -x1 - K2 sig(z)^a, z = (-1.8, 0)
    z = np.array([-1.8, 0.0])
    w = np.linalg.solve(M, z)
    tau1 = -0.9 * w / np.linalg.norm(w)
    want = M @ demand + _gravity_printed(0.4, 1.2, np.zeros(2)) + tau1
    np.testing.assert_allclose(tau, want, rtol=1e-12)
    assert tau[0] == pytest.approx(59.03, abs=0.01)
    assert tau1[0] == pytest.approx(0.86, abs=0.005)


def test_robust_asc_initial_torque_is_184():
    """Robust ASC, K = 4: 9.288 * 17 + 25.09 + 0.86 = 183.85 N m (the printed 184)."""
    ctrl = RobustASC(feng_yu_man_arm(0.4, 1.2), 4.0, 4.0)
    tau = ctrl.control(0.0, None, jnp.zeros(4), jnp.array([[1.0, 0.0]]), jnp.zeros(2))
    assert float(tau[0]) == pytest.approx(9.288 * 17 + 25.088 + 0.8617, abs=0.01)


def test_rftsc_with_zero_bound_is_ftsc_remark_10():
    nom = feng_yu_man_arm(0.4, 1.2)
    y = jnp.array([0.2, -0.4, 0.5, 0.1])
    ref = jnp.array([[1.0, 1.0]])
    a = RFTSC(nom, [1.8, 1.2], 1.8, ALPHA, (0.0, 0.0, 0.0)).control(0.0, None, y, ref, jnp.zeros(2))
    b = FTSC(nom, [1.8, 1.2], 1.8, ALPHA).control(0.0, None, y, ref, jnp.zeros(2))
    np.testing.assert_allclose(a, b, rtol=1e-14)


# --------------------------------------------------------------------------- Lyapunov identities
def _vdot(ctrl, plant, y, ref, z_of):
    """V' along the *plant* trajectories, V = (x1^T x1 + z^T z) / 2, by autodiff of z(q, q')."""
    n = plant.n_joints
    q, qd = y[:n], y[n:]
    tau = ctrl.control(0.0, None, y, ref, jnp.zeros(n))
    qdd = plant.forward_dynamics(q, qd, tau)
    V = lambda qq, vv: 0.5 * (jnp.sum((qq - ref[0]) ** 2) + jnp.sum(z_of(qq, vv) ** 2))  # noqa: E731
    _, vdot = jax.jvp(V, (q, qd), (qd, qdd))
    return float(vdot), q - ref[0], z_of(q, qd)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ftsc_exact_model_satisfies_lyapunov_identity_14(seed):
    rng = np.random.default_rng(seed)
    plant = feng_yu_man_arm()
    k1, k2 = jnp.array([1.8, 0.9]), jnp.array([1.2, 2.5])
    ctrl = FTSC(plant, k1, k2, ALPHA)
    y = jnp.asarray(rng.uniform(-1.5, 1.5, 4))
    ref = jnp.asarray(rng.uniform(-1, 1, (1, 2)))
    z_of = lambda q, v: v + k1 * jnp.sign(q - ref[0]) * jnp.abs(q - ref[0]) ** ALPHA  # noqa: E731
    vdot, x1, z = _vdot(ctrl, plant, y, ref, z_of)
    want = float(-jnp.sum(k1 * jnp.abs(x1) ** (1 + ALPHA)) - jnp.sum(k2 * jnp.abs(z) ** (1 + ALPHA)))
    assert vdot == pytest.approx(want, rel=1e-9, abs=1e-12)


def test_ftsc_lyapunov_identity_on_a_three_joint_manipulator():
    """General in the number of joints: a 3-DOF model given as plain functions."""

    def M(q):
        c = jnp.cos(q)
        return jnp.array([[3.0 + c[1], 0.3 * c[2], 0.1], [0.3 * c[2], 2.0, 0.2 * c[0]], [0.1, 0.2 * c[0], 1.5]])

    G = lambda q: jnp.array([2.0 * jnp.sin(q[0]), jnp.cos(q[1]), 0.5 * jnp.sin(q[2])])  # noqa: E731
    arm = Manipulator(3, M, G)
    k1, k2 = jnp.array([1.0, 2.0, 3.0]), jnp.array([2.0, 1.0, 1.5])
    ctrl = FTSC(arm, k1, k2, 0.7)
    y = jnp.array([0.3, -0.2, 0.9, 0.4, -0.6, 0.05])
    ref = jnp.array([[0.5, 0.1, -0.2]])
    z_of = lambda q, v: v + k1 * jnp.sign(q - ref[0]) * jnp.abs(q - ref[0]) ** 0.7  # noqa: E731
    vdot, x1, z = _vdot(ctrl, arm, y, ref, z_of)
    want = float(-jnp.sum(k1 * jnp.abs(x1) ** 1.7) - jnp.sum(k2 * jnp.abs(z) ** 1.7))
    assert vdot == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_rftsc_satisfies_inequality_23_when_a3_holds(seed):
    """With ||rho|| <= b0 + b1||q|| + b2||q'||^2 the robust term makes V4' <= (23)."""
    rng = np.random.default_rng(seed)
    plant = feng_yu_man_arm(0.5, 1.5)
    nom = feng_yu_man_arm(0.49, 1.48)  # small mismatch, so (A3) holds with b = (0.9, 0.1, 0.1)
    k1, k2 = jnp.array([1.8, 1.8]), jnp.array([1.8, 1.8])
    b = jnp.array([0.9, 0.1, 0.1])
    ctrl = RFTSC(nom, k1, k2, ALPHA, b)
    y = jnp.asarray(rng.uniform(-0.8, 0.8, 4))
    ref = jnp.asarray(rng.uniform(-1, 1, (1, 2)))
    q, qd = y[:2], y[2:]
    tau = ctrl.control(0.0, None, y, ref, jnp.zeros(2))
    qdd = plant.forward_dynamics(q, qd, tau)
    rho = nom.mass_matrix(q) @ qdd + nom.bias(q, qd) - tau  # eq. (2)
    assert float(jnp.linalg.norm(rho)) < float(uncertainty_bound(q, qd, b))
    z_of = lambda qq, v: v + k1 * jnp.sign(qq - ref[0]) * jnp.abs(qq - ref[0]) ** ALPHA  # noqa: E731
    vdot, x1, z = _vdot(ctrl, plant, y, ref, z_of)
    rhs = float(-jnp.sum(k1 * jnp.abs(x1) ** (1 + ALPHA)) - jnp.sum(k2 * jnp.abs(z) ** (1 + ALPHA)))
    assert vdot <= rhs + 1e-12


# --------------------------------------------------------------------------- robust term (17)/(25)
def test_robust_term_unit_vector_and_boundary_layer():
    w = jnp.array([0.3, -0.4])  # ||w|| = 0.5
    np.testing.assert_allclose(robust_term(w, 2.0), [-1.2, 1.6], rtol=1e-14)
    np.testing.assert_allclose(robust_term(jnp.zeros(2), 2.0), [0.0, 0.0])
    np.testing.assert_allclose(robust_term(w, 2.0, jnp.asarray(0.4)), [-1.2, 1.6], rtol=1e-14)  # outside layer
    np.testing.assert_allclose(robust_term(w, 2.0, jnp.asarray(1.0)), [-0.6, 0.8], rtol=1e-14)  # inside: w/eps
    # continuity at ||w|| = eps
    e = 0.5
    inside = robust_term(w * (1 - 1e-9), 2.0, jnp.asarray(e))
    outside = robust_term(w * (1 + 1e-9), 2.0, jnp.asarray(e))
    np.testing.assert_allclose(inside, outside, atol=1e-8)


def test_uncertainty_bound_at_set_point_is_1_04():
    """docs/papers/zhao2010.md finding 4: b0 + b1 ||(1, 1)|| = 0.9 + 0.1 sqrt(2) = 1.0414."""
    assert float(uncertainty_bound(jnp.ones(2), jnp.zeros(2), jnp.array([0.9, 0.1, 0.1]))) == pytest.approx(
        0.9 + 0.1 * np.sqrt(2), rel=1e-14
    )


# --------------------------------------------------------------------------- Theorem 1
def test_theorem_1_bound_numbers_of_spec_4_4():
    ctrl = FTSC(feng_yu_man_arm(), 1.8, 1.8, ALPHA)
    # x1(0) = (-1, 0), z(0) = (-1.8, 0), V2 = 2.12, gamma = 0.8, k = 2^0.8 * 1.8 = 3.134
    T = float(ctrl.settling_time_bound(jnp.array([-1.0, 0.0])))
    want = 2.12**0.2 / (2**0.8 * 1.8 * 0.2)
    assert T == pytest.approx(want, rel=1e-12)
    assert T == pytest.approx(1.854, abs=1e-3)
    # vectorised over initial conditions, and the free function agrees
    x1s = jnp.array([[-1.0, 0.0], [0.5, -0.2], [0.0, 0.0]])
    Ts = ctrl.settling_time_bound(x1s, jnp.array([[0.0, 0.0], [0.3, 0.1], [0.0, 0.0]]))
    assert Ts.shape == (3,) and float(Ts[2]) == 0.0 and float(Ts[0]) == pytest.approx(want, rel=1e-12)
    z1 = 0.3 + 1.8 * _sig(0.5, ALPHA), 0.1 + 1.8 * _sig(-0.2, ALPHA)
    T1 = theorem_settling_time_bound(1.8, 1.8, ALPHA, jnp.array([0.5, -0.2]), jnp.array(z1))
    assert float(Ts[1]) == pytest.approx(float(T1), rel=1e-12)


def _numpy_closed_loop_9(x1, z, k1, k2, a, h=1e-5, t1=4.0):
    """Plain-NumPy RK4 of x1' = -k1 sig(x1)^a + z, z' = -k2 sig(z)^a - x1 (eq. (9));
    returns the last time with max(|x1|, |z|) > 1e-6."""
    s = np.array([x1, z], dtype=float)

    def f(s):
        return np.array([-k1 * _sig(s[0], a) + s[1], -k2 * _sig(s[1], a) - s[0]])

    last = 0.0
    for k in range(int(t1 / h)):
        k1_ = f(s)
        k2_ = f(s + 0.5 * h * k1_)
        k3_ = f(s + 0.5 * h * k2_)
        k4_ = f(s + h * k3_)
        s = s + h / 6 * (k1_ + 2 * k2_ + 2 * k3_ + k4_)
        if np.max(np.abs(s)) > 1e-6:
            last = (k + 1) * h
    return last


def test_theorem_1_bound_holds_for_scalar_closed_loop_9():
    """The convergence time of (9), integrated by an independent NumPy RK4, is below the bound."""
    for x1, z, k1, k2 in [(-1.0, -1.8, 1.8, 1.8), (2.0, 0.0, 1.0, 3.0)]:
        t_conv = _numpy_closed_loop_9(x1, z, k1, k2, ALPHA, h=1e-4, t1=6.0)
        bound = float(theorem_settling_time_bound(k1, k2, ALPHA, jnp.array([x1]), jnp.array([z])))
        assert 0.5 < t_conv <= bound


def test_ftsc_exact_model_case_1_settling_and_decoupling():
    """Case 1 at dt = 1e-3: 1e-4-band settling 1.706 / 1.906 s (spec §11 C1/C2, printed 1.7 / 1.9 s);
    joint 2 does not move before its step (the joints decouple, spec §4.3; checked in continuous
    mode, where the zero-order hold adds no coupling of its own)."""
    plant = feng_yu_man_arm()
    sys_ = ClosedLoop(plant, FTSC(plant, 1.8, 1.8, ALPHA), Step([1.0, 1.0], [0.0, 0.2]))
    res = simulate(sys_, np.zeros(4), SimConfig(t1=3.0, dt=1e-3, bands=(1e-4,)))
    ts = res.settling_online[0]
    assert ts[0] == pytest.approx(1.7, abs=0.1) and ts[1] == pytest.approx(1.9, abs=0.1)
    assert ts[1] - ts[0] == pytest.approx(0.2, abs=2e-3)
    cont = simulate(sys_, np.zeros(4), SimConfig(t1=0.2, dt=1e-3, mode="continuous"))
    # non-Lipschitz sig^0.6 amplifies round-off at x1 = 0 (1e-16 -> ~1e-9); no model coupling
    assert np.max(np.abs(cont["q"][:, 1])) < 1e-7
    assert np.max(np.abs(res["q"][res.time < 0.2, 1])) < 1e-5  # ZOH at 1 ms: small but non-zero
    # joint 1 settles no later than the Theorem 1 bound (1.854 s)
    assert settling_time(res.time, res["e"][:, 0], 1e-6) <= 1.854


# --------------------------------------------------------------------------- ASC (26)
def test_asc_exact_model_matches_linear_closed_form():
    """ASC with an exact model: (x1, z) obey x1' = -K1 x1 + z, z' = -K2 z - x1 (eigenvalues -1.8 ± j)."""
    plant = feng_yu_man_arm()
    ctrl = ASC(plant, 1.8, 1.8)
    res = simulate(ClosedLoop(plant, ctrl, Step([1.0, -0.5])), np.zeros(4), SimConfig(t1=2.0, dt=1e-3, mode="continuous"))
    A = np.array([[-1.8, 1.0], [-1.0, -1.8]])
    np.testing.assert_allclose(np.linalg.eigvals(A), [-1.8 + 1j, -1.8 - 1j])
    for j, x10 in enumerate([-1.0, 0.5]):
        s0 = np.array([x10, 1.8 * x10])  # z(0) = x2 + K1 x1 = K1 x1
        for t in (0.5, 1.0, 2.0):
            k = int(round(t / 1e-3))
            want = (scipy.linalg.expm(A * t) @ s0)[0]
            assert res["e"][k, j] == pytest.approx(want, abs=1e-9)
    assert float(ctrl.decay_rate()) == pytest.approx(3.6)


# --------------------------------------------------------------------------- Remark 13
def test_saturated_ftsc_limits_and_reduces_to_ftsc_inside():
    plant = feng_yu_man_arm()
    y_far = jnp.zeros(4)
    ref = jnp.array([[1.0, 1.0]])
    sat = SaturatedFTSC(plant, 1.8, 1.8, ALPHA, limit=5.0)
    tau = sat.control(0.0, None, y_far, ref, jnp.zeros(2))
    bias = plant.bias(jnp.zeros(2), jnp.zeros(2))
    assert np.all(np.abs(np.asarray(tau - bias)) <= 5.0 + 1e-12)
    # near the target nothing saturates: identical to FTSC (7)
    y_near = jnp.array([0.999, 1.001, 0.001, -0.002])
    big = SaturatedFTSC(plant, 1.8, 1.8, ALPHA, limit=1e3)
    np.testing.assert_allclose(
        big.control(0.0, None, y_near, ref, jnp.zeros(2)), FTSC(plant, 1.8, 1.8, ALPHA).control(0.0, None, y_near, ref, jnp.zeros(2)), rtol=1e-13
    )
    unit = SaturatedFTSC(plant, 1.8, 1.8, ALPHA, limit=5.0, sat_form="unit")
    tau_u = unit.control(0.0, None, y_far, ref, jnp.zeros(2))
    assert np.all(np.abs(np.asarray(tau_u - bias)) <= 5.0 + 1e-12)


def test_saturated_ftsc_converges_locally():
    plant = feng_yu_man_arm()
    ctrl = SaturatedFTSC(plant, 1.8, 1.8, ALPHA, limit=40.0)
    res = simulate(ClosedLoop(plant, ctrl, Step([0.3, -0.2])), np.zeros(4), SimConfig(t1=4.0, dt=1e-3))
    assert np.max(np.abs(res["u"] - np.asarray(jax.vmap(plant.bias)(res["q"], res["qd"])))) <= 40.0 + 1e-9
    assert np.max(np.abs(res["e"][-1])) < 1e-6


# --------------------------------------------------------------------------- Hong et al. (4), (5)
def test_hong_inverse_dynamics_law_4_closed_loop():
    """(4) with an exact model: q'' = -l1 sig(x1)^a1 - l2 sig(q')^a2, a2 = 2 a1 / (1 + a1)."""
    plant = feng_yu_man_arm()
    ctrl = HongNonsmoothPD(plant, [3.0, 2.0], [2.5, 1.5], 0.5)
    assert float(ctrl.alpha2) == pytest.approx(2 * 0.5 / 1.5)
    y = jnp.array([0.2, 0.9, -0.3, 0.4])
    ref = jnp.array([[1.0, 1.0]])
    qdd = plant.forward_dynamics(y[:2], y[2:], ctrl.control(0.0, None, y, ref, jnp.zeros(2)))
    want = -np.array([3.0, 2.0]) * _sig(np.array([-0.8, -0.1]), 0.5) - np.array([2.5, 1.5]) * _sig(np.array([-0.3, 0.4]), 2 / 3)
    np.testing.assert_allclose(qdd, want, rtol=1e-12)


def test_hong_gravity_compensation_law_5():
    plant = feng_yu_man_arm()
    ctrl = HongNonsmoothPD(plant, 10.0, 8.0, 0.6, form="gravity_compensation")
    y = jnp.array([0.2, 0.9, -0.3, 0.4])
    tau = ctrl.control(0.0, None, y, jnp.array([[1.0, 1.0]]), jnp.zeros(2))
    a2 = 1.2 / 1.6
    want = np.asarray(plant.gravity(y[:2])) - 10 * _sig(np.array([-0.8, -0.1]), 0.6) - 8 * _sig(np.array([-0.3, 0.4]), a2)
    np.testing.assert_allclose(tau, want, rtol=1e-12)
    res = simulate(ClosedLoop(plant, ctrl, Step([1.0, 1.0])), np.zeros(4), SimConfig(t1=15.0, dt=1e-3, save_every=100))
    assert np.max(np.abs(res["e"][-1])) < 1e-3


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "make, match",
    [
        (lambda m: FTSC(m, -1.0, 1.0), "k1"),
        (lambda m: FTSC(m, 1.0, [1.0, 2.0, 3.0]), "k2"),
        (lambda m: FTSC(m, 1.0, 1.0, 1.0), "alpha"),
        (lambda m: FTSC(m, 1.0, 1.0, delta=0.0), "delta"),
        (lambda m: FTSC(m, 1.0, 1.0, singularity="clip"), "singularity"),
        (lambda m: RFTSC(m, 1.0, 1.0, b=(1.0, 2.0)), "b="),
        (lambda m: RFTSC(m, 1.0, 1.0, b=(1.0, -2.0, 0.0)), "b="),
        (lambda m: RFTSC(m, 1.0, 1.0, eps=0.0), "eps"),
        (lambda m: SaturatedFTSC(m, 1.0, 1.0, limit=0.0), "limit"),
        (lambda m: SaturatedFTSC(m, 1.0, 1.0, sat_form="tanh"), "sat_form"),
        (lambda m: HongNonsmoothPD(m, 1.0, 1.0, form="pd"), "form"),
        (lambda m: ASC(m, 0.0, 1.0), "k1"),
    ],
)
def test_bad_input_names_the_field(make, match):
    with pytest.raises(ValueError, match=match):
        make(feng_yu_man_arm())


def test_model_must_be_a_manipulator():
    with pytest.raises(TypeError, match="model"):
        FTSC("arm", 1.0, 1.0)
