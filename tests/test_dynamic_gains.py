"""Float gains are run-time inputs: a new value neither retraces nor recompiles.

A user's block with ``kp: float`` fields (the README pattern) on a double integrator. The
number of traces is counted inside the block's ``control`` (a Python side effect runs only
while JAX traces). Each reused program is checked against an independent run: the closed
form of the critically damped loop, and a fresh compilation in which the gain is a
compile-time constant (``eqx.field(static=True)``).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import timebound as tb
from timebound.plants import IntegratorChain
from timebound.sim import ProgramCache, native, use_program_cache
from timebound.sim import TracedFloatError
from timebound.signals import Constant

TRACES = {"n": 0}


class FloatPD(tb.AbstractController):
    """``u = -kp e - kd e'`` with plain float gains (traced: counted)."""

    kp: float
    kd: float
    ref_order = 1

    def control(self, t, s, y, ref, d_hat):
        TRACES["n"] += 1
        return -self.kp * (y[:1] - ref[0]) - self.kd * (y[1:2] - ref[1])


class StaticPD(tb.AbstractController):
    """The same law with the gains as compile-time constants (each value compiles)."""

    kp: float = eqx.field(static=True)
    kd: float = eqx.field(static=True)
    ref_order = 1

    def control(self, t, s, y, ref, d_hat):
        return -self.kp * (y[:1] - ref[0]) - self.kd * (y[1:2] - ref[1])


class BranchyPD(tb.AbstractController):
    """A float gain used in Python control flow: it cannot be a run-time input."""

    kp: float
    kd: float = 1.0
    ref_order = 1

    def control(self, t, s, y, ref, d_hat):
        k = self.kp if self.kp > 0 else 0.0
        return -k * (y[:1] - ref[0]) - self.kd * y[1:2]


X0 = np.array([1.0, 0.0])
# continuous mode: RK4 on the closed loop itself, so the closed form holds to O(dt^4)
CFG = tb.SimConfig(t1=2.0, dt=1e-3, mode="continuous", save_every=10)


def _loop(ctrl):
    return tb.ClosedLoop(plant=IntegratorChain(2), controller=ctrl, reference=Constant([0.0]))


def _critically_damped(w, t):
    """``e'' + 2w e' + w^2 e = 0``, ``e(0) = 1``, ``e'(0) = 0``: ``e = (1 + w t) exp(-w t)``."""
    return (1.0 + w * t) * np.exp(-w * t)


def _gains(w):
    return w * w, 2.0 * w


@pytest.mark.parametrize("backend", ["xla", "native"])
def test_a_second_gain_value_reuses_the_compiled_program(backend, tmp_path, monkeypatch):
    if backend == "native" and not native.native_available():
        pytest.skip("no C compiler")
    with use_program_cache(ProgramCache(tmp_path)):
        _reuses_the_compiled_program(backend, tmp_path)


def _reuses_the_compiled_program(backend, tmp_path):
    first = tb.simulate(_loop(FloatPD(*_gains(2.0))), X0, CFG, backend=backend)
    n_traced = TRACES["n"]
    libs = sorted(tmp_path.glob("*.so"))
    second = tb.simulate(_loop(FloatPD(*_gains(3.0))), X0, CFG, backend=backend)
    assert first.attrs["backend"] == second.attrs["backend"] == backend
    assert TRACES["n"] == n_traced, "a new gain value retraced the loop"
    assert sorted(tmp_path.glob("*.so")) == libs, "a new gain value built a new C library"
    # the reused program computes with the new value: the closed form of w = 3 ...
    q = second["x"][:, 0]
    assert np.max(np.abs(q - _critically_damped(3.0, second.time))) < 1e-9
    assert np.max(np.abs(first["x"][:, 0] - _critically_damped(2.0, first.time))) < 1e-9
    assert np.max(np.abs(q - first["x"][:, 0])) > 0.1
    # ... and exactly what a fresh compilation with kp, kd as constants computes
    fresh = tb.simulate(_loop(StaticPD(*_gains(3.0))), X0, CFG, backend=backend)
    np.testing.assert_array_equal(second["x"], fresh["x"])
    np.testing.assert_array_equal(second["u"], fresh["u"])


def test_a_batch_with_a_new_gain_value_does_not_retrace():
    x0s = np.array([[1.0, 0.0], [0.5, 0.0]])
    a = tb.simulate_batch(_loop(FloatPD(*_gains(2.0))), x0s, CFG, backend="xla")
    n_traced = TRACES["n"]
    b = tb.simulate_batch(_loop(FloatPD(*_gains(3.0))), x0s, CFG, backend="xla")
    assert TRACES["n"] == n_traced
    for i, e0 in enumerate(x0s[:, 0]):
        assert np.max(np.abs(a.signals["x"][i, :, 0] - e0 * _critically_damped(2.0, a.time))) < 1e-9
        assert np.max(np.abs(b.signals["x"][i, :, 0] - e0 * _critically_damped(3.0, b.time))) < 1e-9


def test_systems_differing_in_a_float_gain_stack_into_one_batch():
    """Before, ``stack_systems`` kept the float gains of the first system for every run."""
    ws = (1.5, 2.5, 4.0)
    stacked = tb.stack_systems([_loop(FloatPD(*_gains(w))) for w in ws])
    res = tb.simulate_batch(stacked, np.tile(X0, (3, 1)), CFG, vary_system=True, backend="xla")
    for i, w in enumerate(ws):
        assert np.max(np.abs(res.signals["x"][i, :, 0] - _critically_damped(w, res.time))) < 1e-9


def test_a_float_field_used_as_a_python_number_is_named():
    with pytest.raises(TracedFloatError) as info:
        tb.simulate(_loop(BranchyPD(4.0)), X0, CFG, backend="xla")
    err = info.value
    assert err.field == "controller.kp" and err.value == "4.0"
    assert "eqx.field(static=True)" in str(err) and "kd" not in err.field


def test_float_leaves_become_weak_float64_arrays_and_nothing_else_changes():
    from timebound.sim import dynamic_floats, float_leaf_paths

    loop = _loop(FloatPD(4.0, 4.0))
    assert float_leaf_paths(loop) == [".controller.kp", ".controller.kd"]
    dyn = dynamic_floats(loop)
    assert float_leaf_paths(dyn) == []
    kp = dyn.controller.kp
    assert kp.shape == () and kp.dtype == jnp.float64 and kp.weak_type and float(kp) == 4.0
    assert dynamic_floats(dyn).controller.kp is kp  # arrays are left as they are
    assert dynamic_floats(loop, batch=3).controller.kd.shape == (3,)
