"""Observers see the applied input when they say so.

An observer built with ``input="applied"`` receives ``actuator(t, u)`` (after saturation,
dead-zone and faults); with ``input="commanded"`` (the default) it receives ``u``. The
test uses an active dead-zone and an observer whose state is the integral of the input it
sees, so the two readings have closed forms.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

from timebound.actuators import DeadZone
from timebound.controllers.base import AbstractController
from timebound.observers import FTSMDO
from timebound.observers.base import AbstractObserver
from timebound.observers.ftsmdo import LumpedChainModel, SlidingAuxiliary
from timebound.plants import IntegratorChain
from timebound.signals import Constant
from timebound.sim import ClosedLoop, SimConfig, simulate


class ConstantInput(AbstractController):
    """``u = 1.5``."""

    ref_order = 0

    def control(self, t, s, y, ref, d_hat):
        return jnp.array([1.5])


class InputIntegral(AbstractObserver):
    """``s' = u``: its state is the integral of the input it is given."""

    def __init__(self, *, input="commanded"):
        self.input = input

    def init(self, y0):
        return jnp.zeros(1)

    def estimate(self, s, y):
        return jnp.zeros(1)

    def deriv(self, t, s, y, u):
        return u

    def signals(self, t, s, y, u):
        return {"seen_integral": s[0], "seen_u": u[0]}


# dead-zone of auv2019 (6): slope 2, b_r = 0.5: DZ(1.5) = 2 (1.5 - 0.5) = 2.0
DZ = DeadZone(2.0, 0.5, -0.5)


@pytest.mark.parametrize("which,rate", [("commanded", 1.5), ("applied", 2.0)])
def test_observer_sees_the_input_it_asks_for(which, rate):
    loop = ClosedLoop(plant=IntegratorChain(1), controller=ConstantInput(), reference=Constant([0.0]),
                      observer=InputIntegral(input=which), actuator=DZ)
    res = simulate(loop, np.array([0.0]), SimConfig(t1=1.0, dt=0.01))
    assert res.ok
    # the plant always gets the applied input: x(1) = DZ(1.5) * 1 = 2
    assert math.isclose(float(res["x"][-1, 0]), 2.0, rel_tol=1e-12)
    assert np.allclose(res["seen_u"], rate, rtol=0, atol=0)
    assert math.isclose(float(res["seen_integral"][-1]), rate * 1.0, rel_tol=1e-12)


def test_every_observer_takes_the_choice_in_its_constructor():
    aux = SlidingAuxiliary([], LumpedChainModel(IntegratorChain(1)), Constant([0.0]), "Z_zero")
    assert FTSMDO(aux, 4.0, 8.0, 6.0, 1.5).input == "commanded"
    assert FTSMDO(aux, 4.0, 8.0, 6.0, 1.5, input="applied").input == "applied"
    with pytest.raises(ValueError, match=r"FTSMDO.input='after': must be 'commanded'"):
        FTSMDO(aux, 4.0, 8.0, 6.0, 1.5, input="after")
    import inspect

    from timebound import observers

    for name in ("LinearESO", "FTDO", "FTSMDO", "FxTESDO", "PTNDO", "URED"):
        params = inspect.signature(getattr(observers, name).__init__).parameters
        assert params["input"].default == "commanded" and params["input"].kind is inspect.Parameter.KEYWORD_ONLY, name


# the same choice from a scenario file: `[observer] params.input`, for every packaged observer type
_FILES = {  # observer type -> a packaged file that uses it (linear_eso and ured: a gao2021 / auv2019 case)
    "ftdo": ("wang2024/tracking", None),
    "fxtesdo": ("gao2021/s4_fxtesdo", None),
    "fxtesdo_manipulator": ("panda/fxtidtc_fxtesdo", None),
    "ftsmdo": ("auv2019/deadzone", None),
    "ured": ("auv2019/deadzone", "compared_x001"),
    "ptndo": ("ptsmc2025/example_a", None),
}


def test_every_observer_block_type_is_covered():
    from timebound.scenarios.registry import block_types

    assert set(block_types("observer")) - {"linear_eso"} <= set(_FILES)


_HEAVY = {"fxtesdo_manipulator"}  # the 7-joint Panda from its URDF: slow to build


@pytest.mark.parametrize("block", [pytest.param(b, marks=pytest.mark.slow) if b in _HEAVY else b for b in sorted(_FILES)])
def test_scenario_files_choose_the_observer_input(block):
    from timebound.scenarios import ScenarioError, load_scenario

    file, case = _FILES[block]
    scen = load_scenario(file)
    scen = scen.case(case) if case else scen
    assert scen.observer.type == block and "input" not in scen.observer.params  # the files keep the default, commanded
    built = scen.with_overrides({"observer.params.input": "applied"}).build()[0]
    assert built.observer.input == "applied"
    with pytest.raises(ScenarioError, match=r"observer\.params\.input.*after"):
        scen.with_overrides({"observer.params.input": "after"}).build()


def test_linear_eso_block_takes_the_input_too():
    from timebound.scenarios import load_scenario

    data = load_scenario("gao2021/s4_fxtesdo").model_dump()
    params = dict(data["observer"]["params"])
    data["observer"] = {"type": "linear_eso", "params": {"model": params["model"], "l1": 30.0, "l2": 300.0, "l3": 1000.0, "input": "applied"}}
    from timebound.scenarios import parse_scenario

    assert parse_scenario(data).build()[0].observer.input == "applied"
