"""The ``timebound`` command."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ._io import OutputPathError, check_output_dir, check_output_file

# Exit codes of every subcommand (documented in --help and the README).
EXIT_OK = 0  # done, and every run / claim / bound as expected
EXIT_FAILED = 1  # done, but a run failed (diverged, non-finite, left its domain), a claim regressed or a bound was violated
EXIT_USAGE = 2  # bad command line or bad input (scenario, campaign, paper id): nothing was computed
EXIT_OUTPUT = 3  # the output location cannot be written (checked before computing), or writing failed

EXIT_VACUOUS = 4  # verify / falsify: nothing was checked (the bound applies to no run)
EXIT_INCONCLUSIVE = 5  # verify / falsify: no violation, but a checked run could not be decided

EXIT_CODES_HELP = """exit codes:
  0  done; every run ok, every claim as expected; verify/falsify: at least one run was
     checked and every checked run held its bound
  1  done, but a run failed (diverged, non-finite, left its domain), a claim expected to
     hold failed, or a bound was violated (whatever the violation's diagnosed cause)
  2  bad command line or bad input (scenario file, campaign, paper id), or saved signals
     larger than the memory limit ($TIMEBOUND_MAX_OUTPUT_BYTES); nothing computed
  3  the output location cannot be written (checked before any computing: read-only
     folder, a parent that is a file, a folder given as a file path), or a write failed
  4  verify/falsify: vacuous -- nothing was checked (no run had an applicable bound)
  5  verify/falsify: inconclusive -- no violation, but a checked run was not decided
"""


def _output_error(exc: OSError) -> int:
    if isinstance(exc, OutputPathError):
        print(f"error: {exc}", file=sys.stderr)
    else:
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"error: I/O error on{where}: {exc.strerror or exc}", file=sys.stderr)
    return EXIT_OUTPUT


def _cmd_reproduce(args) -> int:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from .papers import all_papers, get_paper
    from .report import update_index

    console = Console()
    ids = args.papers or [p.id for p in all_papers() if p.id != "demo" or args.include_demo or len(all_papers()) == 1]
    try:
        papers = [get_paper(pid) for pid in ids]
    except KeyError as exc:
        console.print(f"[red]error:[/red] {exc.args[0]}")
        return 2
    out = Path(args.out)
    check_output_dir(out)
    regressions = 0
    start = time.perf_counter()
    for paper, report in _run_papers_with_progress(papers, out, args, console):
        regressions += len(report.regressions)
        table = Table(title=f"{paper.id} ({report.wall_time_s:.1f} s{', fast mode' if args.fast else ''}): {report.headline}")
        for col in ("claim", "paper", "measured", "verdict"):
            table.add_column(col)
        for c in report.claims:
            colour = {"pass": "green", "fail": "red"}.get(c.verdict, "yellow")
            table.add_row(escape(c.id), escape(c.paper_value), escape(c.measured), f"[{colour}]{escape(c.shown_verdict)}[/{colour}]")
        console.print(table)
    wall = time.perf_counter() - start
    index = update_index(out)
    console.print(f"wrote {index} ({wall:.1f} s); regressions: {regressions}")
    return 1 if regressions else 0


def _run_papers_with_progress(papers, out: Path, args, console):
    """``(paper, report)`` per paper, under a progress display (one line for the papers, one
    for the simulations of the current paper, named by case) unless --no-progress or not a
    terminal."""
    from . import _progress
    from .papers import run_paper

    with _progress.display(False if args.no_progress else None):
        with _progress.job("papers", total=len(papers)) as overall:
            if getattr(args, "jobs", 1) > 1 and len(papers) > 1:
                from ._reproduce_jobs import run_papers_parallel

                console.print(f"[bold]reproducing[/bold] {', '.join(p.id for p in papers)} in {args.jobs} processes")
                for paper, report in run_papers_parallel(papers, out, jobs=args.jobs, fast=args.fast, plugins=args.plugin):
                    overall.advance(1)
                    yield paper, report
                return
            for paper in papers:
                console.print(f"[bold]reproducing[/bold] {paper.id}: {paper.title}")
                with _progress.job(paper.id, total=None, counts=True):
                    report = run_paper(paper.id, out / paper.id, fast=args.fast)
                overall.advance(1)
                yield paper, report


def _cmd_scenarios(args) -> int:
    from .scenarios.files import packaged_scenarios  # imports no block and no JAX

    for name in packaged_scenarios():
        print(name)
    return 0


def _cmd_blocks(args) -> int:
    from .scenarios.catalogue import blocks_command

    return blocks_command(args.names, as_json=args.json)


def _cmd_simulate(args) -> int:
    from .scenarios import ScenarioError, load_scenario
    from .sim import OutputTooLarge, simulate

    try:
        scen = load_scenario(args.scenario)
        if args.case:
            scen = scen.case(args.case)
        if args.t1 is not None:
            scen = scen.with_overrides({"simulation.t1": args.t1}, where="--t1")
        system, x0, cfg = scen.build()
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    check_output_file(args.out)
    try:
        res = simulate(system, x0, cfg, name=scen.id)
    except OutputTooLarge as exc:  # refused before any computing
        print(f"error: {exc}", file=sys.stderr)
        return 2
    path = res.save(Path(args.out))
    print(f"{scen.id}: status={res.status}, peak |u|={res.u_peak.tolist()}; wrote {path}")
    return 0 if res.ok else 1


def _cmd_verify(args) -> int:
    """``timebound verify``: Monte Carlo check of settling-time bounds."""
    from rich.console import Console
    from rich.table import Table

    from .scenarios import ScenarioError
    from .verify import campaign_names, group_names, replay_run, resolve_campaigns, run_verify, settling_vs_norm_figure
    from .verify._cli import executor_from_options, print_replay
    from .verify.explain import CAUSE_LABELS
    from .verify.runner import VerifyError
    from .verify.spec import VerifySpecError
    from .verify.verdict import judge, worst_exit_code

    console = Console(stderr=False)
    if args.list:
        for name in campaign_names():
            print(name)
        for name, members in group_names().items():
            print(f"{name} (group: {' '.join(members)})")
        return 0
    if not args.campaigns:
        console.print("[red]error:[/red] give a campaign name, a campaign TOML or a scenario (or --list)")
        return 2
    changes = {"runs": args.runs, "seed": args.seed, "chunk_size": args.chunk_size, "band": args.band}
    try:
        campaigns = resolve_campaigns(args.campaigns, **changes)
    except (ScenarioError, VerifySpecError) as exc:
        console.print(f"[red]error:[/red] {exc}")
        return 2
    out = Path(args.out)
    check_output_dir(out)
    for camp in campaigns:
        check_output_dir(out / camp.spec.name)
    if args.figure:
        check_output_file(args.figure)
    if args.replay is not None:
        if len(campaigns) != 1:
            console.print("[red]error:[/red] --replay needs exactly one campaign")
            return 2
        camp = campaigns[0]
        return print_replay(console, lambda: replay_run(camp, args.replay, out / camp.spec.name), args.replay, out / camp.spec.name)
    panels, codes = [], []
    with executor_from_options(args) as executor:
        for camp in campaigns:
            try:
                res = run_verify(camp, out / camp.spec.name, executor=executor, progress=not args.no_progress, console=console, fresh=args.fresh)
            except VerifyError as exc:
                console.print(f"[red]error:[/red] {exc}")
                return 2
            df = res.summary
            for chunk, reason in res.chunks_rejected:
                console.print(f"  [yellow]recomputed chunk {chunk}[/yellow]: the file on disk failed its check ({reason})")
            console.print(
                f"[bold]{camp.spec.name}[/bold]: {len(df)} runs ({len(res.chunks_computed)} chunks computed, "
                f"{len(res.chunks_reused)} reused from disk, {res.wall_s:.1f} s)"
            )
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


def _cmd_tune(args) -> int:
    """``timebound tune``: gain search inside the theorems (handler in :mod:`timebound.tune.cli`)."""
    from .tune.cli import cmd_tune

    return cmd_tune(args)


def _cmd_falsify(args) -> int:
    """``timebound falsify``: search a campaign's space for its worst case (timebound.verify.falsify)."""
    from .verify.falsify_cli import cli_falsify

    return cli_falsify(args)


_EXIT_HELP = {"epilog": EXIT_CODES_HELP, "formatter_class": argparse.RawDescriptionHelpFormatter}


def _cmd_export(args) -> int:
    from .export.cli import run

    return run(args)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= 1")
    return value


def _add_plugin_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import MODULE first (a module name, looked for in the current directory first, or a .py path), so that "
        "its @timebound.scenarios.register_block types can be used; repeatable",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="timebound",
        description="Robust tracking control with settling-time guarantees.",
        **_EXIT_HELP,
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("reproduce", help="reproduce papers: figures, NetCDF results, metrics and claims tables", **_EXIT_HELP)
    p.add_argument("papers", nargs="*", help="paper ids (default: every registered paper)")
    p.add_argument("--out", default="out", help="output folder (default: out/)")
    p.add_argument("--fast", action="store_true", help="coarser steps where a paper allows it (for smoke tests)")
    p.add_argument("--include-demo", action="store_true", help="also run the demo scenario")
    p.add_argument("--no-progress", action="store_true", help="no progress bars (they show only on a terminal anyway)")
    p.add_argument("--jobs", type=_positive_int, default=1, metavar="N",
                   help="reproduce up to N papers side by side in worker processes (default 1; make reproduce uses 2)")
    _add_plugin_option(p)
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("scenarios", help="list packaged scenario files")
    _add_plugin_option(p)
    p.set_defaults(func=_cmd_scenarios)

    p = sub.add_parser("blocks", help="list the block types a scenario file can name, with their parameters (docs/blocks.md)")
    p.add_argument("names", nargs="*", metavar="[KIND] [TYPE]", help="a kind (plant, controller, ...), a type, or both (default: every block type)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    _add_plugin_option(p)
    p.set_defaults(func=_cmd_blocks)

    p = sub.add_parser("simulate", help="simulate one scenario (file or packaged id) and save NetCDF", **_EXIT_HELP)
    p.add_argument("scenario", help="path to a .toml file or a packaged id such as demo/computed_torque")
    p.add_argument("--case", help="case name within the scenario")
    p.add_argument("--out", default="out/run.nc", help="NetCDF output path")
    p.add_argument("--t1", type=float, help="final time in s (overrides [simulation] t1; a multiple of Ts * save_every)")
    _add_plugin_option(p)
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("verify", help="Monte Carlo check of settling-time bounds over initial conditions and disturbances", **_EXIT_HELP)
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
    p.add_argument("--executor", choices=["inprocess", "ray"], default="inprocess", help="where chunks run (default: this process)")
    p.add_argument("--ray-address", help="address of a running Ray cluster (default: start a local one)")
    p.add_argument("--fresh", action="store_true", help="discard earlier results in the output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--figure", help="path of the settling-time-vs-norm figure (default: OUT/settling_vs_x0.png)")
    p.add_argument("--list", action="store_true", help="list the packaged campaigns")
    _add_plugin_option(p)
    p.set_defaults(func=_cmd_verify)

    p = sub.add_parser("tune", help="search gains inside a theorem's conditions (Optuna; --executor ray), then verify them", **_EXIT_HELP)
    p.add_argument("spec", help="study TOML file (see README: timebound tune)")
    p.add_argument("--out", help="output folder (default: out/tune/NAME); the SQLite study there resumes")
    p.add_argument("--trials", type=int, help="total number of trials (overrides [budget] trials; a resumed study is extended)")
    p.add_argument("--seed", type=int, help="study seed (overrides the spec)")
    p.add_argument("--executor", choices=["local", "ray"], default="local", help="where trials are evaluated (default: this process)")
    p.add_argument("--ray-address", help="address of a running Ray cluster (default: start a local one)")
    p.add_argument("--fresh", action="store_true", help="discard an earlier study in the output folder")
    p.add_argument("--no-verify", action="store_true", help="skip the verify campaign on the chosen gains")
    p.add_argument("--no-progress", action="store_true", help="no progress lines")
    _add_plugin_option(p)
    p.set_defaults(func=_cmd_tune)

    p = sub.add_parser("export", help="write a scenario's controller and observer as a dependency-free C99 library", **_EXIT_HELP)
    p.add_argument("scenario", help="path to a .toml file or a packaged id such as zhao2010/case4")
    p.add_argument("--case", help="case name within the scenario")
    p.add_argument("--out", required=True, help="output folder for <name>.h, <name>.c and <name>.json")
    p.add_argument("--force", action="store_true", help="write into an existing, non-empty --out")
    p.add_argument("--params", choices=["compiled", "struct"], default="compiled", help="gains compiled in (default), or read from a <name>_params struct given to <name>_init")
    p.add_argument("--name", help="C prefix of every symbol (default: from the scenario id and case)")
    p.add_argument("--as-sampled", action="store_true", help="export the sampled (zero-order-hold) version of a continuous-mode scenario")
    _add_plugin_option(p)
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("falsify", help="search a verify campaign's space for the worst case (CMA-ES, gradient, uniform)", **_EXIT_HELP)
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
    p.add_argument("--executor", choices=["inprocess", "ray"], default="inprocess", help="where batches run (default: this process)")
    p.add_argument("--ray-address", help="address of a running Ray cluster (default: start a local one)")
    p.add_argument("--fresh", action="store_true", help="discard earlier results in the output folder")
    p.add_argument("--no-progress", action="store_true", help="no per-generation lines")
    p.add_argument("--list", action="store_true", help="list the known-answer problems and packaged campaigns")
    _add_plugin_option(p)
    p.set_defaults(func=_cmd_falsify)
    return parser


def main(argv: list[str] | None = None) -> int:
    # no JAX here: the modules a command imports load timebound._config (float64) themselves,
    # so that `timebound scenarios` and `--help` start quickly
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "plugin", None):
        from .scenarios import PluginError, load_plugins

        try:
            load_plugins(args.plugin, where="--plugin")
        except PluginError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_USAGE
    try:
        return int(args.func(args))
    except OSError as exc:  # an unwritable output (checked before computing) or a failed write
        return _output_error(exc)


if __name__ == "__main__":
    sys.exit(main())
