"""The interval rules of timebound.certify against mpmath at 50 digits: at random points of
random boxes, the exact value of the function (computed by mpmath from the same float64
inputs) lies inside the interval the interpreter returns for the box. The default run takes
about 10^3 points per rule; the slow sweep takes 10^5 points in total per rule."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from timebound.certify import Interval, UnsupportedPrimitive, interval_eval
from timebound.math import sig

mpmath = pytest.importorskip("mpmath")
mp = mpmath.mp
mp.dps = 50

jax.config.update("jax_enable_x64", True)


def _boxes(rng, n, scale, positive=False, width_scale=None):
    c = rng.standard_normal(n) * scale * 10.0 ** rng.uniform(-3, 1, n)
    if positive:
        c = np.abs(c) + 1e-300
    w = np.abs(rng.standard_normal(n)) * (width_scale if width_scale is not None else scale) * 10.0 ** rng.uniform(-8, 0, n)
    lo, hi = c - w, c + w
    if positive:
        lo = np.maximum(lo, np.abs(c) * 1e-3)
    return lo, hi


def _points(rng, lo, hi, k):
    """k points per box: both ends, then uniform inside (float64)."""
    t = rng.uniform(0, 1, (lo.shape[0], k))
    t[:, 0], t[:, 1] = 0.0, 1.0
    return lo[:, None] + t * (hi - lo)[:, None]


def _check(fn, mp_fn, boxes, rng, k):
    """``fn`` traced on scalars; ``boxes`` a list of (lo, hi) per argument. Returns the
    number of points checked; asserts each exact value is inside its box's enclosure."""
    n_args = len(boxes)
    closed = jax.make_jaxpr(fn)(*([0.5] * n_args))
    ins = [Interval(lo, hi) for lo, hi in boxes]
    (out,), _ = interval_eval(closed, *ins)
    pts = [_points(rng, lo, hi, k) for lo, hi in boxes]
    pts = [np.clip(p, lo[:, None], hi[:, None]) for p, (lo, hi) in zip(pts, boxes)]
    checked = 0
    for b in range(boxes[0][0].shape[0]):
        lo_b, hi_b = mpmath.mpf(float(out.lo[b])), mpmath.mpf(float(out.hi[b]))
        for j in range(k):
            args = [mpmath.mpf(float(p[b, j])) for p in pts]
            try:
                v = mp_fn(*args)
            except (ZeroDivisionError, ValueError):
                continue  # outside the function's domain: nothing to enclose
            if isinstance(v, mpmath.mpc) or v != v:
                continue
            assert lo_b <= v <= hi_b, (fn, [float(a) for a in args], float(v), float(out.lo[b]), float(out.hi[b]))
            checked += 1
    return checked


def _mp_sig(x, a):
    return mpmath.sign(x) * (abs(x) ** a if x != 0 else 0)


UNARY = [
    ("neg", lambda x: -x, lambda x: -x, {}),
    ("abs", jnp.abs, abs, {}),
    ("sign", jnp.sign, mpmath.sign, {}),
    ("square", lambda x: x**2, lambda x: x**2, {}),
    ("cube", lambda x: x**3, lambda x: x**3, {}),
    ("pow5", lambda x: x**5, lambda x: x**5, {}),
    ("inverse", lambda x: 1.0 / x, lambda x: 1 / x, {}),
    ("integer_pow-2", lambda x: x ** (-2), lambda x: x ** (-2), {}),
    ("sqrt", jnp.sqrt, mpmath.sqrt, {"positive": True}),
    ("exp", jnp.exp, mpmath.exp, {"scale": 5.0}),
    ("log", jnp.log, mpmath.log, {"positive": True}),
    ("sin", jnp.sin, mpmath.sin, {"scale": 10.0}),
    ("cos", jnp.cos, mpmath.cos, {"scale": 10.0}),
    ("sin-large", jnp.sin, mpmath.sin, {"scale": 1e6}),
    ("tanh", jnp.tanh, mpmath.tanh, {"scale": 3.0}),
    ("sig-0.6", lambda x: sig(x, 0.6), lambda x: _mp_sig(x, mpmath.mpf(0.6)), {}),
    ("sig-1.4", lambda x: sig(x, 1.4), lambda x: _mp_sig(x, mpmath.mpf(1.4)), {}),
    ("pow-0.7", lambda x: x**0.7, lambda x: x ** mpmath.mpf(0.7), {"positive": True}),
    ("where-guard", lambda x: jnp.where(x > 0.1, x * x, -x), lambda x: x * x if x > mpmath.mpf(0.1) else -x, {}),
]

BINARY = [
    ("add", lambda x, y: x + y, lambda x, y: x + y, {}),
    ("sub", lambda x, y: x - y, lambda x, y: x - y, {}),
    ("mul", lambda x, y: x * y, lambda x, y: x * y, {}),
    ("div", lambda x, y: x / y, lambda x, y: x / y, {}),
    ("max", jnp.maximum, max, {}),
    ("min", jnp.minimum, min, {}),
    ("pow-xy", lambda x, y: x**y, lambda x, y: x**y, {"positive": True}),
]


def _run_unary(name, fn, mp_fn, opts, n_boxes, k, seed):
    rng = np.random.default_rng(seed)
    lo, hi = _boxes(rng, n_boxes, opts.get("scale", 1.0), opts.get("positive", False))
    return _check(fn, mp_fn, [(lo, hi)], rng, k)


def _run_binary(name, fn, mp_fn, opts, n_boxes, k, seed):
    rng = np.random.default_rng(seed)
    pos = opts.get("positive", False)
    a = _boxes(rng, n_boxes, 1.0, pos)
    b = _boxes(rng, n_boxes, 1.0, False) if name == "pow-xy" else _boxes(rng, n_boxes, 1.0, pos)
    return _check(fn, mp_fn, [a, b], rng, k)


@pytest.mark.parametrize("name,fn,mp_fn,opts", UNARY, ids=[u[0] for u in UNARY])
def test_unary_rule_encloses_mpmath(name, fn, mp_fn, opts):
    assert _run_unary(name, fn, mp_fn, opts, 100, 10, 1) >= 500


@pytest.mark.parametrize("name,fn,mp_fn,opts", BINARY, ids=[b[0] for b in BINARY])
def test_binary_rule_encloses_mpmath(name, fn, mp_fn, opts):
    assert _run_binary(name, fn, mp_fn, opts, 100, 10, 2) >= 500


@pytest.mark.slow
@pytest.mark.parametrize("name,fn,mp_fn,opts", UNARY, ids=[u[0] for u in UNARY])
def test_unary_rule_encloses_mpmath_1e5(name, fn, mp_fn, opts):
    assert _run_unary(name, fn, mp_fn, opts, 10_000, 10, 11) >= 50_000


@pytest.mark.slow
@pytest.mark.parametrize("name,fn,mp_fn,opts", BINARY, ids=[b[0] for b in BINARY])
def test_binary_rule_encloses_mpmath_1e5(name, fn, mp_fn, opts):
    assert _run_binary(name, fn, mp_fn, opts, 10_000, 10, 12) >= 50_000


def test_sin_cos_hold_their_peaks():
    """A box around pi/2 (+ 2 pi k) must reach 1 for sin, one around pi must reach -1 for cos."""
    ks = np.arange(-50, 50)
    c = np.pi / 2 + 2 * np.pi * ks
    (o,), _ = interval_eval(jax.make_jaxpr(jnp.sin)(0.1), Interval(c - 1e-9, c + 1e-9))
    assert np.all(o.hi == 1.0)
    c = np.pi + 2 * np.pi * ks
    (o,), _ = interval_eval(jax.make_jaxpr(jnp.cos)(0.1), Interval(c - 1e-9, c + 1e-9))
    assert np.all(o.lo == -1.0)


def test_dot_general_and_sum_enclose_mpmath():
    rng = np.random.default_rng(3)
    n_boxes, n = 60, 4
    A = rng.standard_normal((n_boxes, n, n))
    x = rng.standard_normal((n_boxes, n)) * 10.0 ** rng.uniform(-3, 3, (n_boxes, n))
    w = np.abs(x) * 1e-6
    closed = jax.make_jaxpr(lambda A, v: (A @ v, jnp.sum(v * v)))(A[0], x[0])
    (y, s), _ = interval_eval(closed, Interval(A, A), Interval(x - w, x + w))
    for b in range(n_boxes):
        for t in (0.0, 1.0, 0.37):
            v = x[b] - w[b] + t * 2 * w[b]
            exact = mpmath.matrix(A[b].tolist()) * mpmath.matrix(v.tolist())
            for i in range(n):
                assert mpmath.mpf(float(y.lo[b, i])) <= exact[i] <= mpmath.mpf(float(y.hi[b, i]))
            ss = mpmath.fsum(mpmath.mpf(float(vi)) ** 2 for vi in v)
            assert mpmath.mpf(float(s.lo[b])) <= ss <= mpmath.mpf(float(s.hi[b]))


def test_cholesky_solve_encloses_mpmath():
    """jnp.linalg.solve of a symmetric positive definite matrix through cho_solve (cholesky +
    triangular_solve rules) encloses the exact solution for matrices in the box."""
    rng = np.random.default_rng(4)
    n_boxes, n = 30, 3
    R = rng.standard_normal((n_boxes, n, n))
    M = R @ np.swapaxes(R, 1, 2) + n * np.eye(n)
    b = rng.standard_normal((n_boxes, n))
    w = 1e-7 * np.abs(M)
    fn = lambda M, b: jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(M, lower=True), b)  # noqa: E731
    closed = jax.make_jaxpr(fn)(M[0], b[0])
    (x,), _ = interval_eval(closed, Interval(M - w, M + w), Interval(b, b))
    for k in range(n_boxes):
        for t in (0.0, 1.0, 0.5):
            Mk = M[k] - w[k] + t * 2 * w[k]
            Mk = 0.5 * (Mk + Mk.T)
            exact = mpmath.lu_solve(mpmath.matrix(Mk.tolist()), mpmath.matrix(b[k].tolist()))
            for i in range(n):
                assert mpmath.mpf(float(x.lo[k, i])) <= exact[i] <= mpmath.mpf(float(x.hi[k, i]))
    assert np.all(np.isfinite(x.lo)) and np.all(x.hi - x.lo < 1e-3)


def test_three_valued_comparisons_feed_select():
    """x < 0 on [-1, 1] is undecided: select_n gives the hull of both branches and the
    evaluation records a discontinuity; on [1, 2] the predicate is decided."""
    closed = jax.make_jaxpr(lambda x: jnp.where(x < 0.0, -10.0, 10.0))(0.1)
    (o,), ev = interval_eval(closed, Interval(np.array([-1.0, 1.0]), np.array([1.0, 2.0])))
    assert o.lo.tolist() == [-10.0, 10.0] and o.hi.tolist() == [10.0, 10.0]
    assert ev.discontinuous.tolist() == [True, False]


def test_scan_is_unrolled():
    def fn(x):
        return jax.lax.fori_loop(0, 10, lambda i, v: 0.5 * v + 1.0, x)
    closed = jax.make_jaxpr(fn)(0.1)
    (o,), _ = interval_eval(closed, Interval(np.array([0.0]), np.array([1.0])))
    lo_exact = 2.0 - 2.0 * 0.5**10  # x_10 = 2 + (x_0 - 2) 2^-10
    hi_exact = 2.0 - 1.0 * 0.5**10
    assert o.lo[0] <= lo_exact <= o.lo[0] + 1e-12 and o.hi[0] - 1e-12 <= hi_exact <= o.hi[0]


def test_unknown_primitive_is_named():
    closed = jax.make_jaxpr(jnp.arctan)(0.1)
    with pytest.raises(UnsupportedPrimitive, match="atan"):
        interval_eval(closed, Interval(np.array([0.0]), np.array([1.0])))
