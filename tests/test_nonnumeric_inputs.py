"""Non-numeric values given to the shipped block constructors (issue 15, "the bar": no
silent accept, no raw traceback).

Every row of the controller/observer table of ``test_gain_validation`` and of the
plant/actuator/sensor/signal/disturbance table below gets, for each numeric parameter, a
string, ``None``, a dict, junk or ragged lists, a bool where a number is expected, a complex
number, an object. Invariant: the block is built only where the value is documented as
valid (``None`` for a parameter whose default is ``None``); otherwise construction raises
``ValueError`` whose message names ``Class.param=<value>`` and says what the parameter must
be (a composite names the inner class that holds the parameter: ``RFTSC(k1="x")`` says
``FTSC.k1='x': ...``). The mechanism is the annotation-driven check of :mod:`timebound._validate`
(``TypedFields``), not per-class code.
"""

from __future__ import annotations

import inspect
import re
import warnings

import jax
import numpy as np
import pytest

from test_gain_validation import TABLE, TRACEABLE
from timebound.actuators import ActuatorFault, DeadZone, Saturation
from timebound.differentiators import DifferentiatedReference
from timebound.disturbances import ViscousLoad
from timebound.plants import IntegratorChain, ParameterSwitch, TwoLinkArm, point_mass_arm
from timebound.plants.auv import AUVDepthPlane
from timebound.plants.linear_motor import LinearMotor
from timebound.plants.manipulator import JointFriction
from timebound.signals import (
    BandLimitedNoise, Constant, HeldGaussianNoise, Quintic, ScaledDisturbance, Sinusoid, SinusoidalDisturbance, Step, Windowed, Zero,
)

KEY = jax.random.PRNGKey(0)
W = SinusoidalDisturbance(1.0)

# (name, build(**one override) from valid values, [numeric parameters])
OTHERS = [
    ("TwoLinkArm", lambda m1=1.0, m2=1.0, l1=1.0, l2=1.0, lc1=None, lc2=None, I1=0.0, I2=0.0, J1=0.0, J2=0.0, g=9.81, gravity_form="physical":
        TwoLinkArm(m1, m2, l1, l2, lc1, lc2, I1, I2, J1, J2, g, gravity_form), ["m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "J1", "J2", "g", "gravity_form"]),
    ("IntegratorChain", lambda order=2: IntegratorChain(order), ["order"]),
    ("ParameterSwitch", lambda t_switch=1.0: ParameterSwitch(IntegratorChain(2), IntegratorChain(2), t_switch), ["t_switch"]),
    ("JointFriction", lambda viscous=(0.1, 0.1), coulomb=(0.0, 0.0), coulomb_smoothing=0.01: JointFriction(np.asarray(viscous), np.asarray(coulomb), coulomb_smoothing),
        ["coulomb_smoothing"]),
    ("AUVDepthPlane", lambda I_yy=119.1, h=1.41, disturbance_input="d_tur", disturbance_sign=-1: AUVDepthPlane(I_yy=I_yy, h=h, disturbance_input=disturbance_input,
        disturbance_sign=disturbance_sign), ["I_yy", "h", "disturbance_input", "disturbance_sign"]),
    ("LinearMotor", lambda mass=1.0, viscous=0.0, coulomb=0.0, coulomb_velocity=0.01, ripple_amplitude=0.0, ripple_pitch=0.06:
        LinearMotor(mass, viscous, coulomb, coulomb_velocity, ripple_amplitude, ripple_pitch), ["mass", "viscous", "coulomb", "coulomb_velocity", "ripple_amplitude", "ripple_pitch"]),
    ("Saturation", lambda limit=10.0: Saturation(limit), ["limit"]),
    ("DeadZone", lambda slope=1.0, b_right=0.1, b_left=-0.1: DeadZone(slope, b_right, b_left), ["slope", "b_right", "b_left"]),
    ("ActuatorFault", lambda effectiveness=0.5, bias=0.0, t_fault=1.0: ActuatorFault(effectiveness, bias, t_fault), ["effectiveness", "bias", "t_fault"]),
    ("Constant", lambda value=1.0: Constant(value), ["value"]),
    ("Step", lambda amplitude=1.0, delay=0.0, initial=0.0: Step(amplitude, delay, initial), ["amplitude", "delay", "initial"]),
    ("Sinusoid", lambda amplitude=1.0, omega=1.0, phase=0.0, offset=0.0: Sinusoid(amplitude, omega, phase, offset), ["amplitude", "omega", "phase", "offset"]),
    ("Quintic", lambda start=0.0, goal=1.0, duration=1.0, t0=0.0: Quintic(start, goal, duration, t0), ["start", "goal", "duration", "t0"]),
    ("SinusoidalDisturbance", lambda amplitude=1.0, omega=1.0, phase=0.0, offset=0.0: SinusoidalDisturbance(amplitude, omega, phase, offset),
        ["amplitude", "omega", "phase", "offset"]),
    ("Windowed", lambda t_on=0.0, t_off=1.0: Windowed(W, t_on, t_off), ["t_on", "t_off"]),
    ("ScaledDisturbance", lambda gain=(2.0,): ScaledDisturbance(W, np.asarray(gain) if isinstance(gain, tuple) else gain), ["gain"]),
    ("BandLimitedNoise", lambda std=0.1, bandwidth=10.0, n=1, n_tones=8: BandLimitedNoise(KEY, std, bandwidth, n, n_tones), ["std", "bandwidth", "n", "n_tones"]),
    ("HeldGaussianNoise", lambda std=0.1, hold=0.01, t_max=1.0, n=1: HeldGaussianNoise(KEY, std, hold, t_max, n), ["std", "hold", "t_max", "n"]),
    ("Zero", lambda n=1: Zero(n), ["n"]),
    ("DifferentiatedReference", lambda order=2, t1=0.05, dt=1e-3, lam=5.0: DifferentiatedReference(Sinusoid(1.0), order, t1, dt, lam), ["order", "t1", "dt", "lam"]),
    ("ViscousLoad", lambda coefficient=0.5: ViscousLoad(coefficient), ["coefficient"]),
]

ROWS = [(name, build, list(params)) for name, build, params in TABLE] + OTHERS


class _Junk:
    def __repr__(self):
        return "<junk>"


NON_NUMERIC = [
    "x", "1.0", "", None, {}, {"a": 1.0}, [], [[]], ["a"], [1.0, "a"], [1.0, [2.0, 3.0]], [[1.0, 2.0], [3.0]], [None, 1.0], (1.0, {}),
    True, False, np.bool_(True), [True, False], 1j, [1j], b"1", _Junk(), np.array(["a", "b"]), np.array([1.0, None], dtype=object),
]
CASES = [(name, build, p, v) for name, build, params in ROWS for p in params for v in NON_NUMERIC]
# the default run: every row and parameter with one value of each sort; -m slow: all of them
FAST_VALUES = ["x", None, {"a": 1.0}, [1.0, "a"], [[1.0, 2.0], [3.0]], True, 1j, _Junk()]


def _defaults(build):
    return {k: v.default for k, v in inspect.signature(build).parameters.items()}


def outcome(name, build, param, value) -> str:
    """``"ok"`` (refused naming the field, or a documented valid value accepted),
    ``"silent"`` (accepted although not numeric) or ``"unnamed"`` (another exception, or a
    message that does not name ``param=``)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            build(**{param: value})
    except ValueError as exc:
        return "ok" if re.search(rf"(^|[.\s,]){re.escape(param)}\s*=", str(exc)) else "unnamed"
    except Exception:  # noqa: BLE001 - the probe counts them
        return "unnamed"
    if value is None and _defaults(build).get(param, 0) is None:
        return "ok"
    if isinstance(value, str) and isinstance(_defaults(build).get(param), str):
        return "unnamed"  # a Literal field took an unknown string
    return "silent"


def test_the_valid_values_of_every_row_build():
    for _, build, _ in OTHERS:
        build()


def _check(name, build, param, value) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if value is None and _defaults(build).get(param, 0) is None:
            build(**{param: value})  # documented as valid
            return
        with pytest.raises(ValueError) as err:
            build(**{param: value})
    msg = str(err.value)
    # Class.param= (the class that holds it: RFTSC's k1 is its nominal FTSC's), then the rule
    assert re.search(rf"\b[A-Z]\w*\.{re.escape(param)}=", msg) and "must be" in msg, msg


@pytest.mark.parametrize("name,build,params", ROWS, ids=[r[0] for r in ROWS])
def test_a_non_numeric_value_is_refused_naming_class_field_and_rule(name, build, params):
    for param in params:
        for value in FAST_VALUES:
            _check(name, build, param, value)


@pytest.mark.slow
@pytest.mark.parametrize("name,build,params", ROWS, ids=[r[0] for r in ROWS])
def test_full_non_numeric_corpus(name, build, params):
    for param in params:
        for value in NON_NUMERIC:
            _check(name, build, param, value)


def test_the_check_catches_a_silent_accept_and_an_unnamed_error():
    """The invariant can fail: a constructor that takes a string, and one whose error does
    not name the field, are both reported."""
    with pytest.raises(pytest.fail.Exception):
        _check("Fake", lambda k=1.0: k, "k", "x")

    def unnamed(k=1.0):
        raise ValueError("something went wrong")

    with pytest.raises(AssertionError):
        _check("Fake", unnamed, "k", "x")
    assert outcome("Fake", lambda k=1.0: k, "k", "x") == "silent" and outcome("Fake", unnamed, "k", "x") == "unnamed"


def test_the_rule_text_of_a_string_gain():
    """The exact message: class, field, short repr, rule (independent of the table)."""
    from timebound.controllers import PD

    with pytest.raises(ValueError, match=r"^PD\.kp='x': must be a real number or an array of real numbers$"):
        PD("x", 8.0)
    with pytest.raises(ValueError, match=r"^PD\.feedforward='yes': must be a bool$"):
        PD(16.0, 8.0, feedforward="yes")
    with pytest.raises(ValueError, match=r"^Saturation\.limit=True: must be a real number or an array of real numbers \(not a bool\)$"):
        Saturation(True)


def test_numeric_values_still_build_traced_and_numpy():
    """Numbers, NumPy scalars and arrays, JAX arrays and tracers (jit over a gain) pass."""
    from timebound.controllers import PD

    for v in (16, 16.0, np.float32(16.0), np.int64(16), np.asarray([16.0, 4.0]), jax.numpy.asarray(16.0), [16.0, 4.0], (1, 2)):
        PD(v, 8.0)
    jax.jit(lambda g: PD(g, 8.0).kp)(2.0)
    jax.vmap(lambda g: Saturation(g).limit)(jax.numpy.asarray([1.0, 2.0]))
    assert TRACEABLE  # the jit/vmap table of test_gain_validation is still exercised there


if __name__ == "__main__":  # the probe: counts before/after
    from collections import Counter

    c = Counter(outcome(*case) for case in CASES)
    print(len(CASES), dict(c))
