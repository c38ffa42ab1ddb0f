"""The one verdict rule of verify, falsify (and any job that checks a bound with verify's table).

A result is judged from the per-run verdicts of verify's table (:meth:`Campaign.table`:
``ok``, ``violation``, ``inconclusive``, ``no_bound``, ``failed``; and ``unresolved``, set by
:func:`~timebound.verify.resolution.mark_unresolved` for a violating run whose band is below
what the step resolves -- a sampling residual of order ``p >= 1/2`` above the band):

==============  =====  ===========================================================================
verdict         exit   when
==============  =====  ===========================================================================
held            0      at least one run was checked (the bound applied), every checked run settled
                       within its bound, no run failed and none was undecided
violated        1      a run settled after its bound, never settled, or failed while its bound
                       applied -- whatever its diagnosed cause (the cause is shown beside it)
failed          1      no violation, but a run the bound does not cover failed (diverged,
                       non-finite, left its domain)
vacuous         4      no run was checked: the bound applies to none of them (every run
                       ``no_bound``); the reason names the hypothesis that failed everywhere
inconclusive    5      no violation and no failure, but some checked run could not be decided
                       (not settled by the horizon while its bound lies beyond the horizon), or
                       the band is below what the step resolves (``unresolved`` runs: the
                       reason gives the residual, its order and the step that would decide)
==============  =====  ===========================================================================

Runs the bound does not cover (``no_bound``) next to checked runs are counted and reported
(they lie outside the region the guarantee declares) but do not change a ``held`` verdict.
"""

from __future__ import annotations

import enum
from collections import Counter
from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["Verdict", "VerdictReport", "judge", "worst_exit_code", "hypotheses_failing_everywhere", "EXIT_VACUOUS", "EXIT_INCONCLUSIVE"]

EXIT_VACUOUS = 4
EXIT_INCONCLUSIVE = 5


class Verdict(enum.Enum):
    """A result's verdict; :attr:`exit_code` is the process exit status it maps to."""

    HELD = "held"
    VIOLATED = "violated"
    FAILED = "failed"
    VACUOUS = "vacuous"
    INCONCLUSIVE = "inconclusive"

    @property
    def exit_code(self) -> int:
        return {"held": 0, "violated": 1, "failed": 1, "vacuous": EXIT_VACUOUS, "inconclusive": EXIT_INCONCLUSIVE}[self.value]


@dataclass(frozen=True)
class VerdictReport:
    """A verdict with its reason and the run counts it rests on."""

    verdict: Verdict
    reason: str
    checked: int  # runs whose bound applied
    total: int
    counts: dict[str, int]

    @property
    def exit_code(self) -> int:
        return self.verdict.exit_code

    def line(self) -> str:
        return f"verdict: {self.verdict.value} (exit {self.exit_code}) -- {self.reason}"


def _common_reason(reasons) -> str:
    """The most frequent ``bound_reason`` text (why the bound did not apply)."""
    texts = [str(r) for r in reasons if str(r)]
    if not texts:
        return "no reason recorded"
    text, n = Counter(texts).most_common(1)[0]
    return text if n == len(texts) else f"{text} (and {len(set(texts)) - 1} other reasons)"


def judge(df: pd.DataFrame, *, failing_everywhere: list[str] | None = None) -> VerdictReport:
    """The verdict of a verify or falsify table ``df`` (columns ``verdict``, ``bound_applicable``
    and ``bound_reason``; ``resolution`` for ``unresolved`` runs). ``failing_everywhere`` names
    hypotheses that failed for every run (shown in a vacuous verdict's reason)."""
    v = df["verdict"].astype(str).to_numpy()
    counts = {str(k): int(n) for k, n in Counter(v).items()}
    total = int(v.size)
    checked = int(np.sum(df["bound_applicable"].to_numpy(bool)))
    n_viol, n_failed, n_undecided = counts.get("violation", 0), counts.get("failed", 0), counts.get("inconclusive", 0)
    outside = total - checked
    tail = f"; {outside} of {total} runs outside the bound's region (no_bound)" if outside else ""
    n_unresolved = counts.get("unresolved", 0)
    if n_unresolved:
        tail += f"; {n_unresolved} checked runs undecided at this step (band below what the step resolves)"
    if n_viol:
        return VerdictReport(Verdict.VIOLATED, f"{n_viol} of {checked} checked runs violate the bound{tail}", checked, total, counts)
    if n_failed:
        return VerdictReport(Verdict.FAILED, f"{n_failed} runs outside the bound's region failed (status not ok)", checked, total, counts)
    if checked == 0:
        if total == 0:
            why = "no run was made"
        elif failing_everywhere:
            why = f"the bound applies to none of the {total} runs; failing for every run: {'; '.join(failing_everywhere)}"
        else:
            why = f"the bound applies to none of the {total} runs ({_common_reason(df['bound_reason'])})"
        return VerdictReport(Verdict.VACUOUS, f"nothing was checked: {why}", checked, total, counts)
    if n_undecided:
        return VerdictReport(Verdict.INCONCLUSIVE, f"{n_undecided} of {checked} checked runs are undecided (not settled by the horizon, "
                             f"bound beyond it){tail}", checked, total, counts)
    if n_unresolved:
        first = df.loc[df["verdict"].astype(str) == "unresolved", "resolution"].astype(str).iloc[0] if "resolution" in df else ""
        return VerdictReport(Verdict.INCONCLUSIVE, f"{n_unresolved} of {checked} checked runs cannot be decided at this step: "
                             f"{first or 'the band is below what the step resolves'}", checked, total, counts)
    return VerdictReport(Verdict.HELD, f"all {checked} checked runs settle within their bound{tail}", checked, total, counts)


def hypotheses_failing_everywhere(guarantee) -> list[str]:
    """Names of the hypotheses of ``guarantee`` that fail for every run, with the first run's detail."""
    out = []
    for h in guarantee.hypotheses:
        if h.holds.size and not np.any(h.holds):
            out.append(f"{h.name} ({h.detail[0]})" if h.detail else h.name)
    return out


def worst_exit_code(codes) -> int:
    """The exit status of several verdicts: a violation or failure (1) first, then vacuous (4),
    inconclusive (5), held (0); no verdict at all is vacuous."""
    codes = list(codes)
    if not codes:
        return EXIT_VACUOUS
    for c in (1, EXIT_VACUOUS, EXIT_INCONCLUSIVE):
        if c in codes:
            return c
    return max(codes)
