"""Scenarios as data: schema, loader, block registry."""

from .registry import KINDS, ScenarioError, block_types, build_block, register_block
from .schema import Block, Case, Claim, Flag, Scenario, Simulation, load_scenario, packaged_scenarios, parse_scenario

__all__ = [
    "KINDS",
    "ScenarioError",
    "block_types",
    "build_block",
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
]
