"""``timebound tune SPEC``: search gains inside a theorem's conditions, then verify them
(:mod:`timebound.tune`)."""

from __future__ import annotations

from pathlib import Path

from ..outputs import check_output_dir
from ._common import EXIT_HELP, add_job_options, add_plugin_option, input_error


def add_parser(sub) -> None:
    p = sub.add_parser("tune", help="search gains inside a theorem's conditions (Optuna; --executor ray), then verify them", **EXIT_HELP)
    p.add_argument("spec", help="study TOML file (see README: timebound tune)")
    p.add_argument("--out", help="output folder (default: out/tune/NAME); the SQLite study there resumes")
    p.add_argument("--trials", type=int, help="total number of trials (overrides [budget] trials; a resumed study is extended)")
    p.add_argument("--seed", type=int, help="study seed (overrides the spec)")
    add_job_options(p, what="trials", progress="progress lines")
    p.add_argument("--no-verify", action="store_true", help="skip the verify campaign on the chosen gains")
    add_plugin_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    """Run a study file; exit 0 when a feasible candidate was found and its verify campaign
    holds, 1 when the study is infeasible or verify finds a violation, 2 for a bad spec."""
    from rich.console import Console

    from ..tune.executors import RayExecutor
    from ..tune.spec import TuneSpecError, load_tune_spec
    from ..tune.study import TuneError, infeasible_message, run_tune
    from ..verify._cli import executor_from_options
    from ..verify.runner import VerifyError
    from ..verify.spec import VerifySpecError

    console = Console(stderr=False)
    try:
        spec = load_tune_spec(args.spec)
        changes = {k: v for k, v in (("seed", args.seed),) if v is not None}
        if args.trials is not None:
            changes["budget"] = spec.budget.model_dump() | {"trials": args.trials}
        if changes:
            spec = spec.with_(**changes)
    except TuneSpecError as exc:
        return input_error(exc)
    out = Path(args.out) if args.out else Path("out/tune") / spec.name
    check_output_dir(out)

    def progress(done, total):
        if not args.no_progress:
            console.print(f"  trial {done}/{total}", highlight=False)

    with executor_from_options(args, RayExecutor) as executor:
        try:
            outcome = run_tune(spec, out, executor=executor, fresh=args.fresh, verify=not args.no_verify, progress=progress)
        except (TuneSpecError, VerifySpecError, TuneError, VerifyError) as exc:
            return input_error(exc)
    console.print(f"[bold]{spec.name}[/bold]: {len(outcome.trials)} trials ({outcome.evaluated} evaluated now), {outcome.wall_s:.1f} s")
    if outcome.chosen is None:
        console.print(f"[red]infeasible:[/red] {infeasible_message(outcome)}")
        console.print(f"  wrote {outcome.files.get('report', out)}")
        return 1
    ev = outcome.trial(outcome.chosen).evaluation
    console.print("  gains: " + ", ".join(f"{k} = {v:.6g}" for k, v in ev.params.items()) + f" (trial {outcome.chosen})")
    console.print("  objectives: " + ", ".join(f"{o.label} = {v:.6g}" for o, v in zip(spec.objectives, ev.objectives)))
    active = outcome.active_constraints()
    console.print(f"  active constraints: {active if active else 'none'}")
    if outcome.verify_verdict is not None:
        console.print(f"  verify: {outcome.verify_verdict}")
    for key in ("scenario", "figure", "report"):
        console.print(f"  wrote {outcome.files[key]}")
    bad = outcome.verify_counts is not None and (outcome.verify_counts.get("violation", 0) or outcome.verify_counts.get("failed", 0))
    return 1 if bad else 0
