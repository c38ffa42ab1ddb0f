"""``timebound verify``: Monte Carlo check of settling-time bounds over initial conditions and
disturbances (:mod:`timebound.verify`)."""

from __future__ import annotations

from pathlib import Path

from ..outputs import check_output_dir, check_output_file
from ._common import EXIT_HELP, add_job_options, add_plugin_option, input_error


def add_parser(sub) -> None:
    p = sub.add_parser("verify", help="Monte Carlo check of settling-time bounds over initial conditions and disturbances", **EXIT_HELP)
    p.add_argument(
        "campaigns",
        nargs="*",
        help="packaged campaign name, group (e.g. 'reviewers': the settling-time-vs-||x0|| figure of the "
        "finite-, fixed- and predefined-time designs), campaign TOML file, or scenario (id or path)",
    )
    p.add_argument("--out", default="out/verify", help="output folder; one subfolder per campaign (default: out/verify)")
    p.add_argument("--runs", type=int, help="number of runs (overrides the campaign)")
    p.add_argument("--seed", type=int, help="campaign seed (overrides the campaign)")
    p.add_argument("--chunk-size", type=int, help="runs per compiled chunk (overrides the campaign)")
    p.add_argument("--band", type=float, help="settling band (overrides the campaign)")
    p.add_argument("--replay", type=int, metavar="K", help="re-run run K alone with full trajectories (NetCDF + plot)")
    add_job_options(p, what="chunks", progress="progress bar")
    p.add_argument("--figure", help="path of the settling-time-vs-norm figure (default: OUT/settling_vs_x0.png)")
    p.add_argument("--list", action="store_true", help="list the packaged campaigns")
    add_plugin_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from rich.console import Console
    from rich.table import Table

    from ..scenarios import ScenarioError
    from ..verify import campaign_names, group_names, replay_run, resolve_campaigns, run_verify, settling_vs_norm_figure
    from ..verify._cli import executor_from_options, print_replay
    from ..verify.explain import CAUSE_LABELS
    from ..verify.runner import VerifyError, timing_lines
    from ..verify.spec import VerifySpecError
    from ..verify.verdict import judge, worst_exit_code

    console = Console(stderr=False)
    if args.list:
        for name in campaign_names():
            print(name)
        for name, members in group_names().items():
            print(f"{name} (group: {' '.join(members)})")
        return 0
    if not args.campaigns:
        return input_error("give a campaign name, a campaign TOML or a scenario (or --list)")
    changes = {"runs": args.runs, "seed": args.seed, "chunk_size": args.chunk_size, "band": args.band}
    try:
        campaigns = resolve_campaigns(args.campaigns, **changes)
    except (ScenarioError, VerifySpecError) as exc:
        return input_error(exc)
    out = Path(args.out)
    check_output_dir(out)
    for camp in campaigns:
        check_output_dir(out / camp.spec.name)
    if args.figure:
        check_output_file(args.figure)
    if args.replay is not None:
        if len(campaigns) != 1:
            return input_error("--replay needs exactly one campaign")
        camp = campaigns[0]
        return print_replay(console, lambda: replay_run(camp, args.replay, out / camp.spec.name), args.replay, out / camp.spec.name)
    panels, codes = [], []
    with executor_from_options(args) as executor:
        for camp in campaigns:
            try:
                res = run_verify(camp, out / camp.spec.name, executor=executor, progress=not args.no_progress, console=console, fresh=args.fresh)
            except VerifyError as exc:
                return input_error(exc)
            df = res.summary
            for chunk, reason in res.chunks_rejected:
                console.print(f"  [yellow]recomputed chunk {chunk}[/yellow]: the file on disk failed its check ({reason})")
            console.print(f"[bold]{camp.spec.name}[/bold]: {len(df)} runs")
            for line in timing_lines(res.timing, len(res.chunks_computed), len(res.chunks_reused)):
                console.print(f"  {line}")
            table = Table()
            table.add_column("verdict")
            table.add_column("runs", justify="right")
            for k, v in res.counts().items():
                table.add_row(k, str(v))
            console.print(table)
            causes = df.loc[df["verdict"] == "violation", "cause"].value_counts()
            for k, v in causes.items():
                console.print(f"  violations diagnosed as {CAUSE_LABELS.get(k, k)}: {v}")
            verdict = judge(df)
            console.print(f"  {verdict.line()}")
            codes.append(verdict.exit_code)
            console.print(f"  wrote {res.summary_path}")
            panels.append((camp.spec.description or camp.spec.name, df))
    fig_path = Path(args.figure) if args.figure else out / "settling_vs_x0"
    paths = settling_vs_norm_figure(panels, fig_path)
    console.print(f"wrote {paths[0]}")
    return worst_exit_code(codes)
