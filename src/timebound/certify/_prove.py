"""Tier 1: a state-dependent hypothesis proved over a region by branch and bound.

A :class:`RegionHypothesis` is a JAX function ``margin(z) -> (m,)`` over a box ``region`` of
named coordinates; it holds at ``z`` when every margin is ``> 0``. :func:`prove` evaluates the
margin on boxes with the interval interpreter (:mod:`._interval`) and bisects the widest
(relative) dimension of every box it cannot decide:

* ``proved``: every box has all margin lower bounds ``> 0``; ``boxes`` used and the tightest
  certified margin (the least lower bound over the final boxes) are reported;
* ``refuted``: a float64 point of the region whose margin interval, evaluated on the point
  itself (an enclosure of the exact real value there), lies wholly ``<= 0`` for one margin:
  a confirmed counterexample, not a sampled guess;
* ``undecided``: the budget (boxes or seconds) ran out; the boxes left and their share of
  the region's volume are reported. Undecided is never a pass.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import jax
import numpy as np

from ._affine import affine_eval
from ._interval import Interval, Program, UnsupportedPrimitive, down, evaluate, up

__all__ = ["RegionHypothesis", "Proof", "prove", "ldl_pivots"]


@dataclass(frozen=True)
class RegionHypothesis:
    """A hypothesis over a box: ``margin(z) > 0`` (every entry) for all ``z`` with
    ``lo <= z <= hi``.

    ``name``: short id; ``statement``: the hypothesis in words; ``source``: the paper and
    equation; ``names``: one name per coordinate of ``z``; ``margin``: a JAX function of the
    flat coordinate vector returning a 1-D array of margins."""

    name: str
    statement: str
    source: str
    names: tuple[str, ...]
    lo: np.ndarray
    hi: np.ndarray
    margin: Callable = field(repr=False)

    def __post_init__(self):
        lo, hi = np.asarray(self.lo, dtype=float).reshape(-1), np.asarray(self.hi, dtype=float).reshape(-1)
        if lo.shape != hi.shape or lo.size != len(self.names):
            raise ValueError(f"RegionHypothesis {self.name!r}: lo, hi and names must have one entry per coordinate ({len(self.names)})")
        if not np.all(np.isfinite(lo) & np.isfinite(hi) & (lo <= hi)):
            raise ValueError(f"RegionHypothesis {self.name!r}: region lo={lo.tolist()}, hi={hi.tolist()}: need finite lo <= hi")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)


@dataclass(frozen=True)
class Proof:
    """The outcome of :func:`prove` (see the module docstring)."""

    hypothesis: str
    verdict: str  # "proved" | "refuted" | "undecided"
    boxes: int  # boxes evaluated
    margin: float  # proved: the tightest certified lower bound of the margin; refuted: the margin's upper bound at the point
    point: np.ndarray | None  # refuted: the counterexample
    point_margin: tuple[float, float] | None  # refuted: the enclosure [lo, hi] of the violated margin at the point
    boxes_left: int
    volume_left: float  # fraction of the region's volume still undecided
    seconds: float
    statement: str = ""
    source: str = ""
    final_boxes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(default=None, repr=False)  # (lo, hi, verdict code)


def ldl_pivots(A):
    """The pivots ``d_k`` of ``A = L D L^T`` (symmetric ``A``, no square roots, unrolled):
    ``A`` is positive definite iff every ``d_k > 0`` (Sylvester's criterion in the form of
    Gaussian elimination; Golub & Van Loan, Matrix Computations, 4th ed., Alg. 4.1.2)."""
    import jax.numpy as jnp

    n = A.shape[0]
    L = [[None] * n for _ in range(n)]
    d = []
    for j in range(n):
        dj = A[j, j] - sum((L[j][k] * L[j][k] * d[k] for k in range(j)), jnp.zeros((), A.dtype))
        d.append(dj)
        for i in range(j + 1, n):
            L[i][j] = (A[i, j] - sum((L[i][k] * L[j][k] * d[k] for k in range(j)), jnp.zeros((), A.dtype))) / dj
    return jnp.stack(d)


def _affine_hull(closed, lo, hi) -> Interval | None:
    """The hull of the affine enclosure (:func:`~timebound.certify._affine.affine_eval`) of
    the margins on the boxes, or None where the program has a primitive (or an argument
    range) without an affine rule."""
    try:
        (a,) = affine_eval(closed, lo, hi)
    except UnsupportedPrimitive:
        return None
    return a.interval()


def _enclose(closed, closed_jac, lo, hi, affine: bool = True):
    """The margins' enclosure on the boxes ``[lo, hi]``: the natural interval extension,
    intersected with the mean-value form ``m(c) + J(X) (X - c)`` (``c`` the box centre, ``J``
    the interval Jacobian from ``jax.jacfwd``) on the boxes where the evaluation met no
    discontinuity (where the function is differentiable, or Lipschitz with the interval
    Jacobian holding its generalised gradients), and with the affine enclosure where the
    program has affine rules (``affine``). Also returns the split score per coordinate,
    ``max_i |J_ij| w_j`` (the largest change of a margin along coordinate ``j``)."""
    (m,), ev = evaluate(closed, Interval(lo, hi))
    c = 0.5 * lo + 0.5 * hi
    (mc,), _ = evaluate(closed, Interval(c, c))
    (J,), _ = evaluate(closed_jac, Interval(lo, hi))
    mag = np.maximum(np.abs(J.lo), np.abs(J.hi))  # (B, m, n)
    r = np.maximum(up(hi - c), up(c - lo))  # |x - c| <= r
    with np.errstate(invalid="ignore", over="ignore"):
        s = np.einsum("bij,bj->bi", mag, r)
        s = up(s * (1 + 4 * mag.shape[-1] * np.finfo(float).eps) + np.finfo(float).tiny)
        s = np.where(np.isnan(s), np.inf, s)
    smooth = ~ev.discontinuous[:, None]
    lo_m = np.where(smooth, np.maximum(m.lo, down(mc.lo - s)), m.lo)
    hi_m = np.where(smooth, np.minimum(m.hi, up(mc.hi + s)), m.hi)
    hull = _affine_hull(closed, lo, hi) if affine else None
    if hull is not None:
        lo_m, hi_m = np.maximum(lo_m, hull.lo), np.minimum(hi_m, hull.hi)
    with np.errstate(invalid="ignore"):
        score = np.max(mag * (hi - lo)[:, None, :], axis=1)
    return Interval(lo_m, hi_m), np.where(np.isnan(score), np.inf, score)


def _volume(lo, hi, rlo, rhi) -> np.ndarray:
    w = np.where(rhi > rlo, (hi - lo) / np.where(rhi > rlo, rhi - rlo, 1.0), 1.0)
    return np.prod(w, axis=-1)


def prove(hyp: RegionHypothesis, *, max_boxes: int = 200_000, seconds: float = 60.0, batch: int = 512) -> Proof:
    """Branch and bound of ``hyp`` over its region (see the module docstring).

    Arguments: ``max_boxes``, ``seconds``: the budget; ``batch``: boxes evaluated at once.
    Returns a :class:`Proof`."""
    t_start = time.perf_counter()
    z0 = np.asarray(0.5 * (hyp.lo + hyp.hi))
    closed = Program(jax.make_jaxpr(hyp.margin)(z0))
    closed_jac = Program(jax.make_jaxpr(jax.jacfwd(hyp.margin))(z0))
    rlo, rhi = hyp.lo, hyp.hi
    span = np.where(rhi > rlo, rhi - rlo, 1.0)
    todo_lo, todo_hi = [rlo[None]], [rhi[None]]
    done_lo, done_hi, done_margin = [], [], []
    used = 0
    tight = np.inf

    def refute(pts):
        """The first confirmed counterexample among ``pts`` (rows), or None."""
        (m,), _ = evaluate(closed, Interval(pts, pts))
        bad = np.any(m.hi <= 0, axis=1)
        if not np.any(bad):
            return None
        k = int(np.argmax(bad))
        j = int(np.argmax(m.hi[k] <= 0))
        return pts[k], (float(m.lo[k, j]), float(m.hi[k, j]))

    def finish(verdict, point=None, pm=None, margin=np.nan, left_lo=None, left_hi=None):
        left = 0 if left_lo is None else left_lo.shape[0]
        vol = 0.0 if left == 0 else float(np.sum(_volume(left_lo, left_hi, rlo, rhi)))
        fl = [np.concatenate(done_lo)] if done_lo else []
        fh = [np.concatenate(done_hi)] if done_hi else []
        codes = [np.ones(fl[0].shape[0], dtype=np.int8)] if fl else []
        if left:
            fl.append(left_lo), fh.append(left_hi), codes.append(np.zeros(left, dtype=np.int8))
        final = (np.concatenate(fl), np.concatenate(fh), np.concatenate(codes)) if fl else None
        return Proof(hyp.name, verdict, used, float(margin), point, pm, left, vol, time.perf_counter() - t_start,
                     hyp.statement, hyp.source, final)

    # the centre first: a hypothesis false at the centre is refuted at once
    hit = refute(np.asarray(0.5 * (rlo + rhi))[None])
    if hit is not None:
        return finish("refuted", hit[0], hit[1], hit[1][1], np.concatenate(todo_lo), np.concatenate(todo_hi))
    while todo_lo:
        lo_all, hi_all = np.concatenate(todo_lo), np.concatenate(todo_hi)
        todo_lo, todo_hi = [], []
        for s in range(0, lo_all.shape[0], batch):
            lo, hi = lo_all[s : s + batch], hi_all[s : s + batch]
            if used >= max_boxes or time.perf_counter() - t_start > seconds:
                rest_lo = np.concatenate([lo_all[s:]] + todo_lo)
                rest_hi = np.concatenate([hi_all[s:]] + todo_hi)
                return finish("undecided", margin=tight, left_lo=rest_lo, left_hi=rest_hi)
            m, score = _enclose(closed, closed_jac, lo, hi)
            used += lo.shape[0]
            low = np.min(m.lo, axis=1)
            ok = low > 0
            if np.any(ok):
                done_lo.append(lo[ok]), done_hi.append(hi[ok]), done_margin.append(low[ok])
                tight = min(tight, float(np.min(low[ok])))
            und = ~ok
            if not np.any(und):
                continue
            lo_u, hi_u = lo[und], hi[und]
            hit = refute(0.5 * lo_u + 0.5 * hi_u)
            if hit is None:
                certain = np.any(m.hi[und] <= 0, axis=1)
                if np.any(certain):  # the whole box is on the false side: confirm at a corner
                    hit = refute(lo_u[certain])
            if hit is not None:
                rest_lo = np.concatenate([lo_u] + todo_lo)
                rest_hi = np.concatenate([hi_u] + todo_hi)
                return finish("refuted", hit[0], hit[1], hit[1][1], rest_lo, rest_hi)
            rel = (hi_u - lo_u) / span
            if np.any(np.max(rel, axis=1) < 1e-15):
                rest_lo = np.concatenate([lo_u] + todo_lo)
                rest_hi = np.concatenate([hi_u] + todo_hi)
                return finish("undecided", margin=tight, left_lo=rest_lo, left_hi=rest_hi)
            sc = score[und]
            d = np.where(np.all(np.isfinite(sc), axis=1) & np.any(sc > 0, axis=1), np.argmax(np.where(rel > 1e-15, sc, -1.0), axis=1), np.argmax(rel, axis=1))
            cut = 0.5 * lo_u[np.arange(d.size), d] + 0.5 * hi_u[np.arange(d.size), d]
            a_hi = hi_u.copy()
            a_hi[np.arange(d.size), d] = cut
            b_lo = lo_u.copy()
            b_lo[np.arange(d.size), d] = cut
            todo_lo += [lo_u, b_lo]
            todo_hi += [a_hi, hi_u]
    return finish("proved", margin=tight)
