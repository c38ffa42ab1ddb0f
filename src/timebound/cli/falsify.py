"""``timebound falsify``: search a verify campaign's space for its worst case
(:mod:`timebound.verify.falsify`)."""

from __future__ import annotations

from pathlib import Path

from ._common import EXIT_HELP, add_job_options, add_plugin_option, input_error


def add_parser(sub) -> None:
    p = sub.add_parser("falsify", help="search a verify campaign's space for the worst case (CMA-ES, gradient, uniform)", **EXIT_HELP)
    p.add_argument("campaign", nargs="?", help="known-answer problem (see --list), packaged campaign, campaign TOML, or scenario")
    p.add_argument("--searcher", choices=["portfolio", "cmaes", "sobol", "gradient", "uniform"], default="portfolio",
                   help="search method (default: portfolio = Sobol design, IPOP-CMA-ES and a share of exploration)")
    p.add_argument("--budget", type=int, default=1000, help="maximum number of simulations (default: 1000)")
    p.add_argument("--batch", type=int, default=16, help="candidates per generation, one compiled batch (default: 16)")
    p.add_argument("--seed", type=int, default=0, help="searcher seed (default: 0)")
    p.add_argument("--band", type=float, help="settling band (overrides the campaign)")
    p.add_argument("--assume", action="append", metavar="HYPOTHESIS",
                   help="treat the theorem's hypothesis whose name contains this as holding (the claim under test skips it); repeatable")
    p.add_argument("--no-stop", action="store_true", help="use the whole budget instead of stopping at the first violation")
    p.add_argument("--out", default="out/falsify", help="output folder; OUT/CAMPAIGN/SEARCHER (default: out/falsify)")
    p.add_argument("--replay", type=int, metavar="K", help="re-run candidate K alone with full trajectories (NetCDF + plot)")
    add_job_options(p, what="batches", progress="per-generation lines")
    p.add_argument("--list", action="store_true", help="list the known-answer problems and packaged campaigns")
    add_plugin_option(p)
    p.set_defaults(func=run)


def _replay_command(args, settings) -> str:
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


def run(args) -> int:
    """Exit status from :mod:`timebound.verify.verdict` (0 held, 1 violated, 4 vacuous,
    5 inconclusive), 2 bad input."""
    from rich.console import Console
    from rich.markup import escape

    from ..outputs import check_output_dir
    from ..scenarios import ScenarioError
    from ..verify._cli import executor_from_options, print_replay
    from ..verify.falsify import FalsifySettings, SearchSpace, replay_candidate, run_falsify
    from ..verify.falsify_problems import check_assume, list_problems, resolve_problem
    from ..verify.runner import VerifyError
    from ..verify.spec import VerifySpecError

    console = Console()
    if args.list:
        for line in list_problems():
            print(line)
        return 0
    if not args.campaign:
        return input_error("give a problem or campaign name, a campaign TOML or a scenario (or --list)")
    try:
        camp, assume = resolve_problem(args.campaign, band=args.band)
        settings = FalsifySettings(
            searcher=args.searcher, budget=args.budget, batch=args.batch, seed=args.seed,
            assume=tuple(args.assume) if args.assume else tuple(assume), stop_on_violation=not args.no_stop,
        )
        space = SearchSpace(camp)
        check_assume(camp, space, settings.assume)
    except (ScenarioError, VerifySpecError, VerifyError, ValueError) as exc:
        return input_error(exc)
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
            return input_error(exc)
    v = o.verdict
    console.print(f"[bold]{camp.spec.name}[/bold] ({settings.searcher}): {o.sims_used} simulations, "
                  f"{v.checked} with an applicable bound, best score {o.best['score']:.6g}")
    if o.counterexample is not None:
        from ..verify.explain import CAUSE_LABELS

        ce = o.counterexample
        console.print(f"  violation after {o.sims_to_counterexample} simulations: candidate {int(ce['candidate'])}; "
                      f"diagnosed cause {CAUSE_LABELS.get(ce['cause'], ce['cause']) or 'not analysed'}: {escape(str(ce['explanation']))}")
        console.print(f"  replay: {escape(o.replay_hint.format(K=int(ce['candidate'])))}")
    elif v.checked:
        console.print("  no counterexample within the budget")
    console.print(f"  {escape(v.line())}")
    console.print(f"  wrote {out / 'results.parquet'} and {out / 'report.md'}")
    return o.exit_code
