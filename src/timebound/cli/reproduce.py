"""``timebound reproduce``: reproduce papers (figures, NetCDF results, metrics and claims)."""

from __future__ import annotations

import time
from pathlib import Path

from ..outputs import check_output_dir
from ._common import EXIT_HELP, add_plugin_option, input_error, positive_int


def add_parser(sub) -> None:
    p = sub.add_parser("reproduce", help="reproduce papers: figures, NetCDF results, metrics and claims tables", **EXIT_HELP)
    p.add_argument("papers", nargs="*", help="paper ids (default: every registered paper)")
    p.add_argument("--out", default="out", help="output folder (default: out/)")
    p.add_argument("--fast", action="store_true", help="coarser steps where a paper allows it (for smoke tests)")
    p.add_argument("--include-demo", action="store_true", help="also run the demo scenario")
    p.add_argument("--claims", action="store_true",
                   help="print every claim's table (default: one headline per paper and the regressions; every claim "
                        "is in out/<paper>/report.md and claims.csv)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars (they show only on a terminal anyway)")
    p.add_argument("--jobs", type=positive_int, default=1, metavar="N",
                   help="reproduce up to N papers side by side in worker processes (default 1; make reproduce uses 2)")
    add_plugin_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from rich.console import Console

    from ..papers import all_papers, get_paper
    from ..verify.runner import VerifyError
    from ..report import update_index

    console = Console()
    ids = args.papers or [p.id for p in all_papers() if p.id != "demo" or args.include_demo or len(all_papers()) == 1]
    try:
        papers = [get_paper(pid) for pid in ids]
    except KeyError as exc:
        return input_error(exc.args[0])
    out = Path(args.out)
    check_output_dir(out)
    regressions = 0
    start = time.perf_counter()
    try:
        for paper, report in run_papers_with_progress(papers, out, args, console):
            regressions += _show(console, paper, report, out, args)
    except VerifyError as exc:  # a paper's verify folder written by another process: nothing of it is lost
        return input_error(exc)
    wall = time.perf_counter() - start
    index = update_index(out)
    console.print(f"wrote {index} ({wall:.1f} s); regressions: {regressions}")
    return 1 if regressions else 0


def _show(console, paper, report, out: Path, args) -> int:
    """Print a paper's headline and its regressions (every claim with ``--claims``); the number
    of regressions."""
    from rich.markup import escape
    from rich.table import Table

    console.print(f"[bold]{escape(paper.id)}[/bold] ({report.wall_time_s:.1f} s{', fast mode' if args.fast else ''}): "
                  f"{escape(report.headline)}; report: {escape(str(out / paper.id / 'report.md'))}")
    shown = report.claims if args.claims else report.regressions
    if shown:
        table = Table(title=f"{paper.id}: {'every claim' if args.claims else 'regressions (claims expected to hold that failed)'}")
        for col in ("claim", "paper", "measured", "verdict"):
            table.add_column(col)
        for c in shown:
            colour = {"pass": "green", "fail": "red"}.get(c.verdict, "yellow")
            table.add_row(escape(c.id), escape(c.paper_value), escape(c.measured), f"[{colour}]{escape(c.shown_verdict)}[/{colour}]")
        console.print(table)
    return len(report.regressions)


def run_papers_with_progress(papers, out: Path, args, console):
    """``(paper, report)`` per paper, under a progress display (one line for the papers, one
    for the simulations of the current paper, named by case) unless --no-progress or not a
    terminal."""
    from .. import progressbar
    from ..papers import run_paper

    with progressbar.display(False if args.no_progress else None):
        with progressbar.job("papers", total=len(papers)) as overall:
            if getattr(args, "jobs", 1) > 1 and len(papers) > 1:
                from .reproduce_jobs import run_papers_parallel

                console.print(f"[bold]reproducing[/bold] {', '.join(p.id for p in papers)} in {args.jobs} processes")
                for paper, report in run_papers_parallel(papers, out, jobs=args.jobs, fast=args.fast, plugins=args.plugin):
                    overall.advance(1)
                    yield paper, report
                return
            for paper in papers:
                console.print(f"[bold]reproducing[/bold] {paper.id}: {paper.title}")
                with progressbar.job(paper.id, total=None, counts=True):
                    report = run_paper(paper.id, out / paper.id, fast=args.fast)
                overall.advance(1)
                yield paper, report
