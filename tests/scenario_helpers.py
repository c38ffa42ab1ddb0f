"""Scenario helpers shared by the test modules."""

from __future__ import annotations

from timebound.scenarios import load_scenario
from timebound.scenarios.schema import set_override, parse_scenario


def override_scenario(scen, overrides: dict):
    """``scen`` with dotted-path overrides (``{"controller.params.k1": 2.0}``), as a case's."""
    data = scen.model_dump()
    for k, v in overrides.items():
        set_override(data, k, v, where="test")
    return parse_scenario(data, source=f"{scen.id} with overrides")


def build_scenario(scenario: str, case: str | None = None, overrides: dict | None = None):
    """``(system, x0, config)`` of a packaged scenario (and case), with dotted-path overrides."""
    scen = load_scenario(scenario)
    if case:
        scen = scen.case(case)
    if overrides:
        scen = override_scenario(scen, overrides)
    return scen.build()
