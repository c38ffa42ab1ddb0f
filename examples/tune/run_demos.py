"""The three demonstrations of ``timebound tune`` (issue: gain design inside the theorems).

    PYTHONPATH=src python examples/tune/run_demos.py [zhao2010_case2 auv2019_bound12 wang2024_ftdo] [--out out/tune]

Each study runs from its TOML file next to this script (resumable: rerun to continue), then
the paper's own gains are evaluated by the same problem (same initial states, same metrics
and constraints) for comparison, and one summary line per study is printed and written to
OUT/demos.md.
"""

from __future__ import annotations

import argparse
import json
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
    args = ap.parse_args(argv)
    out = Path(args.out)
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
