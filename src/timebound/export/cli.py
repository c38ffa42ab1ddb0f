"""``timebound export``: the command-line handler (its options are declared in :mod:`timebound.cli`)."""

from __future__ import annotations

import sys


def run(args) -> int:
    """Exit codes as the other subcommands: 2 for a scenario or law that cannot be exported, 3 for an output folder that cannot be (over)written."""
    from ..scenarios import ScenarioError
    from . import ExportError, export_scenario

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
