"""``timebound scenarios`` and ``timebound blocks``: the packaged scenario files, the block types."""

from __future__ import annotations

from ._common import add_plugin_option


def add_parser(sub) -> None:
    p = sub.add_parser("scenarios", help="list packaged scenario files")
    add_plugin_option(p)
    p.set_defaults(func=run_scenarios)

    p = sub.add_parser("blocks", help="list the block types a scenario file can name, with their parameters (docs/blocks.md)")
    p.add_argument("names", nargs="*", metavar="[KIND] [TYPE]", help="a kind (plant, controller, ...), a type, or both (default: every block type)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    add_plugin_option(p)
    p.set_defaults(func=run_blocks)


def run_scenarios(args) -> int:
    from ..scenarios.files import packaged_scenarios  # imports no block and no JAX

    for name in packaged_scenarios():
        print(name)
    return 0


def run_blocks(args) -> int:
    from ..scenarios.catalogue import blocks_command

    return blocks_command(args.names, as_json=args.json)
