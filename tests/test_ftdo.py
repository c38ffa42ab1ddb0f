"""Auxiliary-variable FTDO (Wang et al. 2024, (21)–(22); docs/papers/wang2024.md §7.1): constants of the
fixed-time proof, the gain condition, the practical (tanh) error bound and the per-joint
comparison bounds on the convergence of ``xi``, checked against closed forms."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate

from timebound import metrics
from timebound.controllers import ComputedTorquePD
from timebound.observers import FTDO
from timebound.plants import Manipulator, vertical_arm
from timebound.signals import SinusoidalDisturbance, Sinusoid
from timebound.sim import ClosedLoop, SimConfig, simulate

MU = dict(mu1=30.0, mu2=4.0, mu3=5.0, mu4=7.0, lambda1=1.2, lambda2=0.8, lambda3=5.0)


def ftdo(model=None, **kw):
    args = dict(MU)
    args.update(kw)
    return FTDO(vertical_arm() if model is None else model, **args)


def test_min_injection_slope_matches_spec_and_autodiff():
    """kappa_min = 40.9 1/s at |xi| ≈ 0.48 (docs/papers/wang2024.md §7.1); second source: jax.grad of (21) on a grid."""
    obs = ftdo()
    kappa = obs.min_injection_slope()
    assert kappa == pytest.approx([40.9, 40.9], abs=0.05)
    grid = jnp.linspace(1e-4, 5.0, 200001)
    dphi = jax.vmap(jax.grad(lambda x: obs.injection(jnp.array([x, x]))[0]))(grid)
    assert float(jnp.min(dphi)) == pytest.approx(kappa[0], rel=1e-6)
    assert float(grid[jnp.argmin(dphi)]) == pytest.approx(0.48, abs=0.01)


def test_lyapunov_constants_and_To_match_spec():
    """A_o = 2^0.9 mu2 ≈ 7.46, B_o = 2^1.1 n^-0.1 mu1 = 60, T_o = 1/(0.1 A_o) + 1/(0.1 B_o) = 1.506 s."""
    obs = ftdo()
    c = obs.lyapunov_constants()
    assert c["A"] == pytest.approx(2**0.9 * 4, rel=1e-12)
    assert c["B"] == pytest.approx(60.0, rel=1e-12)
    assert (c["p"], c["q"]) == pytest.approx((0.9, 1.1))
    To = obs.settling_time_bound()
    assert To.applicable and To.value == pytest.approx(10 / c["A"] + 10 / 60.0, rel=1e-12)
    assert To.value == pytest.approx(1.506, abs=1e-3)
    assert obs.settling_time_bound(least=True).value < To.value


def test_gain_condition_against_the_stated_disturbance_bound():
    paper = ftdo()
    cond = paper.check_gain_condition([7.01, 31.9])
    assert not cond.satisfied and "mu4[1]=7" in cond.reason
    assert cond.margin == pytest.approx([7 - 7.01, 7 - 31.9])
    assert not paper.settling_time_bound([7.01, 31.9]).applicable
    with pytest.raises(ValueError, match="mu4"):
        paper.require_gain_condition(31.9)
    # the consistent fix of docs/papers/wang2024.md §7.1: sign(xi) and mu4 = 35 >= 31.9
    fixed = ftdo(mu4=35.0, switching="sign")
    assert fixed.check_gain_condition([7.01, 31.9]).satisfied
    fixed.require_gain_condition([7.01, 31.9])
    assert fixed.settling_time_bound([7.01, 31.9]).applicable
    # mu4 large enough, but tanh: the proof does not apply (practical observer)
    smooth = ftdo(mu4=35.0)
    assert not smooth.check_gain_condition(31.9).satisfied
    with pytest.raises(ValueError, match="disturbance_bound"):
        paper.check_gain_condition(-1.0)


def _xi_comparison_times(obs, xi0, band, wbar):
    """Per joint, xi_i' = varpi_i - h(xi_i) with |varpi_i| <= wbar_i, h the injection (21):
    the time from |xi0| to band lies between int dxi/(h + wbar) and int dxi/(h - wbar)."""
    l1, l2 = float(obs.lambda1), float(obs.lambda2)
    mu1, mu2, mu3, mu4 = (float(np.asarray(a)[0]) for a in (obs.mu1, obs.mu2, obs.mu3, obs.mu4))

    def h(x):
        return mu1 * x**l1 + mu2 * x**l2 + mu3 * x + mu4

    out = []
    for x0, w in zip(np.abs(xi0), wbar):
        lo = scipy.integrate.quad(lambda x: 1 / (h(x) + w), band, x0)[0]
        hi = scipy.integrate.quad(lambda x: 1 / (h(x) - w), band, x0)[0]
        out.append((lo, hi))
    return np.array(out)


def test_sign_variant_converges_within_the_comparison_bounds_and_To():
    """Provable variant (sign, mu4 = 35 >= varpi_bar) on the vertical arm, with a computed-torque
    PD (another controller, so the observer is tested on its own) and a sinusoidal torque
    disturbance. xi starts at (2, -1.5): its reaching time of |xi_i| < 0.01 lies between the
    two per-joint comparison bounds, and below T_o."""
    arm = vertical_arm()
    obs = ftdo(mu4=35.0, switching="sign", initial_error=[2.0, -1.5])
    dist = SinusoidalDisturbance([0.2, 0.1], 1.0, [0.0, 1.0])
    ref = Sinusoid([0.14, 0.14], 0.5, [0.0, math.pi / 2])
    sys = ClosedLoop(arm, ComputedTorquePD(arm, [25.0, 25.0], [10.0, 10.0]), ref, observer=obs, disturbance=dist)
    res = simulate(sys, np.array([0.05, 0.1, 0.0, 0.0]), SimConfig(t1=0.5, dt=1e-4, mode="continuous"))
    assert res.ok and res["xi"][0] == pytest.approx([2.0, -1.5])
    M = jax.vmap(arm.mass_matrix)(jnp.asarray(res["q"]))
    varpi = np.asarray(jnp.linalg.solve(M, jnp.asarray(res["d"])[..., None])[..., 0])
    wbar = np.max(np.abs(varpi), axis=0)
    assert obs.check_gain_condition(wbar).satisfied
    t_reach = metrics.settling_time(res.time, res["xi"], 1e-2)
    bounds = _xi_comparison_times(obs, [2.0, -1.5], 1e-2, wbar)
    assert np.all(t_reach >= bounds[:, 0] - 2e-4)
    assert np.all(t_reach <= bounds[:, 1] + 2e-4)
    assert np.all(t_reach <= obs.settling_time_bound(wbar).value)


def test_tanh_variant_meets_its_practical_bound_on_a_three_joint_arm():
    """Generic n: a 3-joint manipulator with constant inertia diag(m) and a disturbance
    w = a sin(omega t): varpi = a/m sin(omega t), sup|varpi'| = a omega / m (closed form), so
    |varpi - varpi_hat| must settle below a omega / (m kappa_min) (docs/papers/wang2024.md §7.1)."""
    m = jnp.array([0.5, 1.0, 2.0])
    arm = Manipulator(n=3, mass_matrix_fn=lambda q: jnp.diag(m), gravity_fn=lambda q: jnp.zeros(3),
                      coriolis_fn=lambda q, qd: jnp.zeros((3, 3)))
    a, omega = np.array([3.0, 5.0, 8.0]), 2.0
    obs = ftdo(model=arm)
    ref = Sinusoid([0.1, 0.2, 0.3], 1.0)
    sys = ClosedLoop(arm, ComputedTorquePD(arm, [25.0] * 3, [10.0] * 3), ref, observer=obs,
                     disturbance=SinusoidalDisturbance(a, omega))
    res = simulate(sys, np.zeros(6), SimConfig(t1=6.0, dt=1e-3, mode="continuous"))
    assert res.ok and res["d_hat"].shape == (res.time.size, 3)
    varpi = res["d"] / np.asarray(m)
    err = metrics.max_abs(res.time, res["varpi_hat"] - varpi, 1.0)
    bound = obs.practical_error_bound(a * omega / np.asarray(m))
    assert np.all(err <= bound)
    assert np.all(err >= 0.3 * bound)  # the bound is not vacuous: sup|varpi'| is attained
    # the torque estimate handed to the controller is M varpi_hat
    assert res["d_hat"] == pytest.approx(res["varpi_hat"] * np.asarray(m), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize(
    ("kw", "field"),
    [({"lambda1": 0.9}, "lambda1"), ({"lambda2": 1.0}, "lambda2"), ({"mu1": 0.0}, "mu1"), ({"mu4": -1.0}, "mu4"),
     ({"mu2": [1.0, 2.0, 3.0]}, "mu2"), ({"switching": "sat"}, "switching"), ({"lambda3": 0.0}, "lambda3")],
)
def test_bad_input_names_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        ftdo(**kw)
