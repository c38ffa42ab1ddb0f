"""The packaged scenario files, found without importing any block (``timebound scenarios``)."""

from __future__ import annotations

from importlib import resources

__all__ = ["packaged_scenarios"]


def packaged_scenarios() -> list[str]:
    """The ids (``paper/name``) of the scenario files packaged under ``timebound/scenarios/data``,
    sorted; :func:`~timebound.scenarios.load_scenario` takes each one."""
    root = resources.files("timebound.scenarios") / "data"
    out = []
    for paper in sorted(root.iterdir(), key=lambda r: r.name):
        if paper.is_dir():
            out += [f"{paper.name}/{f.name[:-5]}" for f in sorted(paper.iterdir(), key=lambda r: r.name) if f.name.endswith(".toml")]
    return out
