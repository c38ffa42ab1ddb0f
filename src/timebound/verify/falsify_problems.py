"""What ``timebound falsify`` searches: how a name becomes a problem (a known-answer problem or
a verify campaign), the list of problems it knows, and ``--assume`` checked against the
theorem's hypotheses before any simulation. The command itself is :mod:`timebound.cli.falsify`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .campaign import Campaign
from .falsify import FalsifySettings, SearchSpace, replay_candidate, run_falsify
from .runner import VerifyError

__all__ = ["resolve_problem", "list_problems", "check_assume"]


def resolve_problem(arg: str, **changes):
    """``(campaign, assume)`` for a ``timebound falsify`` argument: a known-answer problem
    (:mod:`timebound.verify.known_answer`, with the hypotheses its claim skips), else what
    ``timebound verify`` accepts (a packaged campaign, a campaign TOML or a scenario)."""
    from .campaigns import resolve_campaign
    from .known_answer import get_known_answer, known_answer_names

    if arg in known_answer_names():
        ka = get_known_answer(arg)
        camp = ka.build()
        changes = {k: v for k, v in changes.items() if v is not None}
        if changes:
            camp = Campaign(camp.spec.with_(**changes), camp.base_system, camp.nominal_x0, camp.config) if not camp.from_scenario \
                else Campaign.from_spec(camp.spec.with_(**changes))
        return camp, ka.assume
    return resolve_campaign(arg, **changes), ()


def list_problems() -> list[str]:
    """One line per problem ``timebound falsify`` knows by name."""
    from .campaigns import campaign_names
    from .known_answer import get_known_answer, known_answer_names

    lines = []
    for name in known_answer_names():
        ka = get_known_answer(name)
        worst = f"true worst score {ka.worst_score:.4g}" if ka.worst_score is not None else "worst case documented"
        lines.append(f"{name} (known answer: {'planted violation' if ka.planted else 'bound holds'}, {worst}): {ka.description}")
    for name in campaign_names():
        lines.append(f"{name} (packaged verify campaign)")
    return lines


def check_assume(campaign: Campaign, space: SearchSpace, assume) -> None:
    """Raise ``ValueError`` naming the theorem's hypotheses when a name of ``assume`` matches
    none of them (checked on the guarantee at the cube's centre, before any simulation)."""
    if not assume:
        return
    s = space.sample(np.full(space.dim, 0.5), 0, 0)
    g = campaign.bounds_for([s], s.x0[None, :])
    names = [h.name for h in g.hypotheses]
    for a in assume:
        if not any(a in n for n in names):
            raise ValueError(f"--assume {a!r}: matches no hypothesis of {g.theorem!r}; its hypotheses are: "
                             + "; ".join(repr(n) for n in names))
    g.assuming(assume)
