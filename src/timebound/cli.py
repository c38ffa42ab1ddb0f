"""The ``timebound`` command."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def _cmd_reproduce(args) -> int:
    from rich.console import Console
    from rich.table import Table

    from .papers import all_papers, get_paper, run_paper
    from .report.paper_report import write_text_atomic

    console = Console()
    ids = args.papers or [p.id for p in all_papers() if p.id != "demo" or args.include_demo or len(all_papers()) == 1]
    try:
        papers = [get_paper(pid) for pid in ids]
    except KeyError as exc:
        console.print(f"[red]error:[/red] {exc.args[0]}")
        return 2
    out = Path(args.out)
    index = ["# timebound reproduction index\n", "| paper | claim | paper value | measured | verdict |", "|---|---|---|---|---|"]
    regressions = 0
    figure_sections: list[str] = []
    start = time.perf_counter()
    for paper in papers:
        console.print(f"[bold]reproducing[/bold] {paper.id}: {paper.title}")
        report = run_paper(paper.id, out / paper.id, fast=args.fast)
        regressions += len(report.regressions)
        table = Table(title=f"{paper.id} ({report.wall_time_s:.1f} s)")
        for col in ("claim", "paper", "measured", "verdict"):
            table.add_column(col)
        for c in report.claims:
            colour = {"pass": "green", "fail": "red"}.get(c.verdict, "yellow")
            table.add_row(c.id, c.paper_value, c.measured, f"[{colour}]{c.verdict}[/{colour}]")
            cell = lambda s: str(s).replace("|", "\\|")  # noqa: E731
            index.append(f"| [{paper.id}]({paper.id}/report.md) | {c.id} | {cell(c.paper_value)} | {cell(c.measured)} | {c.verdict} |")
        console.print(table)
        pngs = [Path(f) for f in report.figures if Path(f).suffix == ".png"]
        figure_sections.append(f"\n## {paper.id}: {paper.title}\n\n{paper.citation}\n\nWall time {report.wall_time_s:.1f} s; [report]({paper.id}/report.md).\n")
        figure_sections += [f"![{f.stem}]({f.relative_to(out).as_posix() if f.is_relative_to(out) else f})" for f in pngs]
    wall = time.perf_counter() - start
    index.append(f"\nTotal wall time: {wall:.1f} s. Regressions (claims expected to hold that failed): {regressions}.\n")
    index += figure_sections
    write_text_atomic(out / "index.md", "\n".join(index))
    console.print(f"wrote {out / 'index.md'} ({wall:.1f} s); regressions: {regressions}")
    return 1 if regressions else 0


def _cmd_scenarios(args) -> int:
    from .scenarios import packaged_scenarios

    for name in packaged_scenarios():
        print(name)
    return 0


def _cmd_simulate(args) -> int:
    from .scenarios import ScenarioError, load_scenario
    from .sim import simulate

    try:
        scen = load_scenario(args.scenario)
        if args.case:
            scen = scen.case(args.case)
        system, x0, cfg = scen.build()
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    res = simulate(system, x0, cfg, name=scen.id)
    path = res.save(Path(args.out))
    print(f"{scen.id}: status={res.status}, peak |u|={res.u_peak.tolist()}; wrote {path}")
    return 0 if res.ok else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="timebound", description="Robust tracking control with settling-time guarantees.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("reproduce", help="reproduce papers: figures, NetCDF results, metrics and claims tables")
    p.add_argument("papers", nargs="*", help="paper ids (default: every registered paper)")
    p.add_argument("--out", default="out", help="output folder (default: out/)")
    p.add_argument("--fast", action="store_true", help="coarser steps where a paper allows it (for smoke tests)")
    p.add_argument("--include-demo", action="store_true", help="also run the demo scenario")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("scenarios", help="list packaged scenario files")
    p.set_defaults(func=_cmd_scenarios)

    p = sub.add_parser("simulate", help="simulate one scenario (file or packaged id) and save NetCDF")
    p.add_argument("scenario", help="path to a .toml file or a packaged id such as demo/computed_torque")
    p.add_argument("--case", help="case name within the scenario")
    p.add_argument("--out", default="out/run.nc", help="NetCDF output path")
    p.set_defaults(func=_cmd_simulate)
    return parser


def main(argv: list[str] | None = None) -> int:
    from . import _config  # noqa: F401

    parser = build_parser()
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
