"""Claim checks: the paper's value, the measured value, the tolerance, the verdict."""

from __future__ import annotations

import dataclasses
from typing import Literal

from ..scenarios.schema import Claim

Verdict = Literal["pass", "fail", "not_reproducible", "finding"]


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
    """Turn a measurement of ``claim`` into a :class:`ClaimResult`.

    ``passed`` is the outcome of comparing the measurement against the tolerance
    (computed by the caller from numbers, never from strings). ``passed=None`` together
    with ``verdict`` marks ``not_reproducible`` or ``finding``.
    """
    if verdict is None:
        if passed is None:
            raise ValueError(f"claim {claim.id}: give passed=True/False or an explicit verdict")
        verdict = "pass" if passed else "fail"
    return ClaimResult(
        id=claim.id,
        text=claim.text,
        source=claim.source,
        paper_value=claim.paper_value,
        measured=measured,
        tolerance=claim.tolerance,
        verdict=verdict,
        expect=claim.expect,
        note=note,
    )
