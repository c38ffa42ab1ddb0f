"""State-dependent disturbances (timebound.disturbances) and the open-loop controller.

TipForceDisturbance is checked against the paper's Jacobian form in tests/test_wang2024.py."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

from timebound.controllers import ZeroControl
from timebound.disturbances import TipForceDisturbance, ViscousLoad
from timebound.plants import IntegratorChain
from timebound.signals import Constant, Zero
from timebound.sim import ClosedLoop, SimConfig, simulate


def test_viscous_load_is_minus_c_times_velocity():
    w = ViscousLoad([0.5, 2.0])
    x = jnp.array([10.0, -20.0, 3.0, -4.0])  # q = (10, -20), q' = (3, -4)
    assert np.allclose(np.asarray(w(0.0, x)), [-1.5, 8.0], rtol=0, atol=0)


def test_open_loop_viscous_decay_matches_closed_form():
    # x'' = u + w with u = 0 (ZeroControl) and w = -c x': x'(t) = v0 exp(-c t),
    # x(t) = x0 + v0 (1 - exp(-c t)) / c
    c, x0, v0, t1 = 1.5, 0.2, 2.0, 3.0
    loop = ClosedLoop(plant=IntegratorChain(2), controller=ZeroControl(1), reference=Constant([0.0]),
                      disturbance=ViscousLoad(c))
    res = simulate(loop, np.array([x0, v0]), SimConfig(t1=t1, dt=1e-3, mode="continuous"))
    t, x = res.time, res["x"]
    assert res.status == "ok"
    assert np.max(np.abs(x[:, 1] - v0 * np.exp(-c * t))) < 1e-10
    assert abs(x[-1, 0] - (x0 + v0 * (1 - math.exp(-c * t1)) / c)) < 1e-10
    assert np.all(np.asarray(res["u"]) == 0.0)


def test_bad_inputs_name_the_field():
    with pytest.raises(ValueError, match="ViscousLoad.coefficient"):
        ViscousLoad([[1.0, 2.0]])
    with pytest.raises(ValueError, match="ZeroControl.n"):
        ZeroControl(0)
    with pytest.raises(ValueError, match="TipForceDisturbance.arm=IntegratorChain"):
        TipForceDisturbance(IntegratorChain(2), Zero(2), Zero(2))
