"""Predefined-time surface (eqs. (23)–(25), Appendix A) and the BLF control law
(eqs. (32)–(43)) of ptsmc2025 (docs/papers/ptsmc2025.md §4–§5): claim P10 against an independent numpy
implementation, the law against the spec's printed values and the exact identity
``zeta nu = -c1 (V^(1-p/2) + V^(1+p/2)) - (eta/2) zeta^2``, the reaching time T_c against
independent (scipy) integrations from many initial values up to the barrier, the barrier
kept under a bounded adversarial disturbance, and the worked bound of docs/papers/ptsmc2025.md §5."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate

from spec_vectors import SV
from timebound.controllers.predefined import (
    PredefinedTimeBLFController,
    PredefinedTimeSurface,
    barrier_law,
    barrier_lyapunov,
    phi_eps,
    phi_eps_prime,
    surface_coefficients,
)
from timebound.plants.linear_motor import LinearMotor

P, EPS = 0.5, 0.02


def _phi_np(e, p, eps):
    # independent implementation of (25) with l1, l2 derived from value + slope matching
    e = np.asarray(e, float)
    a = np.abs(e)
    f_out = lambda x: x ** (1 - p) + x ** (1 + p)  # noqa: E731
    d_out = lambda x: (1 - p) * x ** (-p) + (1 + p) * x**p  # noqa: E731
    # l1 eps + l2 eps^2 = f_out(eps);  l1 + 2 l2 eps = d_out(eps)
    l2 = (d_out(eps) * eps - f_out(eps)) / eps**2
    l1 = d_out(eps) - 2 * l2 * eps
    return np.where(a >= eps, np.sign(e) * f_out(np.maximum(a, eps)), l1 * e + l2 * a * e), (l1, l2)


def test_surface_coefficients_match_value_and_slope_matching():
    for eps in (0.02, 0.01, 0.3):
        _, (l1, l2) = _phi_np(0.0, P, eps)
        assert surface_coefficients(P, eps) == pytest.approx((l1, l2), rel=1e-13)
        assert l2 < 0


@pytest.mark.parametrize("eps", [0.02, 0.01])
def test_P10_appendix_A_continuity_and_bounds(eps):
    l1, _ = surface_coefficients(P, eps)
    e = np.concatenate([-np.geomspace(1e-9, 100, 4001), [0.0], np.geomspace(1e-9, 100, 4001)])
    np.testing.assert_allclose(np.asarray(phi_eps(e, P, eps)), _phi_np(e, P, eps)[0], rtol=1e-12, atol=1e-300)
    # value and derivative continuous across |e| = eps (offsets 1e-12 eps): relative jump < 1e-9
    for sgn in (1, -1):
        a, b = sgn * eps * (1 - 1e-12), sgn * eps * (1 + 1e-12)
        f = np.asarray(phi_eps(np.array([a, b]), P, eps))
        d = np.asarray(phi_eps_prime(np.array([a, b]), P, eps))
        assert abs(f[1] - f[0]) / abs(f[1]) < 1e-9
        assert abs(d[1] - d[0]) / abs(d[1]) < 1e-9
    # Phi' is the derivative of Phi (autodiff of the piecewise function)
    g = jax.vmap(jax.grad(lambda x: phi_eps(x, P, eps)))(jnp.asarray(e[e != 0]))
    np.testing.assert_allclose(np.asarray(phi_eps_prime(e[e != 0], P, eps)), np.asarray(g), rtol=1e-10)
    d = np.asarray(phi_eps_prime(e, P, eps))
    inner = np.abs(e) <= eps
    assert np.all(d[inner] <= l1 * (1 + 1e-14))  # nonsingular: bounded by l1 near 0
    assert np.all(d >= 2 * math.sqrt(1 - P * P) * (1 - 1e-12))
    assert np.all(d <= (l1 + (1 + P) * np.abs(e) ** P) * (1 + 1e-14))
    assert np.all(np.asarray(phi_eps(e, P, eps)) * e >= 2 * e * e * (1 - 1e-14))
    # the spec's note: globally Phi' <= l1 fails for |e| > 50 (eps = 0.02)
    if eps == 0.02:
        assert float(phi_eps_prime(60.0, P, eps)) > l1 > float(phi_eps_prime(40.0, P, eps))


KB, C1, ETA = 5.0, 4 * math.pi, 1.0


def test_barrier_law_printed_values():
    # docs/papers/ptsmc2025.md §5: nu(1e-9) = -5.3e-4 (log1p form), printed to two significant digits (+-0.05e-4);
    # the small-|s| expansion below matches to 1.4e-4 at 1e-3, and far better at 1e-9
    approx = lambda s: -C1 * KB**P * 2 ** (P / 2 - 1) * s ** (1 - P) - ETA * s / (2 * KB**2)  # noqa: E731
    v = SV["ptsmc2025"]["barrier_law_at_1e-9"]
    assert float(barrier_law(1e-9, KB, C1, P, ETA)) == pytest.approx(v["value"], abs=0.05e-4)
    assert float(barrier_law(1e-9, KB, C1, P, ETA)) == pytest.approx(approx(1e-9), rel=1e-8)
    assert float(barrier_law(1e-3, KB, C1, P, ETA)) == pytest.approx(approx(1e-3), rel=2e-4)
    assert float(barrier_law(0.0, KB, C1, P, ETA)) == 0.0
    # predefined-time part near the barrier: -22.1, -5.0, -0.81, -0.11 m/s^2 at r = 0.9 ... 0.9999
    r = np.array([0.9, 0.99, 0.999, 0.9999])
    pt_part = np.asarray(barrier_law(r * KB, KB, C1, P, 0.0))
    assert np.all(np.abs(pt_part - np.array([-22.1, -5.0, -0.81, -0.11])) <= np.array([0.05, 0.05, 0.005, 0.005]))  # printed digits
    # odd, continuous, no sign function
    s = np.linspace(-4.99, 4.99, 2001)
    nu = np.asarray(barrier_law(s, KB, C1, P, ETA))
    np.testing.assert_allclose(nu, -nu[::-1], rtol=1e-12, atol=1e-15)
    # continuous at 0 with the Hoelder modulus of the expansion (no jump: no sign function)
    small = np.geomspace(1e-300, 1e-2, 400)
    nu_small = np.abs(np.asarray(barrier_law(small, KB, C1, P, ETA)))
    assert np.all(nu_small <= 1.01 * C1 * KB**P * 2 ** (P / 2 - 1) * small ** (1 - P) + ETA * small / KB**2)


def test_zeta_nu_identity_is_exact():
    s = np.concatenate([-np.geomspace(1e-12, 4.9999, 300), np.geomspace(1e-12, 4.9999, 300)])
    V = -0.5 * np.log1p(-(s / KB) ** 2)
    np.testing.assert_allclose(np.asarray(barrier_lyapunov(s, KB)), V, rtol=1e-13)
    zeta = s / (KB**2 - s**2)
    lhs = zeta * np.asarray(barrier_law(s, KB, C1, P, ETA))
    rhs = -C1 * (V ** (1 - P / 2) + V ** (1 + P / 2)) - 0.5 * ETA * zeta**2
    np.testing.assert_allclose(lhs, rhs, rtol=1e-9)


def _controller(k_b=KB, T_c=0.5, eta=ETA):
    return PredefinedTimeBLFController(LinearMotor(2.0, 10.0), PredefinedTimeSurface(1.0, P, EPS, 1.0), T_c, k_b, p=P, eta=eta)


def _reach(s0, d=lambda t, s: 0.0, *, eta=ETA, T_c=0.5, t_max=1.5, level=0.0):
    c1 = math.pi / (P * T_c)
    f = jax.jit(lambda s: barrier_law(s, KB, c1, P, eta))
    rhs = lambda t, x: [float(f(jnp.asarray(x[0]))) + d(t, x[0])]  # noqa: E731
    ev = lambda t, x: (abs(x[0]) - level) if level > 0 else x[0]  # noqa: E731
    ev.terminal = level == 0
    sol = scipy.integrate.solve_ivp(rhs, (0, t_max), [s0], events=ev, method="LSODA", rtol=1e-10, atol=1e-13, dense_output=True)
    return sol


@pytest.mark.parametrize("r", [0.01, 0.3, 0.9, 0.999, 0.999999])
def test_reaching_time_is_the_comparison_time_and_below_T_c(r):
    # s' = nu(s) with an exact estimate: V_b' = -c1 (V^(1-p/2) + V^(1+p/2)) - (eta/2) zeta^2,
    # so s hits 0 at (2 T_c/pi) arctan(V_b(0)^(p/2)) for eta -> 0 and earlier for eta > 0
    ctrl = _controller()
    bound = float(ctrl.reaching_time_bound([r * KB])[0])
    assert bound < 0.5
    t_exact = _reach(r * KB, eta=1e-12).t_events[0][0]
    assert t_exact == pytest.approx(bound, rel=1e-5)
    t_eta = _reach(-r * KB).t_events[0][0]
    assert t_eta <= bound * (1 + 1e-6)


@pytest.mark.parametrize("dmax", [2.0, 40.0])
def test_barrier_holds_under_a_bounded_adversarial_disturbance(dmax):
    # D_tilde pushing outward with |D_tilde| <= dmax from s(0) = 0.99 k_b: |s| < k_b for all t
    # (the BLF stays finite, docs/papers/ptsmc2025.md §5), and |s| <= Delta of (42) after T_c/(1 - theta).
    # For dmax = 40 the bound is vacuous (Delta = k_b to double precision) and s settles at the
    # equilibrium nu(s) = -40 just inside the barrier.
    d = lambda t, s: dmax * math.tanh(1e3 * s)  # noqa: E731
    sol = _reach(0.99 * KB, d, t_max=3.0, level=1e-300)
    tt = np.linspace(0, 3.0, 30001)
    s = sol.sol(tt)[0]
    assert np.max(np.abs(s)) < KB
    nb = _controller().neighbourhood(dmax)
    assert nb.delta == pytest.approx(dmax**2 / 2)
    after = tt >= nb.reach_time
    assert np.max(np.abs(s[after])) <= nb.Delta
    if dmax == 2.0:
        assert nb.Delta == pytest.approx(2.97, abs=0.01) and np.max(np.abs(s[after])) < 0.5 * nb.Delta


def test_worked_bound_of_spec_section_5():
    # p = 0.5, k_b = 5, eta = 1, theta = 0.5, sup|D~| = 0.03: delta = 4.5e-4, c1 = 4 pi,
    # V* = 2.97e-6, Delta = 0.0122, Delta/(2 kappa_s + gamma) = 1.7e-3, e_Delta ~ 6e-5,
    # sharp limsup 5.2e-4 (kappa_s = pi, gamma = 1)
    ctrl = _controller()
    assert ctrl.c1 == pytest.approx(4 * math.pi)
    b = ctrl.bounds(0.03, T_o=0.5, theta=0.5)
    assert b["delta"] == pytest.approx(4.5e-4)
    assert b["V_star"] == pytest.approx(2.97e-6, rel=5e-3)
    assert b["Delta"] == pytest.approx(0.0122, rel=5e-3)
    assert b["limsup_e"] == pytest.approx(1.67e-3, rel=5e-3)
    assert b["e_Delta"] == pytest.approx(6.0e-5, rel=2e-2)
    assert b["e_inf"] == EPS
    assert b["limsup_e_sharp"] == pytest.approx(5.2e-4, rel=1e-2)
    assert (b["t_surface"], b["t_error"], b["t_ideal"]) == pytest.approx((1.5, 3.5, 2.0))
    assert ctrl.settling_time_bound(0.5) == pytest.approx(2.0)


def test_theorem_1_error_enters_the_set_by_T_s():
    # e' = -kappa_s Phi_eps(e) - gamma e + s(t), |s| <= Delta: |e| <= e_inf within
    # T_s/(1 - theta), and limsup |e| <= Delta / (2 kappa_s + gamma)
    surf = PredefinedTimeSurface(1.0, P, EPS, 1.0)
    Delta = 0.5
    ub = surf.ultimate_bound(Delta, 0.5)
    f = jax.jit(lambda e: surf.phi(e))
    rhs = lambda t, x: [-surf.kappa_s * float(f(jnp.asarray(x[0]))) - x[0] + Delta * math.cos(40 * t) ** 2]  # noqa: E731
    for e0 in (-1e4, -3.0, 0.5, 1e4):
        sol = scipy.integrate.solve_ivp(rhs, (0, 6.0), [e0], method="LSODA", rtol=1e-9, atol=1e-12, dense_output=True)
        tt = np.linspace(ub.reach_time, 6.0, 4000)
        e = sol.sol(tt)[0]
        assert np.max(np.abs(e)) <= ub.e_inf
        assert np.max(np.abs(e[tt > 5.0])) <= ub.limsup


def test_run_settling_time_bound_and_admissible_set():
    ctrl = _controller()
    ref0 = np.array([[0.0], [1.0], [0.0]])  # sin t at t = 0
    y0 = np.array([[0.5, 0.0], [3.0, 0.0]])  # s(0) = 2.83 (admissible), 16.0 (not)
    t = ctrl.run_settling_time_bound(y0, ref0, EPS)
    s0 = float(ctrl.surface(jnp.asarray(0.5), jnp.asarray(-1.0)))
    assert s0 == pytest.approx(2.83, abs=5e-3)
    assert t[0] == pytest.approx(float(ctrl.reaching_time_bound([s0])[0]) + 1.0) and np.isnan(t[1])
    assert np.isnan(ctrl.run_settling_time_bound(y0[:1], ref0, EPS / 2)[0])
    np.testing.assert_array_equal(ctrl.admissible([[4.99], [5.0]]), [[True], [False]])


@pytest.mark.parametrize(
    "make, field",
    [(lambda: PredefinedTimeSurface(0.0), "T_s"), (lambda: PredefinedTimeSurface(1.0, p=1.0), "p"),
     (lambda: PredefinedTimeSurface(1.0, eps=-1.0), "eps"), (lambda: PredefinedTimeSurface(1.0, gamma=-1.0), "gamma"),
     (lambda: _controller(k_b=0.0), "k_b"), (lambda: _controller(T_c=-1.0), "T_c"), (lambda: _controller(eta=0.0), "eta")],
)
def test_bad_parameters_name_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()
