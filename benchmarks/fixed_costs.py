"""Fixed costs a user waits for (RESULTS.md, "Fixed costs and verify under disturbances"):

* ``simulate()`` per call: median of 50 warm 10-tick native runs of ``demo/computed_torque``;
* ``timebound verify zhao2010-rftsc --runs 1000`` (4-tone multisines), the campaign's wall time,
  against ``simulate_batch`` of its first 100 runs;
* the two-link batch workload of ``benchmarks/run.py`` (4096 runs) built from one generated
  source with the batch flags, with and without ``-fno-trapping-math`` (alternating runs;
  the results must be identical).

Run from the repository root: ``python benchmarks/fixed_costs.py [--skip-verify] [--skip-flags]``.
Compare two versions by running it with each on the same machine, back to back.
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def simulate_overhead(n: int = 50) -> float:
    import timebound as tb
    from timebound.scenarios import load_scenario

    system, x0, cfg = load_scenario("demo/computed_torque").build()
    cfg = dataclasses.replace(cfg, t1=cfg.t0 + 10 * cfg.tick, save_every=1)
    for _ in range(5):
        tb.simulate(system, x0, cfg)
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        tb.simulate(system, x0, cfg)
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def verify_campaign(runs: int = 1000) -> tuple[float, float]:
    from timebound.verify import get_campaign, run_verify

    camp = get_campaign("zhao2010-rftsc", runs=runs)
    with tempfile.TemporaryDirectory() as d:
        res = run_verify(camp, Path(d) / "v", progress=False, fresh=True)
    camp.simulate_runs(np.arange(100), pad_to=100)  # warm
    t = time.perf_counter()
    camp.simulate_runs(np.arange(100), pad_to=100)
    return res.wall_s, time.perf_counter() - t


def batch_flags(reps: int = 6) -> dict[str, float]:
    import jax

    import timebound  # noqa: F401
    from timebound.sim import native

    sys.path.insert(0, str(Path(__file__).parent))
    from run import Workload, _timebound_system

    system, _, cfg0 = _timebound_system()
    dt = 1e-3
    cfg = dataclasses.replace(cfg0, dt=dt, save_every=Workload().n_steps(dt), bands=(), windows=())
    rng = np.random.default_rng(2024)
    x0s = np.zeros((4096, 4))
    x0s[:, :2] = rng.uniform(-2.0, 2.0, (4096, 2))
    prog = native.NativeProgram(system, cfg, batch=True)
    prog.compile()
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "batch.c"
        src.write_text(prog.source)
        base = tuple(f for f in prog.flags if f != "-fno-trapping-math")
        libs, out = {}, {}
        for name, flags in (("without -fno-trapping-math", base), ("with -fno-trapping-math", base + ("-fno-trapping-math",))):
            so = Path(d) / f"{len(libs)}.so"
            native.build_shared_library(src, flags, prog.libs, so)
            lib = ctypes.CDLL(str(so))
            dp = ctypes.POINTER(ctypes.c_double)
            lib.tb_init_all.argtypes = [dp, ctypes.c_int, ctypes.c_long, dp, dp, ctypes.c_void_p]
            lib.tb_run_batch.argtypes = [dp, ctypes.c_int, ctypes.c_long, dp, ctypes.c_long, ctypes.c_long, dp, ctypes.c_void_p]
            libs[name] = lib
        times = {k: [] for k in libs}
        for _ in range(reps):
            for k, lib in libs.items():
                prog._lib = lib
                t = time.perf_counter()
                out[k] = prog.run_batch(system, x0s)
                times[k].append(time.perf_counter() - t)
        a, b = out.values()
        same = all(np.array_equal(x, y, equal_nan=True) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))
        if not same:
            raise SystemExit("the two builds differ: -fno-trapping-math changed a result")
        return {k: float(np.median(v)) for k, v in times.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--skip-verify", action="store_true")
    ap.add_argument("--skip-flags", action="store_true")
    args = ap.parse_args()
    print(f"simulate() fixed cost, median of 50 warm 10-tick calls: {1e3 * simulate_overhead():.3f} ms")
    if not args.skip_verify:
        wall, sim100 = verify_campaign()
        print(f"verify zhao2010-rftsc, 1000 runs: {wall:.1f} s ({1000 / wall:.0f} runs/s); simulate_batch of 100 of its runs: {sim100:.2f} s")
    if not args.skip_flags:
        for k, v in batch_flags().items():
            print(f"two-link batch of 4096 runs, {k}: {v:.2f} s (median of 6)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
