"""``timebound export``: a scenario's controller and observer as a dependency-free C99 library
(:mod:`timebound.export`)."""

from __future__ import annotations

import sys

from ._common import EXIT_HELP, add_plugin_option


def add_parser(sub) -> None:
    p = sub.add_parser("export", help="write a scenario's controller and observer as a dependency-free C99 library", **EXIT_HELP)
    p.add_argument("scenario", help="path to a .toml file or a packaged id such as zhao2010/case4")
    p.add_argument("--case", help="case name within the scenario")
    p.add_argument("--out", required=True, help="output folder for <name>.h, <name>.c and <name>.json")
    p.add_argument("--force", action="store_true", help="write into an existing, non-empty --out")
    p.add_argument("--params", choices=["compiled", "struct"], default="compiled", help="gains compiled in (default), or read from a <name>_params struct given to <name>_init")
    p.add_argument("--name", help="C prefix of every symbol (default: from the scenario id and case)")
    p.add_argument("--as-sampled", action="store_true", help="export the sampled (zero-order-hold) version of a continuous-mode scenario")
    add_plugin_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    """Exit codes as the other subcommands: 2 for a scenario or law that cannot be exported, 3 for an output folder that cannot be (over)written."""
    from ..export import ExportError, export_scenario
    from ..scenarios import ScenarioError

    try:
        out = export_scenario(args.scenario, args.out, case=args.case, name=args.name, params=args.params, force=args.force, as_sampled=args.as_sampled)
    except (ScenarioError, ExportError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except FileExistsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 3
    names = sorted(p.name for p in out.iterdir() if p.suffix in (".h", ".c", ".json"))
    print(f"{args.scenario}{':' + args.case if args.case else ''}: wrote {', '.join(names)} to {out}")
    return 0
