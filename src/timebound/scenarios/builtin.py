"""Generic block types available to every scenario file."""

from __future__ import annotations

from typing import Literal

import jax

from .. import actuators, controllers, sensors, signals
from ..plants import AbstractManipulator, AbstractPlant, IntegratorChain, ParameterSwitch, TwoLinkArm
from ..plants import feng_yu_man_arm, point_mass_arm, vertical_arm
from .registry import register_block

Vec = float | list[float]


# plants
@register_block("plant", "two_link_arm")
def _two_link_arm(
    m1: float, m2: float, l1: float, l2: float, lc1: float | None = None, lc2: float | None = None,
    I1: float = 0.0, I2: float = 0.0, J1: float = 0.0, J2: float = 0.0, g: float = 9.81,
    gravity_form: Literal["physical", "printed"] = "physical",
) -> TwoLinkArm:
    return TwoLinkArm(m1, m2, l1, l2, lc1, lc2, I1, I2, J1, J2, g, gravity_form)


@register_block("plant", "feng_yu_man_arm")
def _feng(m1: float = 0.5, m2: float = 1.5, gravity_form: Literal["physical", "printed"] = "printed", g: float = 9.8):
    return feng_yu_man_arm(m1, m2, gravity_form=gravity_form, g=g)


@register_block("plant", "point_mass_arm")
def _point_mass(m1: float = 1.0, m2: float = 1.0, l1: float = 1.0, l2: float = 1.0, g: float = 9.8):
    return point_mass_arm(m1, m2, l1, l2, g=g)


@register_block("plant", "vertical_arm")
def _vertical(m1: float = 2.0, m2: float = 0.85, l1: float = 0.35, l2: float = 0.31, lc1: float | None = None,
              lc2: float | None = None, I1: float = 6.1e-4, I2: float = 2.0e-4, g: float = 9.81):
    return vertical_arm(m1, m2, l1, l2, lc1=lc1, lc2=lc2, I1=I1, I2=I2, g=g)


@register_block("plant", "integrator_chain")
def _chain(order: int):
    return IntegratorChain(order)


@register_block("plant", "parameter_switch")
def _switch(before: AbstractPlant, after: AbstractPlant, t_switch: float):
    return ParameterSwitch(before, after, t_switch)


# references
@register_block("reference", "constant")
def _const(value: Vec):
    return signals.Constant(value)


@register_block("reference", "step")
def _step(amplitude: Vec, delay: Vec = 0.0, initial: Vec = 0.0):
    return signals.Step(amplitude, delay, initial)


@register_block("reference", "sinusoid")
def _sin_ref(amplitude: Vec, omega: Vec = 1.0, phase: Vec = 0.0, offset: Vec = 0.0):
    return signals.Sinusoid(amplitude, omega, phase, offset)


@register_block("reference", "quintic")
def _quintic(start: Vec, goal: Vec, duration: float, t0: float = 0.0):
    return signals.Quintic(start, goal, duration, t0)


# disturbances
@register_block("disturbance", "sinusoid")
def _sin_dist(amplitude: Vec, omega: Vec = 1.0, phase: Vec = 0.0, offset: Vec = 0.0):
    return signals.SinusoidalDisturbance(amplitude, omega, phase, offset)


@register_block("disturbance", "windowed")
def _windowed(inner: signals.AbstractDisturbance, t_on: float, t_off: float):
    return signals.Windowed(inner, t_on, t_off)


@register_block("disturbance", "sum")
def _sum(terms: list[signals.AbstractDisturbance]):
    return signals.SumDisturbance(tuple(terms))


@register_block("disturbance", "band_limited_noise")
def _noise(seed: int, std: Vec, bandwidth: float, n: int = 1, n_tones: int = 64):
    return signals.BandLimitedNoise(jax.random.PRNGKey(seed), std, bandwidth, n, n_tones)


# actuators
@register_block("actuator", "ideal")
def _ideal():
    return actuators.IdealActuator()


@register_block("actuator", "saturation")
def _sat(limit: Vec):
    return actuators.Saturation(limit)


@register_block("actuator", "dead_zone")
def _dz(slope: Vec, b_right: Vec, b_left: Vec):
    return actuators.DeadZone(slope, b_right, b_left)


@register_block("actuator", "fault")
def _fault(effectiveness: Vec, bias: Vec = 0.0, t_fault: float = 0.0):
    return actuators.ActuatorFault(effectiveness, bias, t_fault)


@register_block("actuator", "chain")
def _chain_act(stages: list[actuators.AbstractActuator]):
    return actuators.Chain(tuple(stages))


# sensors
@register_block("sensor", "full_state")
def _full():
    return sensors.FullState()


@register_block("sensor", "noisy")
def _noisy(noise: signals.AbstractDisturbance):
    return sensors.NoisySensor(noise)


# controllers
@register_block("controller", "pd")
def _pd(kp: Vec, kd: Vec, feedforward: bool = True):
    return controllers.PD(kp, kd, feedforward)


@register_block("controller", "computed_torque_pd")
def _ctpd(model: AbstractManipulator, kp: Vec, kd: Vec):
    return controllers.ComputedTorquePD(model, kp, kd)
