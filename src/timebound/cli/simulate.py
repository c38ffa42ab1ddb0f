"""``timebound simulate``: one scenario (file or packaged id), saved as NetCDF."""

from __future__ import annotations

import sys
from pathlib import Path

from ..outputs import check_output_file
from ._common import EXIT_HELP, add_plugin_option


def add_parser(sub) -> None:
    p = sub.add_parser("simulate", help="simulate one scenario (file or packaged id) and save NetCDF", **EXIT_HELP)
    p.add_argument("scenario", help="path to a .toml file or a packaged id such as demo/computed_torque")
    p.add_argument("--case", help="case name within the scenario")
    p.add_argument("--out", default="out/run.nc", help="NetCDF output path")
    p.add_argument("--t1", type=float, help="final time in s (overrides [simulation] t1; a multiple of Ts * save_every)")
    add_plugin_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..scenarios import ScenarioError, load_scenario
    from ..sim import OutputTooLarge, simulate

    try:
        scen = load_scenario(args.scenario)
        if args.case is not None:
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
