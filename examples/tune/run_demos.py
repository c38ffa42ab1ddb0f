"""The three demonstrations of ``timebound tune`` (issue: gain design inside the theorems).

    PYTHONPATH=src python examples/tune/run_demos.py [zhao2010_case2 auv2019_bound12 wang2024_ftdo] [--out out/tune]

Each study runs from its TOML file next to this script (resumable: rerun to continue), then
the paper's own gains are evaluated by the same problem (same initial states, same metrics
and constraints) for comparison, and one summary line per study is printed and written to
OUT/demos.md and OUT/NAME/demo.json.

``--results`` then writes ``examples/tune/RESULTS.md`` from those ``demo.json`` files (every
number on that page comes from them); ``--results-only`` writes it from an earlier run's
OUT without running anything.

``--backend xla`` runs the trials on the XLA backend (default: each study's own, ``auto``);
``--compare OTHER_OUT`` adds to RESULTS.md, per study, whether the run in OTHER_OUT (e.g.
``--backend xla --no-verify --out out/tune_xla``) chose the same trial, where the two studies
part and how far their objective values differ before that (from both ``trials.csv``)::

    PYTHONPATH=src python examples/tune/run_demos.py --out out/tune_xla --backend xla --no-verify
    PYTHONPATH=src python examples/tune/run_demos.py --out out/tune --results --compare out/tune_xla
"""

from __future__ import annotations

import argparse
import json
import math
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
    ap.add_argument("--backend", choices=["auto", "native", "xla"], help="simulate the studies' trials on this backend (default: each study's own)")
    ap.add_argument("--compare", metavar="OTHER_OUT", help="with --results: compare each study's trials with OTHER_OUT's run "
                    "(e.g. the XLA backend's) and say in RESULTS.md whether it chose the same trial")
    ap.add_argument("--results", action="store_true", help="write examples/tune/RESULTS.md from OUT/NAME/demo.json afterwards")
    ap.add_argument("--results-only", action="store_true", help="only write RESULTS.md from an earlier run's OUT")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if args.results_only:
        return write_results(out, args.studies, Path(args.compare) if args.compare else None)
    lines = []
    for name in args.studies:
        spec = load_tune_spec(HERE / f"{name}.toml")
        if args.backend:
            spec = spec.with_(backend=args.backend)
        t = time.perf_counter()
        problem = Problem(spec)
        res = run_tune(spec, out / name, problem=problem, verify=not args.no_verify)
        wall = time.perf_counter() - t
        paper = problem.evaluate(PAPER[name])
        row = {"study": name, "backend": spec.backend, "wall_s": round(wall, 1), "trials": len(res.trials),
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
    return write_results(out, args.studies, Path(args.compare) if args.compare else None) if args.results else 0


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


def _read_trials(path: Path) -> list[dict]:
    import csv

    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _backend_section(name: str, row: dict, other_dir: Path) -> list[str]:
    """Whether the run in ``other_dir`` (another backend) chose the same trial, and where the
    two studies part (the first trial whose suggested gains differ; the largest relative
    difference of the objectives before it), from both runs' ``demo.json`` and ``trials.csv``."""
    other = json.loads((other_dir / name / "demo.json").read_text())
    a, b = _read_trials(Path(row["trials_csv"])), _read_trials(other_dir / name / "trials.csv")
    gains = [k for k in a[0] if k.startswith("gain ")]
    objs = [k for k in a[0] if k.startswith("objective ")]
    split = next((i for i, (x, y) in enumerate(zip(a, b)) if any(x[g] != y[g] for g in gains)), None)
    common = list(zip(a, b))[: split if split is not None else min(len(a), len(b))]
    rows = []  # (largest relative difference of the objectives, the first objective on this run's backend)
    for x, y in common:
        rel = 0.0
        for o in objs:
            u, v = float(x[o]), float(y[o])
            rel = max(rel, 0.0 if u == v else abs(u - v) / max(abs(u), abs(v)))
        rows.append((rel, float(x[objs[0]])))
    agree = [r for r in rows if r[0] <= 1e-6]
    differ = [r for r in rows if r[0] > 1e-6]
    flips = [int(x["trial"]) for x, y in common if x["feasible"] != y["feasible"]]
    mine, theirs = row.get("backend", "auto"), other.get("backend", "auto")
    mine = "`auto` (the generated C here)" if mine == "auto" else f"`{mine}`"
    text = f"On the `{theirs}` backend (same study, `{other_dir}`, `--no-verify`): "
    if other.get("chosen") == row.get("chosen"):
        text += f"the same trial ({row.get('chosen')}) is chosen as on {mine}."
    else:
        text += f"trial {other.get('chosen')} is chosen, not {row.get('chosen')} as on {mine}."
    part = ("every trial has the same suggested gains" if split is None else
            f"trials 0..{split - 1} have the same suggested gains, trial {split} is the first that differs")
    names = ", ".join(o[10:] for o in objs)
    text += f" Measured: {part}. Over those trials {len(agree)} of {len(rows)} have the same objectives ({names}) to " \
            f"{max([r[0] for r in agree], default=0.0):.1g} (relative)"
    if differ:
        lo, hi = min(r[1] for r in differ), max([r[1] for r in agree], default=-math.inf)
        first = objs[0][10:]
        where = (f", and they are exactly the trials where {first} is large: at least {lo:.4g} against at most {hi:.4g} "
                 "for the agreeing ones" if lo > hi else f" ({first} {lo:.4g} and up)")
        text += (f"; the other {len(differ)} differ by {min(r[0] for r in differ):.2g} to {max(r[0] for r in differ):.2g}{where}"
                 + (f"; feasibility differs at trials {flips}" if flips else "") + ".")
        text += (" The two backends evaluate the same float64 operations in a different order (XLA's fused kernels, the "
                 "generated C at -O3), so their states differ in the last bits; a peak set by a switching or singular term of "
                 "the law is not a continuous function of those bits (the sampled loop lands on either side of a switch). "
                 "The sampler (TPE) chooses its suggestions after the startup trials from these values, so the two studies "
                 "explore different gains from there and may choose different trials: the choice is not forced to agree.")
    else:
        text += "."
    return [text, ""]


def write_results(out: Path, studies, compare: Path | None = None) -> int:
    """``examples/tune/RESULTS.md`` from ``OUT/NAME/demo.json`` of each study (and, with
    ``compare``, the comparison with the run in that folder, e.g. on another backend)."""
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
    if compare is not None:
        lines += [f"The XLA comparison: `PYTHONPATH=src python examples/tune/run_demos.py --out {compare} --backend xla --no-verify`, "
                  f"then `--results --compare {compare}` (or `--results-only`) on this page's run.", ""]
    for name, row in rows.items():
        lines += _study_section(name, row)
        if compare is not None and (compare / name / "demo.json").is_file():
            lines += _backend_section(name, row | {"trials_csv": str(out / name / "trials.csv")}, compare)
    (HERE / "RESULTS.md").write_text("\n".join(lines).rstrip() + "\n")
    print(f"wrote {HERE / 'RESULTS.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
