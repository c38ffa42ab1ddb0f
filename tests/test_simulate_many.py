"""simulate_many: runs batched by structure give each run's own result."""

from __future__ import annotations

import numpy as np
import pytest

import timebound as tb
from timebound.plants import IntegratorChain
from timebound.signals import Constant
from timebound.sim import RunItem, simulate_many, structure_key

CFG = tb.SimConfig(t1=1.0, dt=1e-3, save_every=10, mode="continuous")  # the law at every RK4 stage: O(dt^4)


def _pd(kp, kd):
    return tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(kp, kd), reference=Constant([0.0]))


def _critically_damped(w, t, x0=1.0):
    # x'' = -w^2 x - 2 w x' (PD with kp = w^2, kd = 2w, zero reference) from (x0, 0): (1 + w t) e^{-w t} x0
    return (1.0 + w * t) * np.exp(-w * t) * x0


def test_runs_of_one_structure_share_a_batch_and_keep_their_own_numbers():
    a, b = _pd(4.0, 4.0), _pd(9.0, 6.0)  # w = 2 and w = 3: one structure, other values
    c = tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(4.0, 4.0, feedforward=False), reference=Constant([0.0]))
    assert structure_key(a) == structure_key(b) != structure_key(c)
    x0 = np.array([1.0, 0.0])
    out = simulate_many([RunItem("b", b, x0, CFG), RunItem("a", a, x0, CFG), RunItem("c", c, x0, CFG)])
    assert list(out) == ["b", "a", "c"] and all(out[k].name == k for k in out)
    # RK4 at dt = 1e-3 against the closed form: O(dt^4) error
    assert np.max(np.abs(out["a"]["x"][:, 0] - _critically_damped(2.0, out["a"].time))) < 1e-9
    assert np.max(np.abs(out["b"]["x"][:, 0] - _critically_damped(3.0, out["b"].time))) < 1e-9
    np.testing.assert_allclose(out["c"]["x"], out["a"]["x"], rtol=0, atol=1e-12)  # zero reference: feedforward is zero


def test_repeated_keys_are_refused():
    x0 = np.array([1.0, 0.0])
    with pytest.raises(ValueError, match="repeated: \\['a'\\]"):
        simulate_many([RunItem("a", _pd(1.0, 2.0), x0, CFG), RunItem("a", _pd(1.0, 2.0), x0, CFG)])
