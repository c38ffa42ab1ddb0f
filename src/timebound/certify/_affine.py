"""Affine (first-order) enclosures of a jaxpr over boxes.

The natural interval extension of a chain of rotations wraps: each product of interval
3x3 matrices roughly triples the width, so the natural enclosure of the Panda's ``M(q)`` over a
box of half width 0.05 rad is about 9 wide. Affine arithmetic (Comba & Stolfi, "Affine arithmetic
and its applications to computer graphics", SIBGRAPI 1993; de Figueiredo & Stolfi, Numer.
Algorithms 37, 2004) carries every intermediate as ``c + sum_j a_j eps_j + e eta`` with one
noise symbol ``eps_j in [-1, 1]`` per box coordinate (shared by every intermediate, so the
first-order dependence cancels) and an elementwise error radius ``e`` (``|eta| <= 1``,
independent per element) that collects the nonlinear remainders and every rounding error.

:func:`affine_eval` evaluates a :class:`~timebound.certify.Program` this way for the
primitives listed in :data:`AFFINE_RULES` and the structural ones (arithmetic, division by
an argument of one sign, ``sin``/``cos`` by Taylor's theorem
with the Lagrange remainder, sums, constant selects and the structural primitives); any
other primitive raises :class:`~timebound.certify.UnsupportedPrimitive`.

It is the third enclosure :func:`~timebound.certify.prove` intersects (with the natural
and the mean-value forms): on the Panda's (A3) over joints, velocities and accelerations the
natural enclosure of ``M0 q'' - M q''`` loses the cancellation of the two models' terms (the
same ``q''`` runs through two recursive Newton-Euler passes), which the shared noise symbols
keep."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._interval import LIBM_ULPS, RULES, Evaluation, Interval, Program, Truth, UnsupportedPrimitive, _Sym, up

__all__ = ["Affine", "AFFINE_RULES", "affine_eval"]

_U = np.finfo(np.float64).eps / 2
_TINY = np.finfo(np.float64).tiny * 4
# relative inflation of every error bound (covers the rounding of the bound's own sum of at
# most ~100 nonnegative terms, each <= (k-1) u relative)
_INFLATE = 1.0 + 1e-12


@dataclass(frozen=True)
class Affine:
    """Affine enclosure of an array: ``c + a @ eps + e * eta`` elementwise, ``c`` and ``e``
    of shape ``(B, *shape)``, ``a`` of shape ``(B, *shape, k)`` (``k`` noise symbols),
    ``e >= 0``."""

    c: np.ndarray
    a: np.ndarray
    e: np.ndarray

    def radius(self) -> np.ndarray:
        """An upper bound of ``|x - c|`` over the enclosed set."""
        return _bound(np.sum(np.abs(self.a), axis=-1), self.e)

    def interval(self) -> Interval:
        """The interval hull ``[c - radius, c + radius]`` (rounded outward)."""
        r = self.radius()
        with np.errstate(invalid="ignore"):
            lo, hi = np.nextafter(self.c - r, -np.inf), np.nextafter(self.c + r, np.inf)
        bad = np.isnan(lo) | np.isnan(hi)
        return Interval(np.where(bad, -np.inf, lo), np.where(bad, np.inf, hi))


def _bound(*terms) -> np.ndarray:
    """An upper bound of the exact sum of the nonnegative arrays ``terms``."""
    with np.errstate(over="ignore", invalid="ignore"):
        s = terms[0]
        for t in terms[1:]:
            s = s + t
        s = s * _INFLATE + _TINY
    return np.where(np.isnan(s), np.inf, s)


def _abs_sum_a(a) -> np.ndarray:
    return np.sum(np.abs(a), axis=-1)


def _const(x: Interval, k: int, batch: int) -> Affine:
    """A constant interval as an affine form without noise symbols."""
    lo, hi = np.asarray(x.lo, dtype=np.float64), np.asarray(x.hi, dtype=np.float64)
    shp = (batch,) + np.broadcast_shapes(lo.shape, hi.shape)[1:]
    lo, hi = np.broadcast_to(lo, shp), np.broadcast_to(hi, shp)
    c = 0.5 * lo + 0.5 * hi
    e = np.where(lo == hi, 0.0, np.maximum(up(hi - c), up(c - lo)))
    return Affine(c, np.zeros(shp + (k,)), e)


def _as_affine(x, k: int, batch: int):
    if isinstance(x, Affine):
        return x
    if isinstance(x, Truth):
        return x
    if np.asarray(x.lo).dtype.kind != "f":
        return x  # integer / boolean constants stay intervals (indices, predicates)
    return _const(x, k, batch)


# ------------------------------------------------------------------ arithmetic
def _add(a: Affine, b: Affine, sign: float = 1.0) -> Affine:
    c = a.c + sign * b.c
    co = a.a + sign * b.a
    e = _bound(a.e, b.e, _U * np.abs(c), _U * _abs_sum_a(co))
    return Affine(c, co, e)


def _neg(a: Affine) -> Affine:
    return Affine(-a.c, -a.a, a.e)


def _mul(x: Affine, y: Affine) -> Affine:
    """``xy = cx cy + (cx ay + cy ax) eps + [cx ey + cy ex] eta + (ax eps + ex)(ay eps + ey)``."""
    c = x.c * y.c
    p, q = x.c[..., None] * y.a, y.c[..., None] * x.a
    co = p + q
    rx, ry = _bound(_abs_sum_a(x.a), x.e), _bound(_abs_sum_a(y.a), y.e)
    with np.errstate(invalid="ignore"):
        quad = rx * ry
    quad = np.where(np.isnan(quad), np.inf, quad)
    e = _bound(np.abs(x.c) * y.e, np.abs(y.c) * x.e, quad, _U * np.abs(c), 3 * _U * _abs_sum_a(np.abs(p) + np.abs(q)))
    return Affine(c, co, e)


def _sin_cos(kind: str):
    """``f(c + d) = f(c) + f'(c) d + R``, ``|R| <= d_max^2 / 2`` (``|f''| <= 1``;
    Taylor's theorem with the Lagrange remainder); ``f(c)``, ``f'(c)`` from the libm, each
    within ``LIBM_ULPS`` ulps (an absolute ``2 LIBM_ULPS u`` since ``|f| <= 1``)."""
    f, df = (np.sin, np.cos) if kind == "sin" else (np.cos, lambda t: -np.sin(t))

    def rule(x: Affine) -> Affine:
        if np.any(np.abs(x.c) > 1e12):
            raise UnsupportedPrimitive(kind, "argument beyond 1e12 (libm accuracy not assumed there)")
        lib = 2 * LIBM_ULPS * _U
        fc, dfc = f(x.c), df(x.c)
        co = dfc[..., None] * x.a
        r = x.radius()
        with np.errstate(over="ignore", invalid="ignore"):
            rem = 0.5 * r * r  # no cap: f'(c) d is unbounded in d, so is the remainder
        rem = np.where(np.isnan(rem), np.inf, rem)
        e = _bound(lib, rem, np.abs(dfc) * x.e, lib * r, _U * _abs_sum_a(co))
        return Affine(fc, co, e)
    return rule


def _integer_pow(x: Affine, *, y: int) -> Affine:
    """``x^y`` for an integer ``y >= 1`` by repeated :func:`_mul` (each product sound)."""
    if y < 1:
        raise UnsupportedPrimitive("integer_pow", f"exponent {y} (affine forms take y >= 1)")
    out = x
    for _ in range(y - 1):
        out = _mul(out, x)
    return out


def _sqrt(x: Affine) -> Affine:
    """``sqrt(c + d) = sqrt(c) + d / (2 sqrt(c)) + R``, ``|R| <= d_max^2 / (8 l^(3/2))`` with
    ``l > 0`` the least value of the argument (Taylor, ``|f''| = x^(-3/2) / 4``); the IEEE
    ``sqrt`` is correctly rounded. An argument that may reach 0 raises (no affine form)."""
    r = x.radius()
    low = np.nextafter(x.c - r, -np.inf)
    if np.any(~(low > 0)):
        raise UnsupportedPrimitive("sqrt", "an argument that may be <= 0 (no first-order form there)")
    sc = np.sqrt(x.c)
    slope = 0.5 / sc
    co = slope[..., None] * x.a
    with np.errstate(over="ignore"):
        rem = r * r / (8 * low * np.sqrt(low)) * (1 + 8 * _U)
    # slope: two roundings (sqrt, division) -> relative 3u, times |d| <= r
    e = _bound(_U * sc, rem, slope * x.e, 3 * _U * slope * r, _U * _abs_sum_a(co))
    return Affine(sc, co, e)


def _reciprocal(y: Affine) -> Affine:
    """``1 / (c + d) = 1/c - d/c^2 + R``, ``|R| <= d_max^2 / m^3`` with ``m > 0`` the least
    ``|y|`` (Taylor, ``|f''| = 2 / |y|^3``); ``y`` must keep its sign over the box."""
    r = y.radius()
    with np.errstate(invalid="ignore"):
        m = np.nextafter(np.abs(y.c) - r, -np.inf)
    if np.any(~(m > 0)):
        raise UnsupportedPrimitive("div", "a divisor that may be 0 (no first-order form there)")
    inv = 1.0 / y.c
    slope = -(inv * inv)
    co = slope[..., None] * y.a
    with np.errstate(over="ignore"):
        rem = r * r / (m * m * m) * (1 + 8 * _U)
    # 1/c: relative u; slope: relative 3u (times |d| <= r)
    e = _bound(_U * np.abs(inv), rem, np.abs(slope) * y.e, 3 * _U * np.abs(slope) * r, _U * _abs_sum_a(co))
    return Affine(inv, co, e)


def _div(x: Affine, y: Affine) -> Affine:
    """``x / y = x * (1 / y)`` (:func:`_reciprocal`, :func:`_mul`)."""
    return _mul(x, _reciprocal(y))


def _reduce_sum(x: Affine, *, axes, **_) -> Affine:
    ax = tuple(a + 1 for a in axes)
    m = int(np.prod([x.c.shape[a] for a in ax])) if ax else 1
    g = m * _U * (1 + 2 * m * _U)
    c = np.sum(x.c, axis=ax)
    co = np.sum(x.a, axis=ax)
    e = _bound(np.sum(x.e, axis=ax), g * np.sum(np.abs(x.c), axis=ax), g * _abs_sum_a(np.sum(np.abs(x.a), axis=ax)))
    return Affine(c, co, e)


def _dot_general(x: Affine, y: Affine, *, dimension_numbers, **_) -> Affine:
    """``lax.dot_general`` (batch axis of the boxes first in both operands): the product rule
    of :func:`_mul` summed over the contracted axes, with the rounding of sums of ``K``
    products (``gamma_{K+1}``, Higham, Accuracy and Stability, 2nd ed., eq. (3.5))."""
    (lc, rc), (lb, rb) = dimension_numbers
    nx, ny = x.c.ndim - 1, y.c.ndim - 1
    letters = iter("abcdefghijlmnopqrstuvwxy")
    xs, ys = [next(letters) for _ in range(nx)], [None] * ny
    for i, j in zip(lc, rc):
        ys[j] = xs[i]
    for i, j in zip(lb, rb):
        ys[j] = xs[i]
    ys = [v if v is not None else next(letters) for v in ys]
    out = [xs[i] for i in lb] + [xs[i] for i in range(nx) if i not in lc and i not in lb] + [ys[j] for j in range(ny) if j not in rc and j not in rb]
    X, Y, O = "Z" + "".join(xs), "Z" + "".join(ys), "Z" + "".join(out)

    def ein(u, v, ku=False, kv=False):
        return np.einsum(f"{X}{'k' if ku else ''},{Y}{'k' if kv else ''}->{O}{'k' if (ku or kv) else ''}", u, v)

    K = int(np.prod([x.c.shape[1 + i] for i in lc])) if lc else 1
    g = (K + 1) * _U * (1 + 2 * (K + 1) * _U)
    c = ein(x.c, y.c)
    p, q = ein(x.c, y.a, kv=True), ein(x.a, y.c, ku=True)
    co = p + q
    rx, ry = x.radius(), y.radius()
    ax, ay = np.abs(x.c), np.abs(y.c)
    with np.errstate(invalid="ignore", over="ignore"):
        quad = ein(rx, ry)
    e = _bound(ein(ax, y.e), ein(x.e, ay), np.where(np.isnan(quad), np.inf, quad), g * ein(ax, ay),
               g * _abs_sum_a(ein(ax, np.abs(y.a), kv=True) + ein(np.abs(x.a), ay, ku=True)), _U * _abs_sum_a(co))
    return Affine(c, co, e)


def _select_n(pred, *cases):
    """A select whose predicate is a constant (a static mask): elementwise choice."""
    if isinstance(pred, Affine):
        raise UnsupportedPrimitive("select_n", "a predicate that depends on the box (affine forms need one branch)")
    if isinstance(pred, Truth):
        if np.any(pred.can_true & pred.can_false):
            raise UnsupportedPrimitive("select_n", "an undecided predicate")
        idx = pred.can_true.astype(int)
    else:
        lo, hi = np.asarray(pred.lo), np.asarray(pred.hi)
        if np.any(lo != hi):
            raise UnsupportedPrimitive("select_n", "an undecided predicate")
        idx = lo.astype(int)
    out_c, out_a, out_e = cases[0].c, cases[0].a, cases[0].e
    for i, cs in enumerate(cases[1:], start=1):
        pick = idx == i
        out_c = np.where(pick, cs.c, out_c)
        out_a = np.where(pick[..., None], cs.a, out_a)
        out_e = np.where(pick, cs.e, out_e)
    return Affine(out_c, out_a, out_e)


# ------------------------------------------------------------------ structure
_STRUCTURAL = {"broadcast_in_dim", "reshape", "squeeze", "expand_dims", "slice", "transpose", "rev", "concatenate", "stack", "copy", "copy_p"}


def _structural(name: str, params: dict, xs: list) -> Affine:
    """A primitive that only moves elements: the interval rule applied to ``c``, ``e`` and,
    with the noise axis folded into the batch axis, to ``a``."""
    rule = RULES[name]
    batch = xs[0].c.shape[0]
    k = xs[0].a.shape[-1]

    def apply(arrs, b):
        out = rule(Evaluation(b), *[Interval(v, v) for v in arrs], **params)
        return np.asarray(out.lo)

    c = apply([x.c for x in xs], batch)
    e = apply([x.e for x in xs], batch)
    folded = [np.moveaxis(x.a, -1, 1).reshape((batch * k,) + x.c.shape[1:]) for x in xs]
    a = apply(folded, batch * k)
    a = np.moveaxis(a.reshape((batch, k) + a.shape[1:]), 1, -1)
    return Affine(c, a, e)


AFFINE_RULES = {
    "add": lambda x, y: _add(x, y), "add_any": lambda x, y: _add(x, y), "sub": lambda x, y: _add(x, y, -1.0),
    "neg": _neg, "mul": _mul, "div": _div, "sin": _sin_cos("sin"), "cos": _sin_cos("cos"),
    "integer_pow": _integer_pow, "sqrt": _sqrt, "reduce_sum": _reduce_sum, "dot_general": _dot_general,
}


def _broadcast_batch(x: Affine, batch: int) -> Affine:
    if x.c.shape[0] == batch:
        return x
    shp = (batch,) + x.c.shape[1:]
    return Affine(np.broadcast_to(x.c, shp), np.broadcast_to(x.a, shp + x.a.shape[-1:]), np.broadcast_to(x.e, shp))


def affine_eval(program: Program, lo, hi) -> list[Affine]:
    """Affine enclosures of the outputs of ``program`` (one argument: the coordinate vector)
    over the boxes ``[lo, hi]`` (shape ``(B, k)``; one noise symbol per coordinate).

    Returns one :class:`Affine` per output (batch axis first)."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    batch, k = lo.shape
    c = 0.5 * lo + 0.5 * hi
    r = np.maximum(up(hi - c), up(c - lo))
    r = np.where(hi == lo, 0.0, r)
    slots: list = [None] * program.n_slots
    (arg,) = program.arg_slots
    slots[arg] = Affine(c, r[:, :, None] * np.eye(k)[None], np.zeros_like(c))
    for name, _rule, ins, outs, multi, params, ranks in program.ops:
        if multi or not (name in AFFINE_RULES or name in _STRUCTURAL or name == "select_n"):
            raise UnsupportedPrimitive(name, "no affine rule")
        vals = [slots[x.k] if isinstance(x, _Sym) else x for x in ins]
        vals = [_as_affine(v, k, batch) for v in vals]
        if not all(isinstance(v, Affine) for v in (vals[1:] if name == "select_n" else vals)):
            raise UnsupportedPrimitive(name, "a non-float operand (affine forms are float64 only)")
        if ranks is not None:
            vals = [_align_affine(v, rk, max(ranks)) for v, rk in zip(vals, ranks)]
        if name in _STRUCTURAL:
            vals = [_broadcast_batch(v, batch) for v in vals]
            out = _structural(name, params, vals)
        elif name == "select_n":
            out = _select_n(vals[0], *[_broadcast_batch(v, batch) for v in vals[1:]])
        else:
            out = AFFINE_RULES[name](*vals, **params)
        slots[outs[0]] = out
    res = [slots[x.k] if isinstance(x, _Sym) else _as_affine(x, k, batch) for x in program.outs]
    return [_broadcast_batch(v, batch) for v in res]


def _align_affine(v, rank: int, top: int):
    """An operand of rank ``rank`` of an elementwise equation of rank ``top``: its element axes
    after the batch axis (as :func:`~timebound.certify._interval._align` does for intervals)."""
    if rank == top:
        return v
    if not isinstance(v, Affine):
        return v.map(lambda t: np.asarray(t).reshape(np.shape(t)[:1] + (1,) * (top - rank) + np.shape(t)[1:]))
    ex = lambda t: t.reshape(t.shape[:1] + (1,) * (top - rank) + t.shape[1:])  # noqa: E731
    return Affine(ex(v.c), ex(v.a), ex(v.e))
