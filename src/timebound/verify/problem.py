"""A falsification problem with a known answer (:mod:`timebound.verify.known_answer`,
:mod:`timebound.verify.seed_cases`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

__all__ = ["KnownAnswer"]


@dataclass(frozen=True)
class KnownAnswer:
    """A falsification problem with its known answer: ``build()`` gives the campaign;
    ``worst_score`` is the true supremum of settling/bound over the space (closed form),
    ``planted`` says whether the claim is violated somewhere (then ``violating_fraction`` is
    the volume of the violating set under verify's sampling distribution), ``assume`` the
    hypotheses the claim under test skips, ``cause`` the violation cause the report should
    give."""

    name: str
    description: str
    build: Callable[[], object]  # () -> Campaign
    worst_score: float | None
    planted: bool
    violating_fraction: float | None = None
    assume: tuple[str, ...] = ()
    cause: str = "counterexample"
    notes: str = ""
    tags: tuple[str, ...] = field(default=())
