"""Scenarios as data: schema, loader, and the block catalogue.

Built-in block types are listed in :mod:`timebound.scenarios.builtin`; a user adds types with
:func:`register_block` in a module loaded by :func:`load_plugins` (``--plugin MODULE``, or a
scenario file's ``plugins`` key) or through the ``timebound.blocks`` entry-point group.

The names below are imported on first use (PEP 562): :func:`packaged_scenarios` and
:class:`Unit` load no block and no JAX, so that ``timebound scenarios`` is quick.
"""

from typing import TYPE_CHECKING

_REGISTRY = frozenset({
    "ENTRY_POINT_GROUP", "KINDS", "PluginError", "ScenarioError", "block_factory", "block_types", "build_block",
    "load_entry_points", "load_plugin", "load_plugins", "register_block",
    "BlockCatalogue", "block_catalogue", "use_block_catalogue",
})
_SCHEMA = frozenset({"Block", "Case", "Claim", "Flag", "Scenario", "Simulation", "load_scenario", "parse_scenario"})

if TYPE_CHECKING:  # for type checkers and editors; at run time the names come from __getattr__
    from .files import packaged_scenarios
    from .registry import (
        ENTRY_POINT_GROUP,
        BlockCatalogue,
        KINDS,
        PluginError,
        ScenarioError,
        block_catalogue,
        block_factory,
        block_types,
        build_block,
        load_entry_points,
        load_plugin,
        load_plugins,
        register_block,
        use_block_catalogue,
    )
    from .schema import Block, Case, Claim, Flag, Scenario, Simulation, load_scenario, parse_scenario
    from .units import Unit


def __getattr__(name: str):
    if name in _REGISTRY:
        from . import registry as module
    elif name in _SCHEMA:
        from . import schema as module
    elif name == "packaged_scenarios":
        from . import files as module
    elif name == "Unit":
        from . import units as module
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "BlockCatalogue",
    "ENTRY_POINT_GROUP",
    "KINDS",
    "PluginError",
    "ScenarioError",
    "block_catalogue",
    "block_factory",
    "block_types",
    "build_block",
    "load_entry_points",
    "load_plugin",
    "load_plugins",
    "register_block",
    "use_block_catalogue",
    "Block",
    "Case",
    "Claim",
    "Flag",
    "Scenario",
    "Simulation",
    "load_scenario",
    "packaged_scenarios",
    "parse_scenario",
    "Unit",
]
