"""Claim evaluation: the metrics table, the typed tolerances of :mod:`timebound.scenarios.claims`,
the verdict.

A paper's reproduction computes a :class:`MetricTable` (named quantities per run) and
nothing else about its claims; :func:`evaluate_claim` compares them with the numbers and
tolerances of the scenario files.
"""

from __future__ import annotations

import dataclasses
import operator
from typing import Literal

import numpy as np
import pandas as pd

from ..scenarios.claims import Absolute, Check, Compare, Interval, Relative
from ..scenarios.schema import Claim

Verdict = Literal["pass", "fail", "not_reproducible", "finding"]

_OPS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}


@dataclasses.dataclass(frozen=True)
class ClaimResult:
    """Outcome of one claim.

    ``verdict``: ``pass`` (the measurement meets the tolerance), ``fail`` (it does not),
    ``not_reproducible`` (cannot be checked with what survives of the paper, e.g. a lost
    reference implementation; ``measured`` says what was measured instead), ``finding``
    (the claim is contradicted by the paper's own data and this is reported, not a bug).
    ``expect`` comes from the scenario file: a ``fail`` verdict on a claim expected to
    ``hold`` is a regression (``timebound reproduce`` exits non-zero).
    """

    id: str
    text: str
    source: str
    paper_value: str
    measured: str
    tolerance: str
    verdict: Verdict
    expect: str = "hold"
    note: str = ""

    @property
    def regression(self) -> bool:
        return self.verdict == "fail" and self.expect == "hold"

    @property
    def shown_verdict(self) -> str:
        """The verdict as tables print it: with the scenario's expectation when that is not
        ``hold`` (e.g. ``fail (expected: violated)``), so an expected failure is not read
        as a regression."""
        return self.verdict if self.expect == "hold" else f"{self.verdict} (expected: {self.expect})"

    def as_row(self) -> dict:
        return dataclasses.asdict(self)


def check(claim: Claim, measured: str, passed: bool | None, *, note: str = "", verdict: Verdict | None = None) -> ClaimResult:
    """Turn a measurement of ``claim`` made by the caller into a :class:`ClaimResult`.

    For claims whose checks are not data yet; claims with ``checks`` go through
    :func:`evaluate_claim`. ``passed=None`` together with ``verdict`` marks
    ``not_reproducible`` or ``finding``.
    """
    if verdict is None:
        if passed is None:
            raise ValueError(f"claim {claim.id}: give passed=True/False or an explicit verdict")
        verdict = "pass" if passed else "fail"
    return ClaimResult(id=claim.id, text=claim.text, source=claim.source, paper_value=claim.paper_value, measured=measured,
                       tolerance=claim.tolerance, verdict=verdict, expect=claim.expect, note=note or claim.note)


@dataclasses.dataclass
class MetricTable:
    """Named quantities of a reproduction: ``(run, metric) -> float array`` (a scalar is a
    one-entry array). The paper code fills it; the claims read it."""

    values: dict[tuple[str, str], np.ndarray] = dataclasses.field(default_factory=dict)

    def add(self, run: str, metric: str, value) -> np.ndarray:
        """Store ``value`` (scalar or vector) under ``(run, metric)`` and return it as an array."""
        arr = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
        if (run, metric) in self.values:
            raise ValueError(f"metric {metric!r} of run {run!r}: already set")
        self.values[(run, metric)] = arr
        return arr

    def get(self, run: str, metric: str) -> np.ndarray:
        try:
            return self.values[(run, metric)]
        except KeyError:
            known = sorted(m for r, m in self.values if r == run)
            runs = sorted({r for r, _ in self.values})
            where = f"known metrics of run {run!r}: {known}" if known else f"unknown run; known runs: {runs}"
            raise KeyError(f"metric {metric!r} of run {run!r} is not computed by the reproduction; {where}") from None

    def frame(self) -> pd.DataFrame:
        """Long form: one row per entry (``run``, ``metric``, ``index``, ``value``)."""
        rows = [{"run": r, "metric": m, "index": i, "value": float(x)} for (r, m), v in self.values.items() for i, x in enumerate(v)]
        return pd.DataFrame(rows, columns=["run", "metric", "index", "value"])


#: A measurement with more entries than this is shown as a summary (n, min, median, max and
#: the worst entry); the full values are in ``claim_metrics.csv``.
LIST_LIMIT = 8


def _fmt(v: np.ndarray, worst: int | None = None) -> str:
    """The entries of ``v``, or for more than :data:`LIST_LIMIT` entries a summary:
    ``(1000 values: min 0.1, median 0.2, max 0.9; worst #17 = 0.9; all in claim_metrics.csv)`` (``worst``: the entry with the
    least margin to the check's rule, when there is a rule)."""
    if v.size <= LIST_LIMIT:
        return ", ".join(f"{x:.5g}" for x in v)
    finite = v[np.isfinite(v)]
    n_bad = v.size - finite.size
    stats = (f"min {finite.min():.5g}, median {float(np.median(finite)):.5g}, max {finite.max():.5g}" if finite.size
             else "no finite entry")
    text = f"({v.size} values: {stats}" + (f", {n_bad} not finite" if n_bad else "")
    if worst is not None:
        text += f"; worst #{worst} = {v[worst]:.5g}"
    return text + "; all in claim_metrics.csv)"


def _margins(check: Check, x: np.ndarray, metrics: "MetricTable") -> np.ndarray | None:
    """Per entry of ``x``, how far it is inside the check's rule (negative: outside; NaN
    counts as the worst); ``None`` for a check without a tolerance."""
    tol = check.tolerance
    pv = None if check.paper_value is None else np.asarray(check.paper_value, dtype=float)
    with np.errstate(invalid="ignore"):
        match tol:
            case Absolute():
                m = tol.tol - np.abs(x - pv)
            case Relative():
                m = tol.rtol * np.abs(pv) - np.abs(x - pv)
            case Interval():
                lo = x - tol.lo if tol.lo is not None else np.full_like(x, np.inf)
                hi = tol.hi - x if tol.hi is not None else np.full_like(x, np.inf)
                m = np.minimum(lo, hi)
            case Compare():
                other = (metrics.get(tol.run if tol.run is not None else check.run, tol.metric) if tol.metric is not None
                         else np.asarray(tol.value))
                d = tol.factor * other - x
                m = d if tol.op in ("<", "<=") else -d
            case _:
                return None
    m = np.broadcast_to(np.asarray(m, dtype=float), x.shape)
    return np.where(np.isnan(m), -np.inf, m)


def _worst(check: Check, x: np.ndarray, metrics: "MetricTable") -> int | None:
    if x.size <= LIST_LIMIT or check.tolerance is None:
        return None
    m = _margins(check, x, metrics)
    return None if m is None else int(np.argmin(m))


def _rule(check: Check) -> str:
    tol, pv = check.tolerance, check.paper_value
    pvs = _fmt(np.atleast_1d(pv)) if pv is not None else ""
    match tol:
        case Absolute():
            return f"|x - {pvs}| <= {tol.tol:g}"
        case Relative():
            return f"|x - {pvs}| <= {tol.rtol:g} |{pvs}|"
        case Interval():
            lo = f"{tol.lo:g} <= " if tol.lo is not None else ""
            hi = f" <= {tol.hi:g}" if tol.hi is not None else ""
            return f"{lo}x{hi}"
        case Compare():
            factor = f"{tol.factor:g} * " if tol.factor != 1.0 else ""
            other = f"{tol.metric} ({tol.run or check.run})" if tol.metric is not None else f"{tol.value:g}"
            return f"x {tol.op} {factor}{other}"
    return ""


def evaluate_check(check: Check, metrics: MetricTable) -> tuple[bool | None, str]:
    """Evaluate one check: ``(outcome, text)``. ``outcome`` is ``None`` for a check without a
    tolerance (shown only); it holds when the rule holds for every entry of the metric (an
    empty metric, nothing measured, fails; so does NaN)."""
    x = metrics.get(check.run, check.metric)
    label = check.label or (f"{check.metric} ({check.run})" if check.run else check.metric)
    unit = f" {check.unit}" if check.unit else ""
    tol = check.tolerance
    if tol is None:
        return None, f"{label} = {_fmt(x)}{unit}"
    if x.size == 0:
        return False, f"{label} = (nothing measured) [{_rule(check)}: no]"
    pv = None if check.paper_value is None else np.asarray(check.paper_value, dtype=float)
    if pv is not None and pv.ndim == 1 and pv.size not in (1, x.size):
        raise ValueError(f"claim check {check.metric} ({check.run}): paper_value has {pv.size} entries, the metric {x.size}")
    text = f"{label} = {_fmt(x, _worst(check, x, metrics))}{unit}"
    match tol:
        case Absolute():
            ok = bool(np.all(np.abs(x - pv) <= tol.tol))
        case Relative():
            ok = bool(np.all(np.abs(x - pv) <= tol.rtol * np.abs(pv)))
        case Interval():
            ok = bool((tol.lo is None or np.all(x >= tol.lo)) and (tol.hi is None or np.all(x <= tol.hi)))
        case Compare():
            if tol.metric is not None:
                other = metrics.get(tol.run if tol.run is not None else check.run, tol.metric)
                if other.size not in (1, x.size):
                    raise ValueError(f"claim check {check.metric} ({check.run}) vs {tol.metric}: {x.size} against {other.size} entries")
                text += f", other = {_fmt(other)}{unit}"
            else:
                other = np.asarray(tol.value)
            ok = bool(np.all(_OPS[tol.op](x, tol.factor * other)))
    return ok, f"{text} [{_rule(check)}: {'yes' if ok else 'no'}]"


def evaluate_claim(claim: Claim, metrics: MetricTable) -> ClaimResult:
    """The verdict of ``claim`` from ``metrics``.

    The checks are combined with ``all`` or ``any`` (``claim.combine``); the outcome becomes
    ``pass``/``fail`` for ``expect = hold|violated``, ``finding``/``fail`` for
    ``expect = finding`` (the checks state the finding) and ``not_reproducible`` for
    ``expect = not_reproducible`` (whose checks are shown only).
    """
    outcomes = [evaluate_check(c, metrics) for c in claim.checks]
    measured = "; ".join(text for _, text in outcomes)
    if claim.expect == "not_reproducible":
        verdict: Verdict = "not_reproducible"
    else:
        oks = [ok for ok, _ in outcomes if ok is not None]
        if not oks:
            raise ValueError(f"claim {claim.id}: no check with a tolerance to evaluate")
        ok = all(oks) if claim.combine == "all" else any(oks)
        verdict = ("finding" if claim.expect == "finding" else "pass") if ok else "fail"
    return ClaimResult(id=claim.id, text=claim.text, source=claim.source, paper_value=claim.paper_value, measured=measured,
                       tolerance=claim.tolerance or "; ".join(_rule(c) for c in claim.checks if c.tolerance is not None),
                       verdict=verdict, expect=claim.expect, note=claim.note)
