"""FxTIDTC (Gao et al. 2021, eq. (19); docs/papers/gao2021.md §4).

Independent checks: the exponent recurrence (C4) in closed form; the closed loop on the
exact model against a scipy integration of the decoupled error system (20) (2 and 3 joints);
the Lyapunov function of docs/papers/gao2021.md §4.2 decreasing at the predicted rate; the settling times
of the spec's independent check (§9) and the catalogue bound of entry 13
(docs/settling-time-bounds.md); the steady offset without compensation (scalar root) and exact
cancellation with a perfect estimate.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.optimize

from test_fxtesdo import constant_inertia_plant, three_link_arm
from timebound.bounds import bi_limit_chain_bound
from timebound.controllers.inverse_dynamics import FxTIDTC
from timebound.math import homogeneous_exponents
from timebound.observers.base import AbstractObserver
from timebound.plants import point_mass_arm
from timebound.signals import Constant, Sinusoid, SinusoidalDisturbance
from timebound.sim import ClosedLoop, SimConfig, simulate, simulate_batch, stack_systems


def test_c4_exponents_closed_form_and_recurrence():
    ctrl = FxTIDTC(point_mass_arm(), 20, 10, 0.8, 1.2)
    np.testing.assert_allclose(np.asarray(ctrl.a), [0.8 / 1.2, 0.8], atol=1e-15)
    np.testing.assert_allclose(np.asarray(ctrl.b), [1.2 / 0.8, 1.2], atol=1e-15)
    # the recurrence a_{i-1} = a_i a_{i+1} / (2 a_{i+1} - a_i) with a_3 = 1
    for x in (0.8, 1.2):
        a = homogeneous_exponents(2, x)
        assert a[0] == pytest.approx(a[1] * 1.0 / (2 * 1.0 - a[1]))
    assert ctrl.exponents == {"a": (pytest.approx(2 / 3), pytest.approx(0.8)), "b": (pytest.approx(1.5), pytest.approx(1.2))}


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(alpha_c=1.0), "alpha_c"),
        (dict(beta_c=2.0), "beta_c"),
        (dict(beta_c=1.0), "beta_c"),
        (dict(c1=-1.0), "c1"),
        (dict(c2=[1.0, 0.0]), "c2"),
        (dict(c2=[1.0, 2.0, 3.0]), "c2"),
        (dict(separate_gains=True), r"c3=None: must be given .* when separate_gains=True"),
        (dict(c3=1.0), "separate_gains"),
    ],
)
def test_bad_parameters_raise_naming_the_field(kw, match):
    args = dict(c1=20.0, c2=10.0, alpha_c=0.8, beta_c=1.2) | kw
    with pytest.raises(ValueError, match=match):
        FxTIDTC(point_mass_arm(), **args)


def _scipy_error_system(c, a, b, e0, v0, t):
    """Independent integration of e'' = -c1(sig^a1 e + sig^b1 e) - c2(sig^a2 e' + sig^b2 e') (per joint)."""
    c1, c2, c3, c4 = c

    def sig(x, p):
        return np.sign(x) * np.abs(x) ** p

    def f(_, z):
        e, v = z
        return [v, -c1 * sig(e, a[0]) - c3 * sig(e, b[0]) - c2 * sig(v, a[1]) - c4 * sig(v, b[1])]

    sol = scipy.integrate.solve_ivp(f, (t[0], t[-1]), [e0, v0], t_eval=t, method="DOP853", rtol=1e-11, atol=1e-13)
    return sol.y[0]


@pytest.mark.parametrize("which", ["2-link", pytest.param("3-link", marks=pytest.mark.slow)])
def test_exact_model_gives_the_predicted_error_dynamics(which):
    """Eq. (20) with d_tilde = 0: every joint follows its own scalar bi-limit system,
    whatever the coupling of M(q), C, G."""
    if which == "2-link":
        plant = point_mass_arm()
        ref = Sinusoid([1.0, 1.0], 1.0, [0.0, np.pi / 2])
        ctrl = FxTIDTC(plant, 20, 10, 0.8, 1.2)
    else:
        plant = three_link_arm()
        ref = Sinusoid([0.5, 0.8, -0.4], [1.0, 0.7, 1.3], [0.0, 1.0, 0.5], [0.2, 0.3, 0.1])
        ctrl = FxTIDTC(plant, [20.0, 15.0, 30.0], [10.0, 8.0, 12.0], 0.7, 1.3, c3=[5.0, 6.0, 7.0], c4=[3.0, 4.0, 5.0],
                       separate_gains=True)
    n = plant.n_joints
    cfg = SimConfig(t1=3.0, dt=2e-4, mode="continuous", save_every=50)
    res = simulate(ClosedLoop(plant, ctrl, ref), np.zeros(2 * n), cfg)
    assert res.status == "ok"
    r0 = np.asarray(ref.derivatives(jnp.asarray(0.0), 1))
    a, b = np.asarray(ctrl.a), np.asarray(ctrl.b)
    for j in range(n):
        c = (float(ctrl.c1[j]), float(ctrl.c2[j]), float(ctrl.c3[j]), float(ctrl.c4[j]))
        pred = _scipy_error_system(c, a, b, -r0[0, j], -r0[1, j], res.time)
        np.testing.assert_allclose(res["e"][:, j], pred, atol=2e-6)
    if which == "2-link":
        # docs/papers/gao2021.md §9: S1 metrics of the independent numpy check
        from timebound.metrics import settling_time

        ts = settling_time(res.time, res["e"], 0.01)
        np.testing.assert_allclose(ts, [0.521, 1.728], atol=3e-3)


def test_three_joint_closed_loop_acceleration_is_eq_20():
    """With the exact model, q'' - q_d'' = feedback(e1, e2) + M^-1 (d - d_hat) at random states
    of a 3-link arm (coupled M, C, G): the n-joint form of eq. (20), exact."""
    plant = three_link_arm()
    ctrl = FxTIDTC(plant, [20.0, 15.0, 30.0], [10.0, 8.0, 12.0], 0.8, 1.2)

    @jax.jit
    @jax.vmap
    def residual(q, qd, ref, d, d_hat):
        y = jnp.concatenate([q, qd])
        tau = ctrl.control(0.0, jnp.zeros((0,)), y, ref, d_hat)
        qdd = plant.forward_dynamics(q, qd, tau + d)
        pred = ctrl.closed_loop_field(q - ref[0], qd - ref[1], jnp.linalg.solve(plant.mass_matrix(q), d - d_hat))[1]
        return qdd - ref[2] - pred

    rng = np.random.default_rng(3)
    args = [jnp.asarray(rng.normal(size=(16, 3))) for _ in range(2)] + [jnp.asarray(rng.normal(size=(16, 3, 3)))]
    args += [jnp.asarray(rng.normal(size=(16, 3))) for _ in range(2)]
    assert np.max(np.abs(np.asarray(residual(*args)))) < 1e-9


def test_lyapunov_function_decreases_at_the_predicted_rate():
    """V = c1 (|e1|^(1+a1)/(1+a1) + |e1|^(1+b1)/(1+b1)) + e2^2/2, V' = -c2 (|e2|^(1+a2) + |e2|^(1+b2))."""
    ctrl = FxTIDTC(point_mass_arm(), 20, 10, 0.8, 1.2)
    a, b = np.asarray(ctrl.a), np.asarray(ctrl.b)
    t = np.linspace(0, 4, 4001)
    c = (20.0, 10.0, 20.0, 10.0)

    def sig(x, p):
        return np.sign(x) * np.abs(x) ** p

    def f(_, z):
        return [z[1], -c[0] * (sig(z[0], a[0]) + sig(z[0], b[0])) - c[1] * (sig(z[1], a[1]) + sig(z[1], b[1]))]

    # the controller's own feedback law equals this independent numpy form
    for z in ((1.5, -2.0), (-0.3, 0.7), (1e-3, 4.0)):
        fb = float(ctrl.feedback(jnp.array([z[0], 0.0]), jnp.array([z[1], 0.0]))[0])
        assert fb == pytest.approx(f(0, z)[1], rel=1e-12)
    sol = scipy.integrate.solve_ivp(f, (0, 4), [1.5, -2.0], t_eval=t, method="DOP853", rtol=1e-11, atol=1e-13)
    e1, e2 = sol.y
    V = c[0] * (np.abs(e1) ** (1 + a[0]) / (1 + a[0]) + np.abs(e1) ** (1 + b[0]) / (1 + b[0])) + 0.5 * e2**2
    Vdot = -c[1] * (np.abs(e2) ** (1 + a[1]) + np.abs(e2) ** (1 + b[1]))
    assert np.all(np.diff(V) <= 1e-12)
    np.testing.assert_allclose(np.gradient(V, t)[5:-5], Vdot[5:-5], atol=2e-3 * np.max(np.abs(Vdot)))


def test_fixed_time_settling_matches_the_independent_check_and_entry_13_bound():
    from timebound.papers.gao2021 import controller_error_settling

    ctrl = FxTIDTC(point_mass_arm(), 20, 10, 0.8, 1.2)
    s = (0.1, 1.0, 10.0, 100.0, 1e3, 1e4)
    T = controller_error_settling(ctrl, s)
    np.testing.assert_allclose(T, [1.34, 2.34, 3.19, 3.66, 3.91, 4.04], atol=0.02)  # docs/papers/gao2021.md §9 (independent numpy)
    assert T[4] < 2 * T[1]  # A3: T(1000) < 2 T(1)
    assert np.all(np.diff(np.diff(T)) < 0)  # increments shrink
    bound = bi_limit_chain_bound((20.0, 10.0), (20.0, 10.0), 0.8, 1.2)
    assert bound.applicable and np.all(T < bound.value)


class _Oracle(AbstractObserver):
    """A perfect estimate of a constant disturbance (test double)."""

    d: jnp.ndarray

    def init(self, y0):
        return jnp.zeros((0,))

    def estimate(self, s, y):
        return self.d

    def deriv(self, t, s, y, u):
        return s


def test_compensation_cancels_and_no_compensation_leaves_the_predicted_offset():
    """Constant M, constant d: without d_hat the set-point offset solves
    c1 (sig^a1 e + sig^b1 e) = (M^-1 d)_i; with d_hat = d the loop equals the d = 0 loop."""
    M0 = np.array([[2.0, 0.4], [0.4, 1.0]])
    plant = constant_inertia_plant(M0)
    d = np.array([3.0, -1.5])
    dist = SinusoidalDisturbance([0.0, 0.0], 1.0, 0.0, d)
    ref = Constant([0.5, -0.2])
    systems = [ClosedLoop(plant, FxTIDTC(plant, 20, 10, 0.8, 1.2, compensate=comp), ref, observer=_Oracle(jnp.asarray(d)), disturbance=dd)
               for comp, dd in ((False, dist), (True, dist), (False, SinusoidalDisturbance([0.0, 0.0], 1.0, 0.0, [0.0, 0.0])))]
    assert not systems[0].controller.compensate and systems[1].controller.compensate
    cfg = SimConfig(t1=8.0, dt=1e-3, mode="continuous", save_every=100)
    batch = simulate_batch(stack_systems(systems), np.zeros((3, 4)), cfg, vary_system=True)
    off, comp, clean = (batch[i] for i in range(3))
    a, b = np.asarray(systems[0].controller.a), np.asarray(systems[0].controller.b)
    md = np.linalg.solve(M0, d)
    c = (20.0, 10.0, 20.0, 10.0)
    e0 = -np.array([0.5, -0.2])
    for j in range(2):
        root = scipy.optimize.brentq(lambda e: 20 * (np.sign(e) * abs(e) ** a[0] + np.sign(e) * abs(e) ** b[0]) - md[j], -5, 5)
        # the approach is a slow power-law creep (|e2|^0.8 damping): compare with an independent
        # integration of e'' = -c1(...) - c2(...) + (M^-1 d)_j, and with the root as its limit
        sig = lambda x, p: np.sign(x) * np.abs(x) ** p  # noqa: E731
        f = lambda _, z: [z[1], -c[0] * (sig(z[0], a[0]) + sig(z[0], b[0])) - c[1] * (sig(z[1], a[1]) + sig(z[1], b[1])) + md[j]]  # noqa: E731
        ref_traj = scipy.integrate.solve_ivp(f, (0, 8.0), [e0[j], 0.0], t_eval=off.time, method="DOP853", rtol=1e-11, atol=1e-13).y[0]
        np.testing.assert_allclose(off["e"][:, j], ref_traj, atol=1e-6)
        assert abs(off["e"][-1, j] - root) < 5e-5 and abs(off["e"][-1, j] - root) < abs(off["e"][-20, j] - root)
    np.testing.assert_allclose(comp["e"], clean["e"], atol=1e-12)
    np.testing.assert_allclose(comp["u"] + d, clean["u"], atol=1e-8)  # u = tau - d_hat


def test_controller_gains_are_leaves():
    ctrl = FxTIDTC(point_mass_arm(), 20, 10, 0.8, 1.2)
    doubled = eqx.tree_at(lambda c: (c.c1, c.c3), ctrl, (ctrl.c1 * 2, ctrl.c3 * 2))
    e1, e2 = jnp.array([0.5, -1.0]), jnp.zeros(2)
    np.testing.assert_allclose(np.asarray(doubled.feedback(e1, e2)), 2 * np.asarray(ctrl.feedback(e1, e2)))
    np.testing.assert_allclose(np.asarray(ctrl.feedback(e1, e2)), [-20 * (0.5 ** (2 / 3) + 0.5**1.5), 20 * 2.0])
