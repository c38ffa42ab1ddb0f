"""An interval interpreter of jaxprs: the project's own JAX functions (``jax.make_jaxpr``)
evaluated on float64 intervals with outward rounding.

Every value of the program is an :class:`Interval` (``lo``, ``hi`` arrays, a leading batch
axis of ``B`` boxes evaluated at once) or, for a predicate, a :class:`Truth` (three-valued:
``can_true``, ``can_false``). The rules are one table, :data:`RULES` ``{primitive: rule}``,
the pattern of the C translator (:mod:`timebound.sim.jaxpr_to_c`). Rounding: the basic IEEE
operations (``+ - * /``, ``sqrt``) are correctly rounded, so one ulp outward
(``np.nextafter``) on each computed bound encloses the exact result; the library functions
(``exp``, ``log``, ``sin``, ``cos``, ``tanh``, ``pow``) get :data:`LIBM_ULPS` ulps outward
(glibc documents errors of at most a few ulps for them; the rule tests check every rule against
``mpmath`` at 50 digits). Sums (``reduce_sum``, ``dot_general``) are widened by the a-priori
bound ``|fl(sum) - sum| <= (k - 1) u sum |terms|`` (Higham, Accuracy and Stability of
Numerical Algorithms, 2nd ed., eq. (4.4)).

A primitive without a rule raises :class:`UnsupportedPrimitive` naming it (never a silently
wide result). A bound that comes out NaN becomes ``(-inf, inf)`` (an unproved statement, never a
proved one). :class:`Evaluation` records whether a discontinuity (``sign`` of an interval
that holds 0, a ``select_n`` whose predicate is undecided, a boolean turned into a number while
undecided) was met: the mean-value form of :mod:`._settle` is used only where none was.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field

import jax
import numpy as np
from jax.extend import core as jcore

__all__ = ["Interval", "Truth", "Evaluation", "UnsupportedPrimitive", "RULES", "Program", "evaluate", "LIBM_ULPS", "down", "up"]

LIBM_ULPS = 4
_U = np.finfo(np.float64).eps / 2  # unit roundoff
_TINY = np.finfo(np.float64).tiny * 4  # absolute slack for underflow in sums


class UnsupportedPrimitive(NotImplementedError):
    """A primitive of the traced program has no interval rule."""

    def __init__(self, name: str, detail: str = ""):
        self.name = name
        super().__init__(f"interval interpreter: primitive {name!r} has no interval rule{': ' + detail if detail else ''}")


def down(x, ulps: int = 1):
    """``x`` moved ``ulps`` ulps towards ``-inf`` (``-inf`` stays)."""
    x = np.asarray(x, dtype=np.float64)
    for _ in range(ulps):
        x = np.nextafter(x, -np.inf)
    return x


def up(x, ulps: int = 1):
    """``x`` moved ``ulps`` ulps towards ``+inf``."""
    x = np.asarray(x, dtype=np.float64)
    for _ in range(ulps):
        x = np.nextafter(x, np.inf)
    return x


@dataclass(frozen=True)
class Interval:
    """Elementwise intervals ``[lo, hi]`` (float64, or exact integers with ``lo == hi``)."""

    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def point(cls, x) -> Interval:
        x = np.asarray(x)
        return cls(x, x)

    @property
    def shape(self):
        return np.broadcast_shapes(np.shape(self.lo), np.shape(self.hi))

    @property
    def mid(self) -> np.ndarray:
        with np.errstate(invalid="ignore", over="ignore"):
            m = 0.5 * self.lo + 0.5 * self.hi
        return np.where(np.isfinite(m), m, np.where(np.isfinite(self.lo), self.lo, self.hi))

    @property
    def width(self) -> np.ndarray:
        return self.hi - self.lo

    def contains(self, x) -> np.ndarray:
        return (self.lo <= x) & (x <= self.hi)

    def subset_of(self, lo, hi) -> np.ndarray:
        return (self.lo >= lo) & (self.hi <= hi)

    def map(self, f) -> Interval:
        return Interval(f(self.lo), f(self.hi))


@dataclass(frozen=True)
class Truth:
    """A three-valued predicate: ``can_true`` / ``can_false`` for each element."""

    can_true: np.ndarray
    can_false: np.ndarray

    @property
    def shape(self):
        return np.shape(self.can_true)

    def map(self, f) -> Truth:
        return Truth(f(self.can_true), f(self.can_false))


@dataclass
class Evaluation:
    """What one interval evaluation met: ``discontinuous`` is True once a discontinuity may
    lie inside the boxes (per box, shape ``(B,)``)."""

    batch: int
    discontinuous: np.ndarray = field(default=None)

    def __post_init__(self):
        if self.discontinuous is None:
            self.discontinuous = np.zeros(self.batch, dtype=bool)

    def mark(self, where) -> None:
        w = np.asarray(where, dtype=bool)
        if w.ndim > 1:
            w = w.reshape(w.shape[0], -1).any(axis=1)
        self.discontinuous = self.discontinuous | np.broadcast_to(w, (self.batch,))


def _clean(lo, hi) -> Interval:
    bad = np.isnan(lo) | np.isnan(hi)
    if np.any(bad):
        lo = np.where(bad, -np.inf, lo)
        hi = np.where(bad, np.inf, hi)
    return Interval(lo, hi)


def _round(lo, hi, ulps=1) -> Interval:
    return _clean(down(lo, ulps), up(hi, ulps))


def _is_int(a: Interval) -> bool:
    return np.asarray(a.lo).dtype.kind in "iub"


# ------------------------------------------------------------------ arithmetic
def _add(ev, a, b):
    if _is_int(a) and _is_int(b):
        return Interval(a.lo + b.lo, a.hi + b.hi)
    with np.errstate(invalid="ignore", over="ignore"):
        return _round(a.lo + b.lo, a.hi + b.hi)


def _sub(ev, a, b):
    if _is_int(a) and _is_int(b):
        return Interval(a.lo - b.hi, a.hi - b.lo)
    with np.errstate(invalid="ignore", over="ignore"):
        return _round(a.lo - b.hi, a.hi - b.lo)


def _neg(ev, a):
    return Interval(-a.hi, -a.lo)


def _products(a, b):
    with np.errstate(invalid="ignore", over="ignore"):
        ps = [a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi]
    ps = [np.where(np.isnan(p), 0.0, p) for p in ps]  # 0 * inf: the finite factor of a set is 0
    return np.minimum(np.minimum(ps[0], ps[1]), np.minimum(ps[2], ps[3])), np.maximum(np.maximum(ps[0], ps[1]), np.maximum(ps[2], ps[3]))


def _mul(ev, a, b):
    if _is_int(a) and _is_int(b):
        lo, hi = _products(a, b)
        return Interval(lo.astype(np.asarray(a.lo).dtype), hi.astype(np.asarray(a.lo).dtype))
    lo, hi = _products(a, b)
    return _round(lo, hi)


def _div(ev, a, b):
    if _is_int(a) and _is_int(b):
        if np.any(a.lo != a.hi) or np.any(b.lo != b.hi):
            raise UnsupportedPrimitive("div", "integer division of non-point intervals")
        q = jax.lax.div(np.asarray(a.lo), np.asarray(b.lo))
        return Interval.point(np.asarray(q))
    has_zero = (b.lo <= 0) & (b.hi >= 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        qs = [a.lo / b.lo, a.lo / b.hi, a.hi / b.lo, a.hi / b.hi]
    lo = np.minimum(np.minimum(qs[0], qs[1]), np.minimum(qs[2], qs[3]))
    hi = np.maximum(np.maximum(qs[0], qs[1]), np.maximum(qs[2], qs[3]))
    lo = np.where(has_zero, -np.inf, lo)
    hi = np.where(has_zero, np.inf, hi)
    return _round(lo, hi)


def _integer_pow(ev, a, *, y):
    n = int(y)
    if n == 0:
        return Interval(np.ones_like(a.lo, dtype=float) + 0 * a.hi, np.ones_like(a.hi, dtype=float) + 0 * a.lo)
    if n < 0:
        return _div(ev, Interval.point(np.ones_like(a.lo, dtype=float)), _integer_pow(ev, a, y=-n))
    if n % 2 == 0:  # |x|^n on [m, M], m = min |x|
        m = np.where((a.lo <= 0) & (a.hi >= 0), 0.0, np.minimum(np.abs(a.lo), np.abs(a.hi)))
        M = np.maximum(np.abs(a.lo), np.abs(a.hi))
        lo, hi = m, M
        with np.errstate(over="ignore"):
            for _ in range(n - 1):
                lo, hi = np.maximum(down(lo * m), 0.0), up(hi * M)
        return _clean(lo, hi)
    r = a
    for _ in range(n - 1):
        r = _mul(ev, r, a)  # odd n: monotone; the product of intervals of one sign stays sharp
    return _odd_pow_sharp(a, r, n)


def _odd_pow_sharp(a, r, n):
    """x^n for odd n is monotone: [lo^n, hi^n], each computed by repeated rounded products."""
    def pw(x, direction):
        ax = np.abs(x)
        p = ax
        with np.errstate(over="ignore"):
            for _ in range(n - 1):
                p = up(p * ax) if direction else np.maximum(down(p * ax), 0.0)
        return p
    lo = np.where(a.lo >= 0, pw(a.lo, False), -pw(a.lo, True))
    hi = np.where(a.hi >= 0, pw(a.hi, True), -pw(a.hi, False))
    return _clean(np.maximum(lo, r.lo), np.minimum(hi, r.hi))


def _pow(ev, a, b):
    """``x ** y`` as ``lax.pow``: for ``x > 0`` monotone in each argument on each sign of
    ``log x``; a negative base is defined only for integer exponents (a point ``y``)."""
    y_point = np.all(b.lo == b.hi)
    if y_point and np.all(np.asarray(b.lo) == np.round(np.asarray(b.lo))) and np.all(np.abs(np.asarray(b.lo)) < 64) and np.size(b.lo) > 0:
        ys = np.unique(np.asarray(b.lo))
        if ys.size == 1:
            return _integer_pow(ev, a, y=int(ys[0]))
    neg = a.lo < 0
    lo_b = np.maximum(a.lo, 0.0)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        cands = [lo_b ** b.lo, lo_b ** b.hi, a.hi ** b.lo, a.hi ** b.hi]
        # at x = 0, 0 ** y is 0 (y > 0), 1 (y = 0), inf (y < 0): the candidates include them
        cands = [np.where(np.isnan(c), np.inf, c) for c in cands]
    lo = np.minimum(np.minimum(cands[0], cands[1]), np.minimum(cands[2], cands[3]))
    hi = np.maximum(np.maximum(cands[0], cands[1]), np.maximum(cands[2], cands[3]))
    # y spanning 0 with x spanning 1: extremes at the corners still (x^y monotone in y for fixed x)
    lo = np.maximum(down(lo, LIBM_ULPS), 0.0)
    hi = up(hi, LIBM_ULPS)
    if np.any(neg):
        lo = np.where(neg, -np.inf, lo)
        hi = np.where(neg, np.inf, hi)
    return _clean(lo, hi)


def _monotone(f, ulps=LIBM_ULPS, domain_lo=-np.inf, increasing=True, floor=None, ceil=None):
    def rule(ev, a):
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            if increasing:
                lo, hi = f(a.lo), f(a.hi)
            else:
                lo, hi = f(a.hi), f(a.lo)
        lo, hi = down(lo, ulps), up(hi, ulps)
        if floor is not None:
            lo = np.maximum(lo, floor)
        if ceil is not None:
            hi = np.minimum(hi, ceil)
        bad = a.lo < domain_lo
        return _clean(np.where(bad, -np.inf, lo), np.where(bad, np.inf, hi))
    return rule


def _sqrt(ev, a):
    with np.errstate(invalid="ignore"):
        lo, hi = np.sqrt(np.maximum(a.lo, 0.0)), np.sqrt(a.hi)
    lo = np.maximum(down(lo), 0.0)
    bad = a.lo < 0
    return _clean(np.where(bad, -np.inf, lo), np.where(bad, np.inf, up(hi)))


def _log(ev, a):
    with np.errstate(divide="ignore", invalid="ignore"):
        lo, hi = np.log(a.lo), np.log(a.hi)
    bad = a.lo < 0
    return _clean(np.where(bad, -np.inf, down(lo, LIBM_ULPS)), np.where(bad, np.inf, up(hi, LIBM_ULPS)))


def _abs(ev, a):
    if _is_int(a):
        return Interval(np.where((a.lo <= 0) & (a.hi >= 0), 0, np.minimum(abs(a.lo), abs(a.hi))), np.maximum(abs(a.lo), abs(a.hi)))
    lo = np.where((a.lo <= 0) & (a.hi >= 0), 0.0, np.minimum(np.abs(a.lo), np.abs(a.hi)))
    return Interval(lo, np.maximum(np.abs(a.lo), np.abs(a.hi)))


def _sign(ev, a):
    ev.mark((a.lo <= 0) & (a.hi >= 0) & (a.lo < a.hi))
    return Interval(np.sign(a.lo), np.sign(a.hi))


_TWO_PI = 2 * np.pi


def _sin_like(f, peak_phase):
    """``sin``/``cos`` on an interval: the endpoint values, and ``±1`` where the interval
    may hold a peak ``peak_phase + 2 pi k`` (max) or ``peak_phase + pi + 2 pi k`` (min). The
    test "may hold" uses the interval widened by ``1e-9 |x| + 1e-12`` so that the rounding of
    ``pi`` and of the division can only add peaks, never miss one."""
    def holds(lo, hi, phase):
        slack = 1e-9 * np.maximum(np.abs(lo), np.abs(hi)) + 1e-12
        k_lo = np.ceil((lo - slack - phase) / _TWO_PI)
        return k_lo * _TWO_PI + phase <= hi + slack + 1e-12 * np.abs(k_lo) * _TWO_PI

    def rule(ev, a):
        with np.errstate(invalid="ignore"):
            v1, v2 = f(a.lo), f(a.hi)
        lo = down(np.minimum(v1, v2), LIBM_ULPS)
        hi = up(np.maximum(v1, v2), LIBM_ULPS)
        wide = ~((a.hi - a.lo) < np.pi) | ~np.isfinite(a.lo) | ~np.isfinite(a.hi) | (np.maximum(np.abs(a.lo), np.abs(a.hi)) > 1e12)
        has_max = wide | holds(a.lo, a.hi, peak_phase)
        has_min = wide | holds(a.lo, a.hi, peak_phase + np.pi)
        lo = np.where(has_min, -1.0, np.maximum(lo, -1.0))
        hi = np.where(has_max, 1.0, np.minimum(hi, 1.0))
        return Interval(lo, hi)
    return rule


def _max(ev, a, b):
    return Interval(np.maximum(a.lo, b.lo), np.maximum(a.hi, b.hi))


def _min(ev, a, b):
    return Interval(np.minimum(a.lo, b.lo), np.minimum(a.hi, b.hi))


def _clamp(ev, lo, x, hi):
    return _min(ev, _max(ev, x, lo), hi)


# ------------------------------------------------------------------ comparisons and selects
def _cmp(kind):
    def rule(ev, a, b):
        if kind == "lt":
            t, f = a.hi < b.lo, a.lo >= b.hi
        elif kind == "le":
            t, f = a.hi <= b.lo, a.lo > b.hi
        elif kind == "gt":
            t, f = a.lo > b.hi, a.hi <= b.lo
        elif kind == "ge":
            t, f = a.lo >= b.hi, a.hi < b.lo
        elif kind == "eq":
            t, f = (a.lo == a.hi) & (b.lo == b.hi) & (a.lo == b.lo), (a.hi < b.lo) | (a.lo > b.hi)
        else:  # ne
            t, f = (a.hi < b.lo) | (a.lo > b.hi), (a.lo == a.hi) & (b.lo == b.hi) & (a.lo == b.lo)
        return Truth(~f, ~t)
    return rule


def _as_truth(x) -> Truth:
    if isinstance(x, Truth):
        return x
    return Truth(x.hi != 0, x.lo == 0)


def _and(ev, a, b):
    if isinstance(a, Interval) and _is_int(a) and np.asarray(a.lo).dtype.kind != "b":
        if np.any(a.lo != a.hi) or np.any(b.lo != b.hi):
            raise UnsupportedPrimitive("and", "bitwise and of non-point integers")
        return Interval.point(np.asarray(a.lo) & np.asarray(b.lo))
    a, b = _as_truth(a), _as_truth(b)
    return Truth(a.can_true & b.can_true, a.can_false | b.can_false)


def _or(ev, a, b):
    if isinstance(a, Interval) and _is_int(a) and np.asarray(a.lo).dtype.kind != "b":
        if np.any(a.lo != a.hi) or np.any(b.lo != b.hi):
            raise UnsupportedPrimitive("or", "bitwise or of non-point integers")
        return Interval.point(np.asarray(a.lo) | np.asarray(b.lo))
    a, b = _as_truth(a), _as_truth(b)
    return Truth(a.can_true | b.can_true, a.can_false & b.can_false)


def _not(ev, a):
    if isinstance(a, Interval) and np.asarray(a.lo).dtype.kind != "b":
        raise UnsupportedPrimitive("not", "bitwise not of integers")
    a = _as_truth(a)
    return Truth(a.can_false, a.can_true)


def _hull(vals):
    lo, hi = vals[0].lo, vals[0].hi
    for v in vals[1:]:
        lo, hi = np.minimum(lo, v.lo), np.maximum(hi, v.hi)
    return Interval(lo, hi)


def _select_n(ev, pred, *cases):
    if isinstance(pred, Truth) or np.asarray(pred.lo).dtype.kind == "b":
        p = _as_truth(pred)
        only_false = ~p.can_true
        only_true = ~p.can_false
        c0, c1 = cases
        if isinstance(c0, Truth):
            return Truth(np.where(only_false, c0.can_true, np.where(only_true, c1.can_true, c0.can_true | c1.can_true)),
                         np.where(only_false, c0.can_false, np.where(only_true, c1.can_false, c0.can_false | c1.can_false)))
        ev.mark(p.can_true & p.can_false)
        lo = np.where(only_false, c0.lo, np.where(only_true, c1.lo, np.minimum(c0.lo, c1.lo)))
        hi = np.where(only_false, c0.hi, np.where(only_true, c1.hi, np.maximum(c0.hi, c1.hi)))
        return Interval(lo, hi)
    k_lo, k_hi = np.asarray(pred.lo), np.asarray(pred.hi)
    ev.mark(k_lo != k_hi)
    lo = np.full(np.broadcast_shapes(cases[0].shape, k_lo.shape), np.inf)
    hi = np.full_like(lo, -np.inf)
    for i, c in enumerate(cases):
        inside = (k_lo <= i) & (i <= k_hi)
        lo = np.where(inside, np.minimum(lo, c.lo), lo)
        hi = np.where(inside, np.maximum(hi, c.hi), hi)
    return Interval(lo, hi)


def _convert(ev, a, *, new_dtype, **_):
    dt = np.dtype(new_dtype)
    if isinstance(a, Truth):
        if dt.kind == "b":
            return a
        ev.mark(a.can_true & a.can_false)
        return Interval(np.where(a.can_false, 0, 1).astype(dt), np.where(a.can_true, 1, 0).astype(dt))
    if dt.kind == "f":
        if _is_int(a):
            return Interval(np.asarray(a.lo).astype(dt), np.asarray(a.hi).astype(dt))
        if dt != np.float64:
            raise UnsupportedPrimitive("convert_element_type", f"to {dt} (the interpreter is float64 only)")
        return a
    if dt.kind == "b":
        return Truth(np.asarray(a.hi != 0) | np.asarray(a.lo != 0), np.asarray((a.lo <= 0) & (a.hi >= 0)))
    if _is_int(a):
        return Interval(np.asarray(a.lo).astype(dt), np.asarray(a.hi).astype(dt))
    # float -> int truncates towards zero
    ev.mark(np.trunc(a.lo) != np.trunc(a.hi))
    return Interval(np.trunc(a.lo).astype(dt), np.trunc(a.hi).astype(dt))


# ------------------------------------------------------------------ structure (leading batch axis)
def _struct(fn):
    """A rule that applies the same array operation to every component of a value."""
    def rule(ev, *xs, **p):
        x = xs[0]
        if isinstance(x, Truth):
            return Truth(fn(x.can_true, **p), fn(x.can_false, **p))
        return Interval(fn(np.asarray(x.lo), **p), fn(np.asarray(x.hi), **p))
    return rule


def _full(ev, x):
    """``x`` with its batch axis materialised (constants are read with batch 1)."""
    B = ev.batch
    if isinstance(x, Truth):
        return Truth(np.broadcast_to(x.can_true, (B,) + x.can_true.shape[1:]), np.broadcast_to(x.can_false, (B,) + x.can_false.shape[1:]))
    lo, hi = np.asarray(x.lo), np.asarray(x.hi)
    shp = (B,) + np.broadcast_shapes(lo.shape, hi.shape)[1:]
    return Interval(np.broadcast_to(lo, shp), np.broadcast_to(hi, shp))


def _broadcast_in_dim(ev, x, *, shape, broadcast_dimensions, **_):
    x = _full(ev, x)
    def f(a):
        expanded = [1] * len(shape)
        for i, d in enumerate(broadcast_dimensions):
            expanded[d] = a.shape[1 + i]
        return np.broadcast_to(a.reshape((a.shape[0],) + tuple(expanded)), (a.shape[0],) + tuple(shape))
    return _struct(f)(ev, x)


def _reshape(ev, x, *, new_sizes, dimensions=None, **_):
    if dimensions not in (None, ()):
        raise UnsupportedPrimitive("reshape", "with dimensions")
    x = _full(ev, x)
    return _struct(lambda a: a.reshape((a.shape[0],) + tuple(new_sizes)))(ev, x)


def _squeeze(ev, x, *, dimensions):
    x = _full(ev, x)
    return _struct(lambda a: np.squeeze(a, axis=tuple(d + 1 for d in dimensions)))(ev, x)


def _expand_dims(ev, x, *, dimensions):
    x = _full(ev, x)
    return _struct(lambda a: np.expand_dims(a, tuple(d + 1 for d in dimensions)))(ev, x)


def _slice(ev, x, *, start_indices, limit_indices, strides):
    x = _full(ev, x)
    st = strides or (1,) * len(start_indices)
    sl = (slice(None),) + tuple(slice(s, e, k) for s, e, k in zip(start_indices, limit_indices, st))
    return _struct(lambda a: a[sl])(ev, x)


def _transpose(ev, x, *, permutation):
    x = _full(ev, x)
    return _struct(lambda a: a.transpose((0,) + tuple(p + 1 for p in permutation)))(ev, x)


def _rev(ev, x, *, dimensions):
    x = _full(ev, x)
    return _struct(lambda a: np.flip(a, axis=tuple(d + 1 for d in dimensions)))(ev, x)


def _join(kind):
    def rule(ev, *xs, **p):
        xs = [_full(ev, x) for x in xs]
        if kind == "concatenate":
            f = lambda arrs: np.concatenate(arrs, axis=p["dimension"] + 1)  # noqa: E731
        else:
            f = lambda arrs: np.stack(arrs, axis=p["axis"] + 1)  # noqa: E731
        if isinstance(xs[0], Truth):
            return Truth(f([x.can_true for x in xs]), f([x.can_false for x in xs]))
        dt = np.result_type(*[np.asarray(x.lo).dtype for x in xs])
        return Interval(f([np.asarray(x.lo, dtype=dt) for x in xs]), f([np.asarray(x.hi, dtype=dt) for x in xs]))
    return rule


def _split(ev, x, *, sizes, axis):
    x = _full(ev, x)
    cuts = np.cumsum(sizes)[:-1]
    los = np.split(np.asarray(x.lo), cuts, axis=axis + 1)
    his = np.split(np.asarray(x.hi), cuts, axis=axis + 1)
    return [Interval(a, b) for a, b in zip(los, his)]


def _iota(ev, *, dtype, shape, dimension, **_):
    v = np.broadcast_to(np.arange(shape[dimension]).reshape([-1 if i == dimension else 1 for i in range(len(shape))]), shape)
    v = v.astype(np.dtype(dtype))[None]
    return Interval(v, v)


def _pad(ev, x, pv, *, padding_config):
    x = _full(ev, x)
    if any(interior for _, _, interior in padding_config) or any(lo < 0 or hi < 0 for lo, hi, _ in padding_config):
        raise UnsupportedPrimitive("pad", "interior or negative padding")
    widths = [(0, 0)] + [(lo, hi) for lo, hi, _ in padding_config]
    pl, ph = float(np.asarray(pv.lo).reshape(-1)[0]), float(np.asarray(pv.hi).reshape(-1)[0])
    return Interval(np.pad(np.asarray(x.lo), widths, constant_values=pl), np.pad(np.asarray(x.hi), widths, constant_values=ph))


def _static_index(v: Interval, name: str) -> int:
    lo, hi = np.asarray(v.lo).reshape(-1), np.asarray(v.hi).reshape(-1)
    if lo.size == 0 or np.any(lo != lo[0]) or np.any(hi != lo[0]):
        raise UnsupportedPrimitive(name, "index that is not one known integer")
    return int(lo[0])


def _dynamic_slice(ev, x, *idx, slice_sizes):
    x = _full(ev, x)
    shape = x.shape[1:]
    starts = [min(max(_static_index(i, "dynamic_slice"), 0), n - s) for i, n, s in zip(idx, shape, slice_sizes)]
    sl = (slice(None),) + tuple(slice(s, s + n) for s, n in zip(starts, slice_sizes))
    return _struct(lambda a: a[sl])(ev, x)


def _dynamic_update_slice(ev, x, upd, *idx):
    x, upd = _full(ev, x), _full(ev, upd)
    shape = x.shape[1:]
    starts = [min(max(_static_index(i, "dynamic_update_slice"), 0), n - s) for i, n, s in zip(idx, shape, upd.shape[1:])]
    sl = (slice(None),) + tuple(slice(s, s + n) for s, n in zip(starts, upd.shape[1:]))
    lo, hi = np.array(x.lo, dtype=float), np.array(x.hi, dtype=float)
    lo[sl], hi[sl] = upd.lo, upd.hi
    return Interval(lo, hi)


# ------------------------------------------------------------------ sums and contractions
def _sum_axis(lo, hi, axis):
    """Enclosure of the exact sums of ``[lo, hi]`` along ``axis`` (float64)."""
    k = lo.shape[axis]
    with np.errstate(invalid="ignore", over="ignore"):
        slo, shi = np.sum(lo, axis=axis), np.sum(hi, axis=axis)
        g = (k * _U) * (1 + 2 * k * _U)
        elo = g * np.sum(np.abs(lo), axis=axis) + _TINY
        ehi = g * np.sum(np.abs(hi), axis=axis) + _TINY
    return _round(down(slo - elo), up(shi + ehi))


def _reduce_sum(ev, x, *, axes, **_):
    x = _full(ev, x)
    lo, hi = np.asarray(x.lo), np.asarray(x.hi)
    if _is_int(x):
        return Interval(lo.sum(axis=tuple(a + 1 for a in axes)), hi.sum(axis=tuple(a + 1 for a in axes)))
    for a in sorted(axes, reverse=True):
        r = _sum_axis(lo, hi, a + 1)
        lo, hi = r.lo, r.hi
    return Interval(lo, hi)


def _reduce_ext(kind):
    def rule(ev, x, *, axes, **_):
        x = _full(ev, x)
        ax = tuple(a + 1 for a in axes)
        f = np.max if kind == "max" else np.min
        if isinstance(x, Truth):
            raise UnsupportedPrimitive(f"reduce_{kind}", "on booleans")
        return Interval(f(x.lo, axis=ax), f(x.hi, axis=ax))
    return rule


def _reduce_logic(kind):
    def rule(ev, x, *, axes, **_):
        x = _as_truth(_full(ev, x))
        ax = tuple(a + 1 for a in axes)
        if kind == "and":
            return Truth(np.all(x.can_true, axis=ax), np.any(x.can_false, axis=ax))
        return Truth(np.any(x.can_true, axis=ax), np.all(x.can_false, axis=ax))
    return rule


def _reduce_prod(ev, x, *, axes, **_):
    x = _full(ev, x)
    if len(axes) != 1:
        raise UnsupportedPrimitive("reduce_prod", "over several axes")
    a = axes[0] + 1
    n = x.shape[a]
    acc = Interval(np.take(x.lo, 0, axis=a), np.take(x.hi, 0, axis=a))
    for i in range(1, n):
        acc = _mul(ev, acc, Interval(np.take(x.lo, i, axis=a), np.take(x.hi, i, axis=a)))
    return acc


def _dot_general(ev, a, b, *, dimension_numbers, **_):
    a, b = _full(ev, a), _full(ev, b)
    (ca, cb), (ba, bb) = dimension_numbers
    nda, ndb = len(a.shape) - 1, len(b.shape) - 1
    fa = [d for d in range(nda) if d not in ca and d not in ba]
    fb = [d for d in range(ndb) if d not in cb and d not in bb]
    pa = [0] + [d + 1 for d in ba] + [d + 1 for d in fa] + [d + 1 for d in ca]
    pb = [0] + [d + 1 for d in bb] + [d + 1 for d in fb] + [d + 1 for d in cb]
    alo, ahi = np.asarray(a.lo, dtype=float).transpose(pa), np.asarray(a.hi, dtype=float).transpose(pa)
    blo, bhi = np.asarray(b.lo, dtype=float).transpose(pb), np.asarray(b.hi, dtype=float).transpose(pb)
    B = alo.shape[0]
    nb = len(ba)
    bshape = alo.shape[1 : 1 + nb]
    fsa, fsb = alo.shape[1 + nb : 1 + nb + len(fa)], blo.shape[1 + nb : 1 + nb + len(fb)]
    k = int(np.prod(alo.shape[1 + nb + len(fa) :], dtype=int))
    na, nbf = int(np.prod(fsa, dtype=int)), int(np.prod(fsb, dtype=int))
    nbt = int(np.prod(bshape, dtype=int))
    A = Interval(alo.reshape(B, nbt, na, 1, k), ahi.reshape(B, nbt, na, 1, k))
    Bm = Interval(blo.reshape(B, nbt, 1, nbf, k), bhi.reshape(B, nbt, 1, nbf, k))
    plo, phi = _products(A, Bm)
    if k == 0:
        s = Interval(np.zeros(plo.shape[:-1]), np.zeros(plo.shape[:-1]))
    else:
        s = _sum_axis(down(plo), up(phi), -1)  # each product is within one rounding: widened first
    out = (B,) + tuple(bshape) + tuple(fsa) + tuple(fsb)
    return Interval(s.lo.reshape(out), s.hi.reshape(out))


# ------------------------------------------------------------------ linear algebra
def _cholesky(ev, a, **_):
    """Interval Cholesky (Alefeld & Mayer, Linear Algebra Appl. 224 (1995) 41-70): every
    operation of the algorithm on intervals; encloses the factor of every symmetric positive
    definite matrix in the box (read from the lower triangle, as ``lax.linalg.cholesky``). A
    pivot whose interval is not positive gives an entire (unproved) result."""
    a = _full(ev, a)
    n = a.shape[-1]
    L = [[None] * n for _ in range(n)]
    at = lambda i, j: Interval(np.asarray(a.lo)[..., i, j], np.asarray(a.hi)[..., i, j])  # noqa: E731
    for j in range(n):
        s = at(j, j)
        for k in range(j):
            s = _sub(ev, s, _integer_pow(ev, L[j][k], y=2))
        bad = s.lo <= 0
        d = _sqrt(ev, Interval(np.where(bad, np.nan, s.lo), s.hi))
        d = _clean(np.where(bad, -np.inf, d.lo), np.where(bad, np.inf, d.hi))
        L[j][j] = d
        for i in range(j + 1, n):
            s = at(i, j)
            for k in range(j):
                s = _sub(ev, s, _mul(ev, L[i][k], L[j][k]))
            L[i][j] = _div(ev, s, d)
    zero = Interval(np.zeros_like(np.asarray(a.lo)[..., 0, 0]), np.zeros_like(np.asarray(a.lo)[..., 0, 0]))
    lo = np.stack([np.stack([(L[i][j] if j <= i else zero).lo for j in range(n)], -1) for i in range(n)], -2)
    hi = np.stack([np.stack([(L[i][j] if j <= i else zero).hi for j in range(n)], -1) for i in range(n)], -2)
    return Interval(lo, hi)


def _triangular_solve(ev, a, b, *, left_side, lower, transpose_a, conjugate_a, unit_diagonal):
    """Interval substitution for ``op(A) X = B`` (left) or ``X op(A) = B`` (right):
    encloses the solution for every matrix and right-hand side in the boxes."""
    a, b = _full(ev, a), _full(ev, b)
    alo, ahi = np.asarray(a.lo), np.asarray(a.hi)
    if transpose_a:
        alo, ahi = np.swapaxes(alo, -1, -2), np.swapaxes(ahi, -1, -2)
        lower = not lower
    blo, bhi = np.asarray(b.lo), np.asarray(b.hi)
    if not left_side:  # X A = B  <=>  A^T X^T = B^T
        alo, ahi = np.swapaxes(alo, -1, -2), np.swapaxes(ahi, -1, -2)
        lower = not lower
        blo, bhi = np.swapaxes(blo, -1, -2), np.swapaxes(bhi, -1, -2)
    n = alo.shape[-1]
    A = lambda i, j: Interval(alo[..., i, j], ahi[..., i, j])  # noqa: E731
    X = [None] * n
    order = range(n) if lower else range(n - 1, -1, -1)
    for i in order:
        s = Interval(blo[..., i, :], bhi[..., i, :])
        others = range(i) if lower else range(i + 1, n)
        for j in others:
            aij = A(i, j)
            s = _sub(ev, s, _mul(ev, Interval(aij.lo[..., None], aij.hi[..., None]), X[j]))
        if not unit_diagonal:
            d = A(i, i)
            s = _div(ev, s, Interval(d.lo[..., None], d.hi[..., None]))
        X[i] = s
    lo, hi = np.stack([x.lo for x in X], -2), np.stack([x.hi for x in X], -2)
    if not left_side:
        lo, hi = np.swapaxes(lo, -1, -2), np.swapaxes(hi, -1, -2)
    return Interval(lo, hi)


# ------------------------------------------------------------------ calls and control flow
def _sub_jaxpr(p):
    for key in ("jaxpr", "call_jaxpr", "fun_jaxpr"):
        if p.get(key) is not None:
            return p[key]
    return None


def _call(ev, *ins, **p):
    sub = _sub_jaxpr(p)
    if sub is None:
        raise UnsupportedPrimitive("call", "without a jaxpr")
    return _run(ev, sub, list(ins))


def _scan(ev, *ins, jaxpr, num_consts, num_carry, length, reverse, **_):
    consts, carry, xs = list(ins[:num_consts]), list(ins[num_consts : num_consts + num_carry]), [_full(ev, x) for x in ins[num_consts + num_carry :]]
    ys_all = []
    for it in range(int(length)):
        i = int(length) - 1 - it if reverse else it
        x_i = [x.map(lambda a, i=i: a[:, i]) for x in xs]
        outs = _run(ev, jaxpr, consts + carry + x_i)
        carry, ys = list(outs[:num_carry]), outs[num_carry:]
        ys_all.append([_full(ev, y) for y in ys])
    if reverse:
        ys_all = ys_all[::-1]
    stacked = []
    for j in range(len(jaxpr.jaxpr.outvars) - num_carry):
        parts = [ys[j] for ys in ys_all]
        if isinstance(parts[0], Truth):
            stacked.append(Truth(np.stack([q.can_true for q in parts], 1), np.stack([q.can_false for q in parts], 1)))
        else:
            stacked.append(Interval(np.stack([q.lo for q in parts], 1), np.stack([q.hi for q in parts], 1)))
    return carry + stacked


_WHILE_LIMIT = 100_000


def _while(ev, *ins, cond_jaxpr, body_jaxpr, cond_nconsts, body_nconsts):
    cc, bc, state = list(ins[:cond_nconsts]), list(ins[cond_nconsts : cond_nconsts + body_nconsts]), list(ins[cond_nconsts + body_nconsts :])
    for _ in range(_WHILE_LIMIT):
        (pred,) = _run(ev, cond_jaxpr, cc + state)
        p = _as_truth(pred)
        if np.all(~p.can_true):
            return state
        if np.any(p.can_true & p.can_false):
            raise UnsupportedPrimitive("while", "a loop whose trip count depends on an interval (undecided condition)")
        state = list(_run(ev, body_jaxpr, bc + state))
    raise UnsupportedPrimitive("while", f"more than {_WHILE_LIMIT} iterations")


def _cond(ev, index, *ops, branches, **_):
    results = [_run(ev, br, list(ops)) for br in branches]
    return [_select_n(ev, index, *[r[j] for r in results]) for j in range(len(results[0]))]


def _identity(ev, *xs, **_):
    return list(xs) if len(xs) > 1 else xs[0]


def _custom(ev, *ins, **p):
    sub = p.get("call_jaxpr") or p.get("fun_jaxpr") or p.get("jaxpr")
    if sub is None:
        raise UnsupportedPrimitive("custom call", "without a jaxpr")
    return _run(ev, sub, list(ins))


def _is_finite(ev, a):
    fin = np.isfinite(a.lo) & np.isfinite(a.hi)
    return Truth(np.ones_like(fin), ~fin)


RULES: dict[str, Callable] = {
    "add": _add, "add_any": _add, "sub": _sub, "mul": _mul, "div": _div, "neg": _neg,
    "integer_pow": _integer_pow, "pow": _pow, "sqrt": _sqrt,
    "exp": _monotone(np.exp, floor=0.0), "log": _log,
    "tanh": _monotone(np.tanh, floor=-1.0, ceil=1.0),
    "sin": _sin_like(np.sin, np.pi / 2), "cos": _sin_like(np.cos, 0.0),
    "abs": _abs, "sign": _sign, "max": _max, "min": _min, "clamp": _clamp,
    "lt": _cmp("lt"), "le": _cmp("le"), "gt": _cmp("gt"), "ge": _cmp("ge"), "eq": _cmp("eq"), "ne": _cmp("ne"),
    "and": _and, "or": _or, "not": _not, "select_n": _select_n, "is_finite": _is_finite,
    "convert_element_type": _convert,
    "broadcast_in_dim": _broadcast_in_dim, "reshape": _reshape, "squeeze": _squeeze, "expand_dims": _expand_dims,
    "slice": _slice, "transpose": _transpose, "rev": _rev, "concatenate": _join("concatenate"), "stack": _join("stack"),
    "split": _split, "iota": _iota, "pad": _pad, "dynamic_slice": _dynamic_slice, "dynamic_update_slice": _dynamic_update_slice,
    "reduce_sum": _reduce_sum, "reduce_max": _reduce_ext("max"), "reduce_min": _reduce_ext("min"),
    "reduce_and": _reduce_logic("and"), "reduce_or": _reduce_logic("or"), "reduce_prod": _reduce_prod,
    "dot_general": _dot_general, "cholesky": _cholesky, "triangular_solve": _triangular_solve,
    "jit": _call, "pjit": _call, "closed_call": _call, "core_call": _call, "remat": _call, "checkpoint": _call,
    "custom_jvp_call": _custom, "custom_vjp_call": _custom, "custom_vjp_call_jaxpr": _custom,
    "scan": _scan, "while": _while, "cond": _cond,
    "copy": _identity, "copy_p": _identity, "optimization_barrier": _identity, "stop_gradient": _identity,
}
_MULTI_OUT = {"split", "scan", "while", "cond", "jit", "pjit", "closed_call", "core_call", "remat", "checkpoint",
              "custom_jvp_call", "custom_vjp_call", "custom_vjp_call_jaxpr", "optimization_barrier"}


def _literal(val, batch_first=True) -> Interval | Truth:
    a = np.asarray(val)
    if a.dtype == np.bool_:
        return Truth(a[None], ~a[None])
    if a.dtype.kind == "f" and a.dtype != np.float64:
        raise UnsupportedPrimitive("literal", f"dtype {a.dtype} (the interpreter is float64 only)")
    return Interval(a[None], a[None])


_ELEMENTWISE = {"add", "add_any", "sub", "mul", "div", "pow", "max", "min", "clamp", "lt", "le", "gt", "ge", "eq", "ne",
                "and", "or", "select_n"}


def _align(ins: list, ranks: list[int]) -> list:
    """Operands of an elementwise equation with a rank-0 operand among higher-rank ones:
    the batch axis stays first, the scalar's element axes are inserted after it."""
    top = max(ranks)
    out = []
    for x, r in zip(ins, ranks):
        if r == top:
            out.append(x)
            continue
        expand = lambda a, r=r: np.asarray(a).reshape(np.shape(a)[:1] + (1,) * (top - r) + np.shape(a)[1:])  # noqa: E731
        out.append(x.map(expand))
    return out


def _accepts(rule) -> frozenset | None:
    """The keyword parameters ``rule`` takes (None: all, it has ``**``)."""
    sig = inspect.signature(rule)
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in sig.parameters.values()):
        return None
    return frozenset(sig.parameters)


_ACCEPTS = {name: _accepts(rule) for name, rule in RULES.items()}  # constant table, built once from RULES


def _params_for(name: str, params: dict) -> dict:
    keys = _ACCEPTS[name]
    return params if keys is None else {k: v for k, v in params.items() if k in keys}


_CALLS = {"jit", "pjit", "closed_call", "core_call", "remat", "checkpoint", "custom_jvp_call", "custom_vjp_call", "custom_vjp_call_jaxpr"}
_UNROLL_LIMIT = 4096


class _Sym:
    """A value of the program that depends on the arguments: slot ``k`` of the runtime environment."""

    __slots__ = ("k",)

    def __init__(self, k: int):
        self.k = k


class Program:
    """A jaxpr flattened for interval evaluation: calls inlined, scans (and ``while``
    loops whose condition is known) unrolled, and every equation that depends on constants
    only evaluated once, on intervals (so that folding is as sound as the rest). ``ops`` is
    the list of the remaining equations ``(name, rule, inputs, outputs, params)``."""

    def __init__(self, closed):
        self.ops: list = []
        self.n_slots = 0
        self.const_discontinuous = False
        jaxpr = closed.jaxpr if isinstance(closed, jcore.ClosedJaxpr) else closed
        self.n_args = len(jaxpr.invars)
        args = [self._new() for _ in jaxpr.invars]
        self.arg_slots = [a.k for a in args]
        self.outs = self._flatten(closed, args)

    def _new(self) -> _Sym:
        self.n_slots += 1
        return _Sym(self.n_slots - 1)

    def _fold(self, name, ins, params):
        ev = Evaluation(1)
        out = RULES[name](ev, *ins, **_params_for(name, params))
        if bool(np.any(ev.discontinuous)):
            self.const_discontinuous = True
        return out

    def _flatten(self, closed, args: list) -> list:
        jaxpr = closed.jaxpr if isinstance(closed, jcore.ClosedJaxpr) else closed
        consts = closed.consts if isinstance(closed, jcore.ClosedJaxpr) else []
        env: dict = {}

        def read(v):
            if isinstance(v, jcore.Literal):
                return _literal(v.val)
            return env[v]

        for v, c in zip(jaxpr.constvars, consts):
            env[v] = _literal(np.asarray(c))
        for v, a in zip(jaxpr.invars, args):
            env[v] = a
        for eqn in jaxpr.eqns:
            name = eqn.primitive.name
            ins = [read(v) for v in eqn.invars]
            p = eqn.params
            if name in _CALLS:
                sub = p.get("call_jaxpr") or p.get("fun_jaxpr") or p.get("jaxpr")
                if sub is None:
                    raise UnsupportedPrimitive(name, "without a jaxpr")
                outs = self._flatten(sub, ins)
            elif name == "scan" and int(p["length"]) <= _UNROLL_LIMIT:
                outs = self._scan(ins, p)
            elif name == "cond" and not isinstance(ins[0], _Sym) and np.all(ins[0].lo == ins[0].hi) and np.unique(np.asarray(ins[0].lo)).size == 1:
                outs = self._flatten(p["branches"][int(np.asarray(ins[0].lo).reshape(-1)[0])], ins[1:])
            elif name == "while":
                outs = self._while(ins, p)
            elif name == "select_n" and self._decided(ins[0], len(ins) - 1) is not None:
                outs = [ins[1 + self._decided(ins[0], len(ins) - 1)]]
            else:
                if name not in RULES:
                    raise UnsupportedPrimitive(name)
                if name in _ELEMENTWISE and len(ins) > 1:
                    ranks = [getattr(v.aval, "ndim", 0) for v in eqn.invars]
                    if len(set(ranks)) > 1:
                        params = dict(p)
                        params["__ranks__"] = tuple(ranks)
                        p = params
                if any(isinstance(x, _Sym) for x in ins):
                    multi = name in _MULTI_OUT or eqn.primitive.multiple_results
                    outs = [self._new() for _ in eqn.outvars]
                    self.ops.append((name, RULES[name], ins, [o.k for o in outs], multi, _params_for(name, {k: v for k, v in p.items() if k != "__ranks__"}), p.get("__ranks__")))
                else:
                    if p.get("__ranks__") is not None:
                        ins = _align(ins, list(p["__ranks__"]))
                    out = self._fold(name, ins, {k: v for k, v in p.items() if k != "__ranks__"})
                    outs = list(out) if (name in _MULTI_OUT or eqn.primitive.multiple_results) else [out]
            for v, o in zip(eqn.outvars, outs):
                if not isinstance(v, jcore.DropVar):
                    env[v] = o
        return [read(v) for v in jaxpr.outvars]

    @staticmethod
    def _decided(pred, n_cases: int) -> int | None:
        """The case a known predicate picks for every element, or None."""
        if isinstance(pred, _Sym):
            return None
        if isinstance(pred, Truth) or np.asarray(pred.lo).dtype.kind == "b":
            t = _as_truth(pred)
            if np.all(t.can_true & ~t.can_false):
                return 1
            if np.all(t.can_false & ~t.can_true):
                return 0
            return None
        lo, hi = np.asarray(pred.lo), np.asarray(pred.hi)
        if lo.size and np.all(lo == hi) and np.unique(lo).size == 1 and 0 <= int(lo.reshape(-1)[0]) < n_cases:
            return int(lo.reshape(-1)[0])
        return None

    def _take(self, x, i: int):
        if isinstance(x, _Sym):
            out = self._new()
            self.ops.append(("take", _take_rule, [x], [out.k], False, {"index": i}, None))
            return out
        return x.map(lambda a: np.asarray(a)[:, i])

    def _stack(self, parts: list):
        if all(not isinstance(q, _Sym) for q in parts):
            if isinstance(parts[0], Truth):
                return Truth(np.stack([np.broadcast_to(q.can_true, parts[0].can_true.shape) for q in parts], 1), np.stack([q.can_false for q in parts], 1))
            return Interval(np.stack([q.lo for q in parts], 1), np.stack([q.hi for q in parts], 1))
        out = self._new()
        self.ops.append(("stack_batch", _stack_rule, parts, [out.k], False, {}, None))
        return out

    def _scan(self, ins, p):
        nc, nk, length = p["num_consts"], p["num_carry"], int(p["length"])
        consts, carry, xs = list(ins[:nc]), list(ins[nc : nc + nk]), list(ins[nc + nk :])
        ys_all = []
        for it in range(length):
            i = length - 1 - it if p["reverse"] else it
            outs = self._flatten(p["jaxpr"], consts + carry + [self._take(x, i) for x in xs])
            carry, ys = list(outs[:nk]), outs[nk:]
            ys_all.append(ys)
        if p["reverse"]:
            ys_all = ys_all[::-1]
        n_ys = len(p["jaxpr"].jaxpr.outvars) - nk
        return carry + [self._stack([ys[j] for ys in ys_all]) for j in range(n_ys)]

    def _while(self, ins, p):
        nc, nb = p["cond_nconsts"], p["body_nconsts"]
        cc, bc, state = list(ins[:nc]), list(ins[nc : nc + nb]), list(ins[nc + nb :])
        for _ in range(_UNROLL_LIMIT):
            (pred,) = self._flatten(p["cond_jaxpr"], cc + state)
            if isinstance(pred, _Sym):
                raise UnsupportedPrimitive("while", "a loop whose trip count depends on the arguments")
            t = _as_truth(pred)
            if np.all(~t.can_true):
                return state
            if np.any(t.can_true & t.can_false):
                raise UnsupportedPrimitive("while", "a loop whose condition is undecided on intervals")
            state = list(self._flatten(p["body_jaxpr"], bc + state))
        raise UnsupportedPrimitive("while", f"more than {_UNROLL_LIMIT} iterations")

    def __call__(self, *args, batch: int | None = None) -> tuple[list, Evaluation]:
        if batch is None:
            batch = max((int(np.shape(a.lo)[0]) for a in args if isinstance(a, Interval) and np.ndim(a.lo) > 0), default=1)
        ev = Evaluation(batch)
        if self.const_discontinuous:
            ev.mark(np.ones(batch, dtype=bool))
        slots: list = [None] * self.n_slots
        for k, a in zip(self.arg_slots, args):
            if isinstance(a, Interval) and np.asarray(a.lo).dtype.kind == "f":
                a = Interval(np.asarray(a.lo, dtype=np.float64), np.asarray(a.hi, dtype=np.float64))
            slots[k] = a
        for name, rule, ins, outs, multi, params, ranks in self.ops:
            vals = [slots[x.k] if isinstance(x, _Sym) else x for x in ins]
            if ranks is not None:
                vals = _align(vals, list(ranks))
            out = rule(ev, *vals, **params)
            if multi:
                for k, o in zip(outs, out):
                    slots[k] = o
            else:
                slots[outs[0]] = out
        res = [slots[x.k] if isinstance(x, _Sym) else x for x in self.outs]
        return [_full(ev, o) for o in res], ev


def _take_rule(ev, x, *, index):
    x = _full(ev, x)
    return x.map(lambda a: np.asarray(a)[:, index])


def _stack_rule(ev, *parts):
    parts = [_full(ev, q) for q in parts]
    if isinstance(parts[0], Truth):
        return Truth(np.stack([q.can_true for q in parts], 1), np.stack([q.can_false for q in parts], 1))
    return Interval(np.stack([q.lo for q in parts], 1), np.stack([q.hi for q in parts], 1))


def _run(ev: Evaluation, closed, args: list) -> list:
    """Evaluate a sub-jaxpr (the rules of ``while``/``cond``/calls that are not flattened)."""
    outs, ev2 = Program(closed)(*args, batch=ev.batch)
    ev.mark(ev2.discontinuous)
    return outs


def evaluate(closed, *args: Interval, batch: int | None = None) -> tuple[list, Evaluation]:
    """Evaluate ``closed`` on interval arguments, each with a leading batch axis of ``B``
    boxes (a point array ``x`` is ``Interval(x, x)``; batch 1 broadcasts).

    Returns ``(outputs, evaluation)``: the output intervals (batch axis first) and the
    :class:`Evaluation` record (which boxes met a discontinuity)."""
    program = closed if isinstance(closed, Program) else Program(closed)
    return program(*args, batch=batch)
