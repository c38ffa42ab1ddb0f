"""Simulations to the first counterexample of ``timebound falsify``, per searcher and case.

Cases with a planted violation and a known answer: ``sign-odd-10d`` and ``sign-decoy-10d``
(:mod:`timebound.verify.known_answer`: 10 coordinates, a violating corner of volume 1e-3, an
odd-symmetric landscape / a decoy basin opposite it) and ``planted-chain``, issue 25's user
case (``examples/falsify/planted_chain.py``: a triple integrator under a homogeneous law whose
gain drops tenfold in the corner ``e0_i > 0.8``, 0.1 % of the box, 9 coordinates).

For every case, searcher and seed 0..N-1, one search with ``--budget`` simulations in batches
of 16 (explanations off); the number reported is the position of the first violating
candidate in evaluation order (its batch of 16 is simulated together), a miss when the budget
ends first. The table gives the median over the seeds counting a miss as more than the budget
(the median is "> budget" when half or more miss), the found count, and min/max.

    python benchmarks/falsify_planted.py [--seeds 10] [--budget 1000] [--batch 16] [--cases ...] [--searchers ...]
                                         [--out out/bench/falsify]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _campaign(case: str):
    if case == "planted-chain":
        sys.path.insert(0, str(ROOT / "examples" / "falsify"))
        from planted_chain import planted_campaign

        return planted_campaign()
    from timebound.verify.known_answer import get_known_answer

    return get_known_answer(case).build()


def median_with_misses(values: list[int | None], budget: int) -> str:
    """Median of ``values`` with a miss (None) counted as ``> budget``."""
    x = np.sort(np.array([v if v is not None else np.inf for v in values], dtype=float))
    m = float(np.median(x))
    return f"> {budget}" if not np.isfinite(m) else f"{m:g}"


def main(argv=None) -> int:
    from timebound.verify import FalsifySettings, run_falsify

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--budget", type=int, default=1000)
    ap.add_argument("--cases", nargs="*", default=["planted-chain", "sign-odd-10d", "sign-decoy-10d"])
    ap.add_argument("--searchers", nargs="*", default=["portfolio", "cmaes", "sobol", "uniform"])
    ap.add_argument("--batch", type=int, default=16, help="candidates per batch (the i.i.d. searchers' statistics do not depend on it)")
    ap.add_argument("--out", default="out/bench/falsify")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for case in args.cases:
        camp = _campaign(case)
        for searcher in args.searchers:
            found, t0 = [], time.perf_counter()
            for seed in range(args.seeds):
                with tempfile.TemporaryDirectory() as d:
                    o = run_falsify(camp, d, FalsifySettings(searcher=searcher, budget=args.budget, batch=args.batch, seed=seed,
                                                                    explain=False))
                found.append(o.sims_to_counterexample)
                assert o.exit_code == (1 if o.found else 0), (case, searcher, seed, o.verdict)
            hits = [v for v in found if v is not None]
            row = {"case": case, "searcher": searcher, "seeds": args.seeds, "budget": args.budget, "batch": args.batch, "found": len(hits),
                   "median": median_with_misses(found, args.budget), "min": min(hits) if hits else None,
                   "max": max(hits) if hits else None, "per_seed": found, "wall_s": round(time.perf_counter() - t0, 1)}
            rows.append(row)
            print(json.dumps(row), flush=True)
            (out / "falsify_bench.json").write_text(json.dumps(rows, indent=1))
    lines = ["| case | searcher | batch | budget | found | median sims | min..max (found) | per seed | wall s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        span = f"{r['min']}..{r['max']}" if r["min"] is not None else "-"
        per = " ".join(str(v) if v is not None else "miss" for v in r["per_seed"])
        lines.append(f"| {r['case']} | {r['searcher']} | {r['batch']} | {r['budget']} | {r['found']}/{r['seeds']} | {r['median']} | {span} "
                     f"| {per} | {r['wall_s']} |")
    table = "\n".join(lines) + "\n"
    (out / "falsify_bench.md").write_text(table)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
