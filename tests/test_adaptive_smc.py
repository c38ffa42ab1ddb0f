"""Adaptive fixed-time SMC (26)-(30) of auv2019 on integrator chains of order 2, 3, 4."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

import timebound as tb
from timebound import bounds
from timebound.controllers.adaptive_smc import (
    AdaptiveFixedTimeSMC,
    attach_oracle,
    fixed_time_smc_exponents,
    high_order_finite_time_smc,
)
from timebound.observers.ftsmdo import FTSMDO, LumpedChainModel, SlidingAuxiliary
from timebound.plants import IntegratorChain
from timebound.signals import Sinusoid, SinusoidalDisturbance


def closed_form_exponents(n: int, gamma: float) -> np.ndarray:
    """docs/papers/auv2019.md §4: gamma_i = (1 + n kappa) / (1 + (i - 1) kappa), kappa = (gamma - 1)/(n - (n - 1) gamma)."""
    kappa = (gamma - 1) / (n - (n - 1) * gamma)
    i = np.arange(1, n + 1)
    return (1 + n * kappa) / (1 + (i - 1) * kappa)


@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("gamma_n, eta_n", [(0.9, 1.1), (19 / 20, 21 / 20), (0.8, 1.2)])
def test_recurrence_matches_closed_form(n, gamma_n, eta_n):
    g, e = fixed_time_smc_exponents(n, gamma_n, eta_n)
    np.testing.assert_allclose(g, closed_form_exponents(n, gamma_n), rtol=1e-13)
    np.testing.assert_allclose(e, closed_form_exponents(n, eta_n), rtol=1e-13)
    # the recurrence itself: gamma_{i-1} (2 gamma_{i+1} - gamma_i) = gamma_i gamma_{i+1}, gamma_{n+1} = 1
    ge = np.append(g, 1.0)
    for i in range(1, n):
        assert ge[i - 1] * (2 * ge[i + 1] - ge[i]) == pytest.approx(ge[i] * ge[i + 1], rel=1e-13)


def test_seed_exponents_and_printed_order():
    g, e = fixed_time_smc_exponents(3, 19 / 20, 21 / 20)
    assert [Fraction(x).limit_denominator(100) for x in g] == [Fraction(19, 22), Fraction(19, 21), Fraction(19, 20)]
    assert [Fraction(x).limit_denominator(100) for x in e] == [Fraction(21, 18), Fraction(21, 19), Fraction(21, 20)]
    gp, ep = fixed_time_smc_exponents(3, 19 / 20, 21 / 20, "printed_reverse")
    assert [Fraction(x).limit_denominator(100) for x in gp] == [Fraction(19, 20), Fraction(19, 21), Fraction(19, 22)]
    np.testing.assert_array_equal(ep, e)


def test_bound_18_spec_vector():
    b = bounds.bi_limit_chain_bound((6, 11, 6), (6, 11, 6), 19 / 20, 21 / 20)
    assert b.applicable and b.value == pytest.approx(134.2019, abs=1e-3)
    assert bounds.bi_limit_chain_bound((6, 11, 6), (6, 11, 6), 19 / 22, 21 / 20).value == pytest.approx(95.5, abs=0.05)


def test_bad_gains_are_rejected():
    model = LumpedChainModel(IntegratorChain(3))
    with pytest.raises(ValueError, match="Hurwitz"):
        AdaptiveFixedTimeSMC(model, [6.0, 11.0, -6.0], [6.0, 11.0, 6.0])
    with pytest.raises(ValueError, match="need 3 gains"):
        AdaptiveFixedTimeSMC(model, [6.0, 11.0], [6.0, 11.0, 6.0])
    with pytest.raises(ValueError, match="gamma_order"):
        AdaptiveFixedTimeSMC(model, [6.0, 11.0, 6.0], [6.0, 11.0, 6.0], gamma_order="reverse")
    with pytest.raises(ValueError, match="s_source"):
        AdaptiveFixedTimeSMC(model, [6.0, 11.0, 6.0], [6.0, 11.0, 6.0], s_source="true")
    ft = high_order_finite_time_smc(model, [6.0, 11.0, 6.0])
    assert np.all(np.asarray(ft.K) == 0) and ft.ref_order == 3


def _drift(t, x):
    return -0.5 * x[-1]


def _gain(t, x):
    return 2.0 + 0.0 * x[0]


CHAINS = {2: ([2.0, 3.0], [1.0], 0.9), 4: ([24.0, 50.0, 35.0, 10.0], [1.0, 3.0, 3.0], 0.95)}


@pytest.mark.parametrize("n", [2, 4])
def test_chain_tracking_and_lemma4_bound(n):
    """Chains of order 2 and 4 with f = -0.5 x_n, g = 2. (i) D = 0 and sigma(0) = 0: D_hat = 0 and
    s = u_n = 0, so the error obeys (36) and must settle within bound (18) of Lemma 4.
    (ii) d = 0.5 sin 2t: tracking to 1e-3 and the identity s = u_n + (D - D_hat) (docs/papers/auv2019.md §6)."""
    k, c, gamma_n = CHAINS[n]
    plant = IntegratorChain(n, f=_drift, g=_gain)
    model = LumpedChainModel(plant)
    T18 = bounds.bi_limit_chain_bound(k, k, gamma_n, 2 - gamma_n)
    assert T18.applicable
    cfg = tb.SimConfig(t1=15.0, dt=1e-3, mode="continuous", save_every=5, bands=(1e-2, 1e-3))
    for amp in (0.0, 0.5):
        obs = FTSMDO(SlidingAuxiliary(c, model, None, "sigma_zero"), 4.0, 8.0, 3.0, 1.5)
        ctrl = AdaptiveFixedTimeSMC(model, k, k, gamma_n, 2 - gamma_n, eta_s=2.0)
        loop = attach_oracle(tb.ClosedLoop(plant=plant, controller=ctrl, reference=Sinusoid(0.5, 1.0), observer=obs,
                                           disturbance=SinusoidalDisturbance(amp, 2.0)))
        for x0 in ([1.0] + [0.0] * (n - 1), [-5.0] + [2.0] * (n - 1)):
            r = tb.simulate(loop, np.array(x0), cfg)
            assert r.status == "ok"
            T = r.settling_online[:, 0]
            assert T[1] < 12.0, (n, amp, x0, T)
            assert T[1] < T18.value
            err = r["d"][:, 0] - r["d_hat"][:, 0]
            np.testing.assert_allclose(r["s"], r["u_n"] + err, atol=1e-9)
            if amp == 0.0:
                assert np.max(np.abs(r["d_hat"][:, 0])) < 1e-2  # only integration round-off excites sign(sigma)
