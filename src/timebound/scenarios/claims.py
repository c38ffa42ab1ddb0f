"""Claims as data: what a paper states, the metric that measures it, and a typed tolerance.

A claim in a scenario file (``[[claims]]``) lists one or more ``checks``. Each check names a
metric (a key of the metrics table that the paper's reproduction computes), the run or case
it is measured on, the number the paper prints (where it prints one) and a tolerance of one
of four types:

- ``absolute``: ``|measured - paper_value| <= tol``;
- ``relative``: ``|measured - paper_value| <= rtol * |paper_value|``;
- ``interval``: ``lo <= measured <= hi`` (either end may be left out);
- ``compare``: ``measured OP factor * other`` with ``OP`` one of ``<``, ``<=``, ``>``, ``>=``
  and ``other`` another metric (on the same run unless ``run`` is given) or a ``value``.

A metric may be a vector (one entry per joint, say); a check holds when it holds for every
entry (``paper_value`` broadcasts). A check without a tolerance is shown next to the
measurement but not evaluated. ``combine`` says whether all checks must hold or any one.

The claim's ``expect`` says what the reproduction expects to see, and so how the outcome of
the checks turns into a verdict (see :func:`timebound.report.evaluate_claim`):
``hold`` and ``violated`` give ``pass``/``fail``; ``finding`` (the checks state the finding)
gives ``finding``/``fail``; ``not_reproducible`` is reported as such, with what was measured
instead.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

Expect = Literal["hold", "violated", "not_reproducible", "finding"]
Op = Literal["<", "<=", ">", ">="]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _not_nan(v: float) -> float:
    if v != v:
        raise ValueError("must be a number, not NaN (a comparison with NaN never holds nor fails)")
    return v


#: a printed number, a tolerance or a factor: finite
Finite = Annotated[float, Field(allow_inf_nan=False)]
#: an end of an interval or a constant compared with: a number or +-inf, never NaN
NotNaN = Annotated[float, AfterValidator(_not_nan)]


class Absolute(_Strict):
    """``|measured - paper_value| <= tol``."""

    type: Literal["absolute"]
    tol: Finite = Field(ge=0)


class Relative(_Strict):
    """``|measured - paper_value| <= rtol * |paper_value|``."""

    type: Literal["relative"]
    rtol: Finite = Field(gt=0)


class Interval(_Strict):
    """``lo <= measured <= hi``; a missing end is unbounded."""

    type: Literal["interval"]
    lo: NotNaN | None = None
    hi: NotNaN | None = None

    @model_validator(mode="after")
    def _ends(self):
        if self.lo is None and self.hi is None:
            raise ValueError("tolerance.type = 'interval' needs lo, hi or both")
        if self.lo is not None and self.hi is not None and not self.lo <= self.hi:
            raise ValueError(f"tolerance.lo = {self.lo} must be <= tolerance.hi = {self.hi}")
        return self


class Compare(_Strict):
    """``measured OP factor * other``; ``other`` is ``metric`` (on ``run``, default: the
    check's run) or the constant ``value``."""

    type: Literal["compare"]
    op: Op
    metric: str | None = Field(default=None, min_length=1)
    run: str | None = None
    value: NotNaN | None = None
    factor: Finite = 1.0

    @model_validator(mode="after")
    def _other(self):
        if (self.metric is None) == (self.value is None):
            raise ValueError("tolerance.type = 'compare' needs exactly one of tolerance.metric and tolerance.value")
        if self.value is not None and self.run is not None:
            raise ValueError("tolerance.run only goes with tolerance.metric")
        return self


Tolerance = Annotated[Absolute | Relative | Interval | Compare, Field(discriminator="type")]


class Check(_Strict):
    """One measured quantity of a claim and its tolerance."""

    metric: str = Field(min_length=1)
    run: str = ""
    label: str = ""
    unit: str = ""
    paper_value: Finite | list[Finite] | None = None
    tolerance: Tolerance | None = None

    @model_validator(mode="after")
    def _paper_value(self):
        if isinstance(self.tolerance, Absolute | Relative) and self.paper_value is None:
            raise ValueError(f"tolerance.type = {self.tolerance.type!r} needs paper_value (the printed number) on the check")
        if isinstance(self.tolerance, Relative) and any(v == 0 for v in _as_list(self.paper_value)):
            raise ValueError("tolerance.type = 'relative' needs a nonzero paper_value")
        return self


def _as_list(v) -> list[float]:
    return [] if v is None else (list(v) if isinstance(v, list) else [v])


class Claim(_Strict):
    """A claim of the paper: what it says, its printed value, the checks that measure it."""

    id: str = Field(min_length=1)
    text: str = Field(min_length=1)
    source: str = ""
    paper_value: str = ""
    tolerance: str = ""
    expect: Expect = "hold"
    combine: Literal["all", "any"] = "all"
    checks: list[Check] = Field(default_factory=list)
    note: str = ""

    @model_validator(mode="after")
    def _checks(self):
        evaluated = [c for c in self.checks if c.tolerance is not None]
        if self.expect == "not_reproducible" and evaluated:
            raise ValueError(f"claim {self.id}: expect = 'not_reproducible' takes checks without tolerance (shown, not evaluated)")
        if self.expect != "not_reproducible" and not evaluated:
            raise ValueError(f"claim {self.id}: expect = {self.expect!r} needs at least one check with a tolerance (claims.checks)")
        return self
