"""Integral FTSM (Wang et al. 2024, (11)/(26) + (13)/(28); docs/papers/wang2024.md §6) and the [30]
placeholder (docs/papers/wang2024.md §8), checked against closed forms and quadratures.

The plant is a 2-joint double integrator written as a manipulator (``M = I``, ``C = G = 0``),
so the closed loop reduces exactly to the reconstructed sliding/reaching dynamics.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate

from timebound import metrics
from timebound.controllers import IntegralFTSM, ReferenceFTSM30
from timebound.plants import Manipulator
from timebound.signals import Constant
from timebound.sim import ClosedLoop, SimConfig, simulate

# the paper's table (docs/papers/wang2024.md §5)
A1, A2, B1, B2 = 7.0, 3.0, 5.0, 7.0
R_LO, R_HI = 7 / 9, 9 / 5
K1, P_HI, K2, P_LO, K3, K4, L3 = 100.0, 5 / 3, 16.0, 7 / 9, 2.0, 10.0, 5.0


def _eye(q):
    return jnp.eye(2)


def _zero_g(q):
    return jnp.zeros(2)


def _zero_c(q, qd):
    return jnp.zeros((2, 2))


DOUBLE_INTEGRATOR = Manipulator(n=2, mass_matrix_fn=_eye, gravity_fn=_zero_g, coriolis_fn=_zero_c)


def ftsm(**kw):
    args = dict(model=DOUBLE_INTEGRATOR, alpha1=A1, alpha2=A2, beta1=B1, beta2=B2, r_low=R_LO, r_high=R_HI,
                k1=K1, p_high=P_HI, k2=K2, p_low=P_LO, k3=K3, k4=K4, lambda3=L3)
    args.update(kw)
    return IntegralFTSM(**args)


def quad_log(f, lo, hi):
    """``int_lo^hi f(s) ds`` in ``log s`` (smooth for power-law integrands)."""
    val, _ = scipy.integrate.quad(lambda u: math.exp(u) * f(math.exp(u)), math.log(lo), math.log(hi), epsabs=1e-13, epsrel=1e-11, limit=400)
    return val


def test_velocity_exponents_keep_the_surface_homogeneous():
    rho1, rho2 = ftsm().velocity_exponents
    assert float(rho1) == pytest.approx(7 / 8, abs=1e-15)
    assert float(rho2) == pytest.approx(9 / 7, abs=1e-15)


def test_theorem1_constants_and_T1_match_spec():
    """docs/papers/wang2024.md §6.3: A = 2^(8/9) 16 = 29.63, B = 200, p = 8/9, q = 4/3, T1 = 0.3037 + 0.0150."""
    c = ftsm().reaching_constants()
    assert c["A"] == pytest.approx(2 ** (8 / 9) * 16, rel=1e-12)
    assert c["A"] == pytest.approx(29.63, abs=5e-3)
    assert c["B"] == pytest.approx(200.0, rel=1e-12)
    assert (c["p"], c["q"]) == pytest.approx((8 / 9, 4 / 3), rel=1e-12)
    T1 = ftsm().reaching_time_bound()
    assert T1.applicable
    assert T1.value == pytest.approx(1 / (c["A"] / 9) + 1 / (200 / 3), rel=1e-12)
    assert T1.value == pytest.approx(0.3188, abs=1e-4)


def test_T1_bounds_the_exact_supremum_of_the_reaching_time():
    """Per joint, law (13) without disturbance is S' = -k1 sig^(5/3) S - k2 sig^(7/9) S; its
    exact supremal reaching time (quadrature to infinity) is 0.198 s (docs/papers/wang2024.md review)."""
    R = lambda s: K1 * s**P_HI + K2 * s**P_LO  # noqa: E731
    sup = quad_log(lambda s: 1 / R(s), 1e-80, 1e80)
    assert sup == pytest.approx(0.198, abs=1e-3)
    least = ftsm().reaching_time_bound(least=True)
    assert least.applicable and sup <= least.value <= ftsm().reaching_time_bound().value


@pytest.mark.parametrize("law", ["13", "28"])
def test_reaching_time_matches_quadrature_and_stays_below_T1(law):
    """varpi = 0 and eta(0) = S(0) - e2(0): each S_i obeys S_i' = -R(S_i) exactly, so the time to
    |S_i| < 1e-6 equals int_1e-6^|S_i(0)| ds / R(s)."""
    kw = {"k3": 0.0, "k4": 0.0} if law == "13" else {}
    S0 = np.array([10.0, -0.5])
    ctrl = ftsm(initial_surface=S0, **kw)
    sys = ClosedLoop(plant=DOUBLE_INTEGRATOR, controller=ctrl, reference=Constant([0.2, -0.1]))
    res = simulate(sys, np.array([0.3, -0.2, 0.1, 0.0]), SimConfig(t1=0.4, dt=1e-4, mode="continuous"))
    assert res.ok
    assert res["S"][0] == pytest.approx(S0, abs=1e-12)
    t_sim = metrics.settling_time(res.time, res["S"], 1e-6)
    k3, k4 = (0.0, 0.0) if law == "13" else (K3, K4)
    R = lambda s: K1 * s**P_HI + K2 * s**P_LO + k3 * s + k4 * math.tanh(L3 * s)  # noqa: E731
    t_quad = np.array([quad_log(lambda s: 1 / R(s), 1e-6, abs(s0)) for s0 in S0])
    assert t_sim == pytest.approx(t_quad, abs=3e-4)
    assert np.all(t_sim <= ctrl.reaching_time_bound().value)


def test_sliding_phase_follows_the_reconstructed_sliding_dynamics():
    """With S(0) = 0 the error obeys e'' = -Psi(e, e') (docs/papers/wang2024.md §6.1); compared with an
    independent adaptive integration (scipy, rtol 1e-11) of that ODE."""
    ctrl = ftsm(initial_surface=0.0)
    sys = ClosedLoop(plant=DOUBLE_INTEGRATOR, controller=ctrl, reference=Constant([0.0, 0.0]))
    x0 = np.array([0.3, -0.5, 0.0, 0.2])
    res = simulate(sys, x0, SimConfig(t1=3.0, dt=1e-4, mode="continuous", save_every=10))
    assert np.max(np.abs(res["S"])) < 1e-12

    def sgn(x, a):
        return np.sign(x) * np.abs(x) ** a

    def rhs(t, z):
        e, v = z[:2], z[2:]
        psi = A1 * sgn(e, R_LO) + A2 * sgn(v, 7 / 8) + B1 * sgn(e, R_HI) + B2 * sgn(v, 9 / 7)
        return np.concatenate([v, -psi])

    sol = scipy.integrate.solve_ivp(rhs, (0, 3.0), x0, t_eval=res.time, rtol=1e-11, atol=1e-13, method="DOP853")
    assert np.max(np.abs(res["q"] - sol.y[:2].T)) < 2e-6
    # the sliding phase is genuinely fixed-time-like: both errors are below 1e-2 by 3 s
    assert np.max(np.abs(res["e"][-1])) < 1e-2


def test_reference_ftsm30_slides_on_its_terminal_surface():
    """Placeholder of [30] (docs/papers/wang2024.md §8): starting on S30 = 0, e1' = -alpha1 sig^r e1 - beta1 sig^R e1,
    whose time from e0 to 1e-2 is int de / (alpha1 e^r + beta1 e^R)."""
    ctrl = ReferenceFTSM30(DOUBLE_INTEGRATOR, A1, B1, R_LO, R_HI, K1, P_HI, K2, P_LO, K4)
    e0 = np.array([0.8, -0.05])
    v0 = -(A1 * np.sign(e0) * np.abs(e0) ** R_LO + B1 * np.sign(e0) * np.abs(e0) ** R_HI)
    sys = ClosedLoop(plant=DOUBLE_INTEGRATOR, controller=ctrl, reference=Constant([0.0, 0.0]))
    res = simulate(sys, np.concatenate([e0, v0]), SimConfig(t1=1.0, dt=1e-4, mode="continuous"))
    assert np.max(np.abs(res["S"])) < 5e-3  # the sign term keeps S30 in a dt-sized layer
    t_sim = metrics.settling_time(res.time, res["e"], 1e-2)
    f = lambda e: 1 / (A1 * e**R_LO + B1 * e**R_HI)  # noqa: E731
    t_quad = np.array([quad_log(f, 1e-2, abs(v)) for v in e0])
    assert t_sim == pytest.approx(t_quad, abs=2e-3)
    # Lemma 1 bound of the sliding phase (0.64 + 0.25 s) against its exact supremum (0.75 s)
    bound = ctrl.sliding_time_bound()
    sup = quad_log(f, 1e-80, 1e80)
    assert bound.value == pytest.approx(1 / (A1 * (1 - R_LO)) + 1 / (B1 * (R_HI - 1)), rel=1e-12)
    assert sup == pytest.approx(0.75, abs=5e-3)
    assert sup <= ctrl.sliding_time_bound(least=True).value + 1e-9 <= bound.value + 1e-9


@pytest.mark.parametrize(
    ("kw", "field"),
    [({"r_low": 1.2}, "r_low"), ({"r_high": 0.9}, "r_high"), ({"k1": -1.0}, "k1"), ({"p_high": 0.5}, "p_high"),
     ({"alpha1": [1.0, 2.0, 3.0]}, "alpha1"), ({"k4": -0.1}, "k4"), ({"lambda3": 0.0}, "lambda3")],
)
def test_bad_gains_name_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        ftsm(**kw)


def test_bad_placeholder_input_names_the_field():
    with pytest.raises(ValueError, match="switching"):
        ReferenceFTSM30(DOUBLE_INTEGRATOR, A1, B1, R_LO, R_HI, K1, P_HI, K2, P_LO, K4, switching="sat")
    with pytest.raises(ValueError, match="e1_floor"):
        ReferenceFTSM30(DOUBLE_INTEGRATOR, A1, B1, R_LO, R_HI, K1, P_HI, K2, P_LO, K4, e1_floor=0.0)
