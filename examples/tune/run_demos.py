"""The three demonstrations of ``timebound tune`` (issue: gain design inside the theorems).

    PYTHONPATH=src python examples/tune/run_demos.py [zhao2010_case2 auv2019_bound12 wang2024_ftdo] [--out out/tune]

Each study runs from its TOML file next to this script (resumable: rerun to continue), then
the paper's own gains are evaluated by the same problem (same initial states, same metrics
and constraints) for comparison, and one summary line per study is printed and written to
OUT/demos.md and OUT/NAME/demo.json.

``--results`` then writes ``examples/tune/RESULTS.md`` from those ``demo.json`` files (every
number on that page comes from them); ``--results-only`` writes it from an earlier run's
OUT without running anything.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: the paper's gains, as gain label -> value, for the comparison row
PAPER = {
    "zhao2010_case2": {"K1": 1.8, "K2": 1.8, "alpha": 0.6},
    "auv2019_bound12": {"phi1": 4.0, "phi2": 8.0, "eta": 6.0},
    "wang2024_ftdo": {"mu4": 7.0, "mu3": 5.0},
}


def main(argv=None) -> int:
    from timebound.tune import Problem, load_tune_spec, run_tune

    ap = argparse.ArgumentParser()
    ap.add_argument("studies", nargs="*", default=list(PAPER))
    ap.add_argument("--out", default="out/tune")
    ap.add_argument("--no-verify", action="store_true")
    ap.add_argument("--results", action="store_true", help="write examples/tune/RESULTS.md from OUT/NAME/demo.json afterwards")
    ap.add_argument("--results-only", action="store_true", help="only write RESULTS.md from an earlier run's OUT")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.results_only:
        return write_results(out, args.studies)
    lines = []
    for name in args.studies:
        spec = load_tune_spec(HERE / f"{name}.toml")
        t = time.perf_counter()
        problem = Problem(spec)
        res = run_tune(spec, out / name, problem=problem, verify=not args.no_verify)
        wall = time.perf_counter() - t
        paper = problem.evaluate(PAPER[name])
        row = {"study": name, "wall_s": round(wall, 1), "trials": len(res.trials),
               "feasible": sum(r.evaluation.feasible for r in res.trials), "front": list(res.front)}
        if res.chosen is not None:
            ev = res.trial(res.chosen).evaluation
            row |= {"chosen": res.chosen, "gains": ev.params, "objectives": dict(zip([o.label for o in spec.objectives], ev.objectives)),
                    "constraints": {c.label: [c.measured, c.limit, c.satisfied] for c in ev.constraints},
                    "active": res.active_constraints(), "verify": res.verify_verdict, "verify_counts": res.verify_counts}
        else:
            row |= {"closest": res.closest, "binding": res.binding}
        row["paper"] = {"gains": paper.params, "objectives": dict(zip([o.label for o in spec.objectives], paper.objectives)),
                        "feasible": paper.feasible,
                        "constraints": {c.label: [c.measured, c.limit, c.satisfied, c.detail] for c in paper.constraints}}
        text = json.dumps(row, indent=1, default=str)
        print(text, flush=True)
        lines.append(f"## {name}\n\n```json\n{text}\n```\n")
        (out / name / "demo.json").write_text(text)
    (out / "demos.md").write_text("\n".join(lines))
    return write_results(out, args.studies) if args.results else 0


def _num(v) -> str:
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, str):
        return v
    return "inf" if v == float("inf") else f"{v:.4g}"


def _study_section(name: str, row: dict) -> list[str]:
    from timebound.tune import load_tune_spec

    spec = load_tune_spec(HERE / f"{name}.toml")
    gains = [g.label for g in spec.gains]
    objectives = [o.label for o in spec.objectives]
    waived = sorted({w for item in [*spec.objectives, *spec.constraints] for w in getattr(item, "waive", [])})
    out = [f"## {name} (`{name}.toml`)", "", spec.description + ".", "",
           f"{spec.runs} initial states per trial (seed {spec.seed}), {row['trials']} trials, {row['feasible']} feasible, "
           f"feasible Pareto front of {len(row['front'])}; {row['wall_s']:.0f} s with verify.", ""]
    head = ["", *gains, *objectives, "feasible"]
    out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    paper = row["paper"]
    out.append("| paper | " + " | ".join(_num(paper["gains"][g]) for g in gains) + " | "
               + " | ".join(_num(paper["objectives"][o]) for o in objectives) + f" | {'yes' if paper['feasible'] else 'no'} |")
    if "chosen" in row:
        out.append(f"| chosen (trial {row['chosen']}) | " + " | ".join(_num(row["gains"][g]) for g in gains) + " | "
                   + " | ".join(_num(row["objectives"][o]) for o in objectives) + " | yes |")
    out.append("")
    failing = [f"{label} ({detail})" for label, (_, _, ok, detail) in paper["constraints"].items() if not ok]
    if failing:
        out += ["The paper's gains fail: " + "; ".join(failing) + ".", ""]
    if "chosen" in row:
        active = ", ".join(row["active"]) or "none"
        out += [f"Active constraints at the chosen gains: {active}. `verify` on `tuned_scenario.toml`: {row['verify']}.", ""]
    else:
        out += [f"No feasible trial; closest: trial {row['closest']}, binding: {row['binding']}.", ""]
    if waived:
        out += ["Hypotheses waived by the study (see the comments in its TOML file): " + ", ".join(f"`{w}`" for w in waived) + ".", ""]
    return out


def write_results(out: Path, studies) -> int:
    """``examples/tune/RESULTS.md`` from ``OUT/NAME/demo.json`` of each study."""
    import datetime
    import platform

    from timebound import __version__

    rows = {}
    for name in studies:
        path = out / name / "demo.json"
        if not path.is_file():
            print(f"error: {path} is missing: run the study first (without --results-only)")
            return 2
        rows[name] = json.loads(path.read_text())
    date = datetime.datetime.fromtimestamp(max((out / n / "demo.json").stat().st_mtime for n in rows), datetime.timezone.utc).date()
    lines = ["# `timebound tune` demonstrations: measured results", "",
             "<!-- written by examples/tune/run_demos.py --results from OUT/*/demo.json; do not edit by hand -->", "",
             f"Run with `PYTHONPATH=src python examples/tune/run_demos.py --out {out} --results` on {date} "
             f"(timebound {__version__}, {platform.machine()}, {os.cpu_count()} cores seen; the machine was shared, so the "
             "wall times are pessimistic). Each study's folder holds `report.md`, `pareto.png`, `tuned_scenario.toml`, "
             "`trials.csv`, `study.sqlite3` and the `verify/` campaign; `demo.json` adds the paper's gains evaluated by the "
             "same problem (same initial states, metrics and constraints). Objectives are the worst run of the study's batch.", ""]
    for name, row in rows.items():
        lines += _study_section(name, row)
    (HERE / "RESULTS.md").write_text("\n".join(lines).rstrip() + "\n")
    print(f"wrote {HERE / 'RESULTS.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
