"""Scenarios as data: schema, loader, and the block catalogue.

Built-in block types are listed in :mod:`timebound.scenarios.builtin`; a user adds types with
:func:`register_block` in a module loaded by :func:`load_plugins` (``--plugin MODULE``, or a
scenario file's ``plugins`` key) or through the ``timebound.blocks`` entry-point group.
"""

from .registry import (
    ENTRY_POINT_GROUP,
    KINDS,
    PluginError,
    ScenarioError,
    block_factory,
    block_types,
    build_block,
    load_entry_points,
    load_plugin,
    load_plugins,
    register_block,
)
from .schema import Block, Case, Claim, Flag, Scenario, Simulation, load_scenario, packaged_scenarios, parse_scenario
from .units import Unit

__all__ = [
    "ENTRY_POINT_GROUP",
    "KINDS",
    "PluginError",
    "ScenarioError",
    "block_factory",
    "block_types",
    "build_block",
    "load_entry_points",
    "load_plugin",
    "load_plugins",
    "register_block",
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
