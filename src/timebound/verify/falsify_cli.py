"""The ``timebound falsify`` command: how its argument becomes a problem, ``--list``,
``--assume`` checked against the theorem's hypotheses, the replay command, and the exit code
from the search's verdict (:mod:`timebound.verify.verdict`). The parser is in :mod:`timebound.cli`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .campaign import Campaign
from .falsify import FalsifySettings, SearchSpace, replay_candidate, run_falsify
from .runner import VerifyError

__all__ = ["resolve_problem", "list_problems", "check_assume", "cli_falsify"]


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


def _replay_command(args, settings: FalsifySettings) -> str:
    """The command that replays candidate ``{K}`` of this search (the argument as given: a
    campaign file's path works)."""
    import shlex

    parts = ["timebound", "falsify", args.campaign, "--searcher", settings.searcher, "--seed", str(settings.seed),
             "--out", str(args.out)]
    if args.band is not None:
        parts += ["--band", repr(args.band)]
    for m in getattr(args, "plugin", None) or []:
        parts += ["--plugin", m]
    return " ".join(shlex.quote(x) for x in parts).replace("{", "{{").replace("}", "}}") + " --replay {K}"


def cli_falsify(args) -> int:
    """The ``timebound falsify`` subcommand (parser in :mod:`timebound.cli`); exit status from
    :mod:`timebound.verify.verdict` (0 held, 1 violated, 4 vacuous, 5 inconclusive, 2 bad input)."""
    from rich.console import Console
    from rich.markup import escape

    from ..scenarios import ScenarioError
    from .._io import check_output_dir
    from ._cli import executor_from_options, print_replay
    from .spec import VerifySpecError

    console = Console()
    if args.list:
        for line in list_problems():
            print(line)
        return 0
    if not args.campaign:
        console.print("[red]error:[/red] give a problem or campaign name, a campaign TOML or a scenario (or --list)")
        return 2
    try:
        camp, assume = resolve_problem(args.campaign, band=args.band)
        settings = FalsifySettings(
            searcher=args.searcher, budget=args.budget, batch=args.batch, seed=args.seed,
            assume=tuple(args.assume) if args.assume else tuple(assume), stop_on_violation=not args.no_stop,
        )
        space = SearchSpace(camp)
        check_assume(camp, space, settings.assume)
    except (ScenarioError, VerifySpecError, VerifyError, ValueError) as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        return 2
    out = Path(args.out) / camp.spec.name / settings.searcher
    check_output_dir(out)
    if args.replay is not None:
        return print_replay(console, lambda: replay_candidate(camp, out, args.replay), args.replay, out, errors=(ValueError, FileNotFoundError))

    def progress(gen, sims, best):
        if not args.no_progress:
            console.print(f"  batch {gen}: {sims} simulations, best score {best:.5g}")

    with executor_from_options(args) as executor:
        try:
            o = run_falsify(camp, out, settings, executor=executor, fresh=args.fresh, progress=progress,
                            replay_hint=_replay_command(args, settings))
        except VerifyError as exc:
            console.print(f"[red]error:[/red] {escape(str(exc))}")
            return 2
    v = o.verdict
    console.print(f"[bold]{camp.spec.name}[/bold] ({settings.searcher}): {o.sims_used} simulations, "
                  f"{v.checked} with an applicable bound, best score {o.best['score']:.6g}")
    if o.counterexample is not None:
        from .explain import CAUSE_LABELS

        ce = o.counterexample
        console.print(f"  violation after {o.sims_to_counterexample} simulations: candidate {int(ce['candidate'])}; "
                      f"diagnosed cause {CAUSE_LABELS.get(ce['cause'], ce['cause']) or 'not analysed'}: {escape(str(ce['explanation']))}")
        console.print(f"  replay: {escape(o.replay_hint.format(K=int(ce['candidate'])))}")
    elif v.checked:
        console.print("  no counterexample within the budget")
    console.print(f"  {escape(v.line())}")
    console.print(f"  wrote {out / 'results.parquet'} and {out / 'report.md'}")
    return o.exit_code
