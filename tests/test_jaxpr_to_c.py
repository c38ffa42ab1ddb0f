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


def test_add_any_of_a_derivative_is_translated_as_add():
    """``add_any`` (the sum of tangents jax.jacfwd emits where a value fans out, e.g. d(x x)/dx =
    x + x) is an addition: its C is the same as that of ``add`` on the same operands."""
    from jax._src.ad_util import add_jaxvals_p

    assert "add_any" in str(jax.make_jaxpr(jax.jacfwd(lambda x: x * x))(1.0))
    from timebound.sim.jaxpr_to_c import CValue

    for inputs in ("literals", "buffers"):
        emitted = []
        for fn in (lambda a, b: add_jaxvals_p.bind(a, b), jax.lax.add):
            closed = jax.make_jaxpr(fn)(jnp.float64(1.0), jnp.float64(2.0))
            w = CFunctionWriter()
            if inputs == "literals":
                ins = [w.literal_value(np.asarray(v), np.float64) for v in (1.0, 2.0)]
            else:
                ins = [CValue.in_buffer((), "x", k) for k in range(2)]
            (out,) = w.run(closed, ins)
            emitted.append((list(w.lines), str(out.atoms[()])))
        assert emitted[0] == emitted[1], inputs
    assert emitted[0][1] != "3.0"  # from buffers: a C expression, not a folded literal
