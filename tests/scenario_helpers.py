"""Scenario helpers shared by the test modules."""

from __future__ import annotations

from timebound.scenarios import load_scenario


def build_scenario(scenario: str, case: str | None = None, overrides: dict | None = None):
    """``(system, x0, config)`` of a packaged scenario (and case), with dotted-path overrides."""
    scen = load_scenario(scenario)
    if case:
        scen = scen.case(case)
    if overrides:
        scen = scen.with_overrides(overrides, where="test")
    return scen.build()
