"""URED observer (docs/papers/auv2019.md §10) against the FTSMDO on Lemma 3's scalar system."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from timebound import metrics
from timebound.observers.ftsmdo import LumpedChainModel, SlidingAuxiliary
from timebound.observers.ured import URED, ured_phi1, ured_phi2
from timebound.controllers import ZeroControl
from timebound.plants import IntegratorChain
from timebound.signals import Constant, SinusoidalDisturbance
from timebound.sim import ClosedLoop, SimConfig, simulate


@pytest.mark.parametrize("s", [-3.0, -0.2, 0.05, 1.0, 7.5])
def test_phi2_is_phi1_prime_times_phi1(s):
    mu1, mu2 = 1.3, 0.7
    d1 = jax.grad(lambda x: ured_phi1(x, mu1, mu2))(s)
    assert float(ured_phi2(s, mu1, mu2)) == pytest.approx(float(d1 * ured_phi1(s, mu1, mu2)), rel=1e-12)


def _run(x0, D0, amp=0.0):
    chain = IntegratorChain(1)
    obs = URED(SlidingAuxiliary([], LumpedChainModel(chain), Constant([0.0]), "Z_zero"), 4.0, 12.0, 1.0, 2.0)
    loop = ClosedLoop(plant=chain, controller=ZeroControl(1), reference=Constant([0.0]), observer=obs,
                      disturbance=SinusoidalDisturbance(amp, offset=D0))
    # open loop: the plant x' = D grows without bound by design (x = D0 t), so the relative
    # divergence rule is off; only the observer error is judged
    cfg = SimConfig(t1=4.0, dt=1e-4, mode="continuous", save_every=10, divergence_factor=None)
    return simulate(loop, np.array([float(x0)]), cfg)


def test_uniform_in_the_disturbance_initial_state():
    """With the like-for-like gains of the scenario (k1 mu1 = 4, k2 mu1^2/2 = 6) the FTSMDO cannot
    converge before |zeta0|/eta (= 166.7 s for zeta0 = 1000, docs/papers/auv2019.md §3); the URED's linear and
    quadratic correction terms make it uniform: it converges within ~1 s for zeta0 = 10 ... 1000."""
    T = []
    for D0 in (10.0, 1000.0):
        r = _run(0.0, D0)
        err = r["d"][:, 0] - r["d_hat"][:, 0]
        T.append(metrics.settling_time(r.time, err, 1e-2))
        assert np.max(np.abs(err[r.time > 3])) < 1e-3
    assert T[1] < 1.5 < 1000.0 / 6.0
    assert T[1] - T[0] < 1.0
    r = _run(1000.0, 0.0)  # large sigma(0) as well
    assert metrics.settling_time(r.time, r["sigma"], 1e-3) < 1.5


def test_tracks_a_sinusoid_with_bounded_rate():
    r = _run(0.0, 0.0, amp=2.0)  # |D'| <= 2 < k2 mu1^2 / 2 = 6
    err = r["d"][:, 0] - r["d_hat"][:, 0]
    assert np.max(np.abs(err[r.time > 1])) < 2e-3


def test_bad_gain():
    aux = SlidingAuxiliary([], LumpedChainModel(IntegratorChain(1)))
    with pytest.raises(ValueError, match="k2"):
        URED(aux, 4.0, -1.0)
    with pytest.raises(ValueError, match="mu2"):
        URED(aux, 4.0, 1.0, mu2=-1.0)
