"""The C translator's primitive-rule table (:data:`timebound.sim.jaxpr_to_c.C_RULES`).

The arithmetic of every rule is checked against XLA by tests/test_native.py and
tests/test_native_scenarios.py (two compilers of one tick); here: the dispatch itself."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import timebound  # noqa: F401  (float64)
from timebound.sim.jaxpr_to_c import C_RULES, CFunctionWriter, UnsupportedPrimitive


def _translate(fn, *args):
    closed = jax.make_jaxpr(fn)(*args)
    w = CFunctionWriter()
    ins = [w.literal_value(np.asarray(a), np.asarray(a).dtype) for a in args]
    return w, w.run(closed, ins)


def test_a_primitive_without_a_rule_is_named():
    assert "erf_inv" not in C_RULES
    with pytest.raises(UnsupportedPrimitive, match="erf_inv"):
        _translate(jax.lax.erf_inv, jnp.float64(0.5))


def test_a_float_only_rule_refuses_integers():
    with pytest.raises(UnsupportedPrimitive, match="square on int64"):
        _translate(jax.lax.square, jnp.int64(3))


def test_exact_integer_rules_fold_on_literals():
    # (7 - 3) * 2 and |-5| on int64 literals fold to literals at translation time: no C emitted
    w, (out,) = _translate(lambda a, b: (a - b) * 2 + jnp.abs(-a), jnp.int64(7), jnp.int64(3))
    assert w.const_value(out.atoms[()]) == 15 and w.lines == []


def test_float_division_is_never_folded():
    # 1/3 in C is left to the C compiler's IEEE division (a fold would be Python's: the same
    # here, but the rule keeps every inexact operation in C)
    w, (out,) = _translate(lambda a, b: a / b, jnp.float64(1.0), jnp.float64(3.0))
    assert w.const_value(out.atoms[()]) is None and any("/" in line for line in w.lines)
