"""Benchmark of ``timebound export`` (issue 16): time per ``<name>_step`` call over 10^6
calls of a closed loop on the exported plant model, median and 99.9th percentile, and the
size of the generated code.

    PYTHONPATH=src python benchmarks/export_step.py [--calls 1000000] [--only zhao2010/case4]

Each law is exported (compiled-in gains), compiled with ``cc -std=c99 -O2`` and driven by
``benchmarks/export_bench.c`` (``clock_gettime`` around every call; the timer's own cost
is printed and included). Two rows per law: all calls, and the calls during which the process
was not switched out (getrusage counts read outside the timed window): on a shared machine
the first row's tail is other people's processes, the second is what the call costs on a
core the loop owns (as in a real-time thread). A third row, "control", times a register-only
spin calibrated to the step's median in the same closed loop (switched-out calls left out):
its tail is the machine's own noise for a window of that length. Targets: 2-link RFTSC <= 1 us median, gao2021 FxTIDTC + FxTESDO
<= 2 us median, Panda RFTSC <= 20 us at the 99.9th percentile.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

from timebound.export import export_scenario

HERE = Path(__file__).resolve().parent
CASES = [
    ("zhao2010/case4", "rftsc", "2-link RFTSC (17)", "median <= 1 us"),
    ("gao2021/s4_fxtesdo", "sampled", "2-link FxTIDTC + FxTESDO", "median <= 2 us"),
    ("panda/rftsc", "full", "Panda (7-joint) RFTSC", "p99.9 <= 20 us"),
]
FLAGS = ["-std=c99", "-O2"]


def run_case(sid, case, calls, work: Path) -> dict:
    t0 = time.perf_counter()
    out = export_scenario(sid, work / sid.replace("/", "_"), case=case, force=True)
    t_export = time.perf_counter() - t0
    name = next(out.glob("*.json")).stem
    obj = out / f"{name}.o"
    t0 = time.perf_counter()
    subprocess.run(["cc", *FLAGS, "-c", "-o", str(obj), str(out / f"{name}.c")], check=True)
    t_cc = time.perf_counter() - t0
    size = subprocess.run(["size", str(obj)], capture_output=True, text=True, check=True).stdout.splitlines()[1].split()
    exe = out / "bench"
    subprocess.run(["cc", *FLAGS, f"-DTB_NAME={name}", f"-DTB_NAME_UPPER={name.upper()}", f'-DTB_HEADER="{name}.h"', f"-I{out}", str(HERE / "export_bench.c"), str(obj), "-lm", "-o", str(exe)], check=True)
    lines = subprocess.run([str(exe), str(calls)], capture_output=True, text=True, check=True).stdout.splitlines()
    src = (out / f"{name}.c").read_text()
    r = {"c_bytes": len(src.encode()), "c_lines": src.count("\n"), "text_bytes": int(size[0]), "export_s": t_export, "cc_s": t_cc}
    for line in lines:
        f = line.split()
        if f[0] == "timer":
            r["timer_ns"] = float(f[1])
        else:
            r[f[0]] = {"median_us": float(f[1]) / 1e3, "p999_us": float(f[2]) / 1e3, "max_us": float(f[3]) / 1e3, "n": int(f[4]), "codes": int(f[5])}
    return r


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", type=int, default=1_000_000)
    ap.add_argument("--only", action="append")
    args = ap.parse_args()
    print(f"load: {os.getloadavg()}, flags: cc {' '.join(FLAGS)}, calls: {args.calls}")
    print("| law | scenario | calls | median | p99.9 | max | target | .c size | .text (-O2) | export + cc |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for sid, case, label, target in CASES:
            if args.only and sid not in args.only:
                continue
            r = run_case(sid, case, args.calls, Path(tmp))
            for which in ("all", "uninterrupted", "control"):
                c = r[which]
                print(
                    f"| {label} | `{sid}` {case} | {which} ({c['n']}) | {c['median_us']:.3f} us | {c['p999_us']:.3f} us | {c['max_us']:.1f} us | {target} | "
                    f"{r['c_bytes'] / 1024:.0f} KiB, {r['c_lines']} lines | {r['text_bytes'] / 1024:.0f} KiB | {r['export_s']:.1f} s + {r['cc_s']:.1f} s |"
                    + (f" step codes {c['codes']}" if c["codes"] else ""),
                    flush=True,
                )
            print(f"  timer window {r['timer_ns']:.0f} ns (included)", flush=True)
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
