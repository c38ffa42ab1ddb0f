"""Scenario helpers shared by the test modules."""

from __future__ import annotations

from timebound.scenarios import load_scenario
from timebound.scenarios.schema import _set_path, parse_scenario


def build_scenario(scenario: str, case: str | None = None, overrides: dict | None = None):
    """``(system, x0, config)`` of a packaged scenario (and case), with dotted-path overrides."""
    scen = load_scenario(scenario)
    if case:
        scen = scen.case(case)
    if overrides:
        data = scen.model_dump()
        for k, v in overrides.items():
            _set_path(data, k, v, where="test")
        scen = parse_scenario(data)
    return scen.build()
