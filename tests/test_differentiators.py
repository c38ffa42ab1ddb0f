"""Fixed-time differentiator (37) of auv2019."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from timebound import metrics
from timebound.differentiators import FixedTimeDifferentiator, differentiate


def poly(t):
    return 1.0 + 2.0 * t - 0.5 * t**2


def exact(t):
    return np.stack([poly(t), 2.0 - t, -np.ones_like(t)], axis=1)


def test_default_exponents_and_gains():
    d = FixedTimeDifferentiator(3, lam=5.0)
    np.testing.assert_allclose(d.a, [0.75, 0.5, 0.25])  # docs/papers/auv2019.md §7 (public implementation)
    np.testing.assert_allclose(d.b, [1.25, 1.5, 1.75])
    np.testing.assert_allclose(d.k, [15.0, 75.0, 125.0])  # (s + 5)^3
    # a = b = 1: the error system is linear with characteristic polynomial (s + lam)^3 -> Hurwitz
    lin = FixedTimeDifferentiator(3, lam=2.0, a=1.0, b=1.0)
    A = np.zeros((3, 3))
    A[:, 0] = -np.asarray(lin.k)
    A[:2, 1:] += np.eye(2)
    np.testing.assert_allclose(np.poly(A), [1.0, 6.0, 12.0, 8.0], atol=1e-9)  # (s + 2)^3


def test_exact_on_polynomial_and_converges_with_step():
    """y''' = 0: the error system is exactly the homogeneous one, so the estimates converge to the
    exact derivatives; the remaining floor is discretisation and shrinks with dt."""
    d = FixedTimeDifferentiator(3)
    floors = []
    for dt in (1e-3, 2.5e-4):
        t, xi = differentiate(d, poly, 10.0, dt, xi0=jnp.array([2.0, 0.0, 0.0]))
        floors.append(np.abs(xi - exact(t))[t > 8].max(axis=0))
    assert floors[0][2] < 2e-3 and floors[1][2] < floors[0][2] / 3
    assert floors[1][0] < 1e-8 and floors[1][1] < 1e-5


def test_settling_nearly_independent_of_large_initial_errors():
    """Fixed-time property (bi-limit homogeneity): the settling time saturates as |e(0)| grows."""
    d = FixedTimeDifferentiator(3)
    T = []
    for e0 in (1e3, 1e6):
        t, xi = differentiate(d, poly, 8.0, 5e-4, xi0=jnp.array([1.0 + e0, 0.0, 0.0]))
        T.append(metrics.settling_time(t, np.max(np.abs(xi - exact(t)), axis=1), 1e-2))
    assert np.isfinite(T[0]) and T[1] < T[0] + 1.0, T


def test_sinusoid_leaves_small_residual():
    d = FixedTimeDifferentiator(3)
    t, xi = differentiate(d, jnp.sin, 15.0, 1e-3)
    late = t > 10
    assert np.max(np.abs(xi[late, 1] - np.cos(t[late]))) < 1e-3
    res2 = np.max(np.abs(xi[late, 2] + np.sin(t[late])))
    assert 1e-4 < res2 < 5e-2  # a_n > 0: not exact when y''' != 0 (docs/papers/auv2019.md §7)


@pytest.mark.parametrize("kw, word", [({"a": 0.5}, "a="), ({"b": 0.9}, "b="), ({"lam": -1.0}, "lam="), ({"order": 0}, "order=")])
def test_bad_input(kw, word):
    kw = {"order": 3} | kw
    with pytest.raises(ValueError, match=word):
        FixedTimeDifferentiator(**kw)


def test_differentiated_reference_matches_the_offline_run():
    """DifferentiatedReference gives a controller the estimates of (37): on the grid they equal
    `differentiate` run on the same signal, linear in between; on a polynomial (y''' = 0) they
    converge to the exact derivatives."""
    from timebound.differentiators import DifferentiatedReference
    from timebound.signals import FunctionReference

    sigref = FunctionReference(lambda t: jnp.atleast_1d(poly(t)))
    ref = DifferentiatedReference(sigref, order=3, t1=10.0, dt=1e-3)
    t, xi = differentiate(FixedTimeDifferentiator(3), poly, 10.0, 1e-3)
    for k in (0, 1234, 9999):
        np.testing.assert_allclose(np.asarray(ref.derivatives(t[k], 2))[:, 0], xi[k], rtol=0, atol=1e-12)
    # between grid points: linear interpolation
    mid = 0.5 * (xi[1234] + xi[1235])
    np.testing.assert_allclose(np.asarray(ref.derivatives(t[1234] + 5e-4, 2))[:, 0], mid, atol=1e-12)
    np.testing.assert_allclose(np.asarray(ref.derivatives(9.5, 2))[:, 0], exact(np.array([9.5]))[0], atol=2e-3)
    with pytest.raises(ValueError, match="up to 2"):
        ref.derivatives(1.0, 3)


@pytest.mark.slow
def test_differentiated_reference_closes_a_loop():
    """A chain controller with ref_order = 2 (the adaptive SMC of auv2019 on x'' = u + d) tracks
    the true signal when its reference derivatives come from (37)."""
    import timebound as tb
    from timebound.controllers.adaptive_smc import AdaptiveFixedTimeSMC, attach_oracle
    from timebound.differentiators import DifferentiatedReference
    from timebound.observers.ftsmdo import FTSMDO, LumpedChainModel, SlidingAuxiliary
    from timebound.plants import IntegratorChain
    from timebound.signals import FunctionReference, SinusoidalDisturbance

    ref = DifferentiatedReference(FunctionReference(lambda t: jnp.atleast_1d(poly(t))), order=3, t1=10.0, dt=1e-3)
    plant = IntegratorChain(2)
    model = LumpedChainModel(plant)
    ctrl = AdaptiveFixedTimeSMC(model, [2.0, 3.0], [2.0, 3.0], 0.9, 1.1, eta_s=2.0)
    obs = FTSMDO(SlidingAuxiliary([1.0], model, None, "sigma_zero"), 4.0, 8.0, 3.0, 1.5)
    loop = attach_oracle(tb.ClosedLoop(plant=plant, controller=ctrl, reference=ref, observer=obs,
                                       disturbance=SinusoidalDisturbance(0.5, 2.0)))
    r = tb.simulate(loop, np.array([0.0, 0.0]), tb.SimConfig(t1=10.0, dt=2e-3, mode="continuous", bands=(1e-2,)))
    assert r.status == "ok"
    err = r["x"][:, 0] - poly(r.time)  # against the true signal, not the estimate
    assert np.max(np.abs(err[r.time > 8.0])) < 1e-2
