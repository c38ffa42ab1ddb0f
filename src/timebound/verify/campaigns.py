"""Packaged verify campaigns, and how a ``timebound verify`` argument becomes a campaign.

``timebound verify ARG`` accepts

* a packaged campaign name (:func:`campaign_names`);
* a campaign TOML file (a :class:`~timebound.verify.spec.VerifySpec` table);
* a scenario (packaged id such as ``verify/double_integrator_pd`` or a scenario TOML
  path): then a default campaign (:func:`default_spec_for_scenario`) samples the region the
  scenario states its claim for -- the position errors of norm up to the scenario's own
  initial error: initial states uniform in the Euclidean ball, centred on the reference,
  whose radius is the nominal position error ``||(initial_state - reference)[position]||``
  (the unit ball when the scenario starts on the reference) -- 260 runs in the scenario's
  first band (1e-3 if none). Runs the bound does not cover there (``no_bound``) are counted
  separately in the report and the verdict (:mod:`timebound.verify.verdict`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path

from .._swappable import Swappable
from .campaign import Campaign
from .spec import InitialSpec, VerifySpec, VerifySpecError, load_verify_spec

__all__ = [
    "CampaignCatalogue",
    "campaign_catalogue",
    "use_campaign_catalogue",
    "register_campaign",
    "register_group",
    "campaign_names",
    "group_names",
    "get_campaign",
    "resolve_campaign",
    "resolve_campaigns",
    "default_spec_for_scenario",
]


class CampaignCatalogue:
    """The campaigns ``timebound verify NAME`` knows: ``specs`` by name, the function that
    builds each (``builders``), and the ``groups`` of names run together. The packaged ones
    (:mod:`timebound.verify.packaged`) are added on first use."""

    def __init__(self) -> None:
        self.specs: dict[str, VerifySpec] = {}
        self.builders: dict[str, Callable[[VerifySpec], Campaign]] = {}
        self.groups: dict[str, tuple[str, ...]] = {}
        self.packaged_loaded = False


_HOLDER = Swappable(CampaignCatalogue)  # the process's catalogue, made on first use


def campaign_catalogue() -> CampaignCatalogue:
    """The catalogue in use, with the packaged campaigns in it: the one of the innermost
    :func:`use_campaign_catalogue` block, else the process's."""
    catalogue = _HOLDER.get()
    _load_packaged(catalogue)
    return catalogue


def use_campaign_catalogue(catalogue: CampaignCatalogue) -> contextlib.AbstractContextManager[CampaignCatalogue]:
    """Look campaigns up in and register them into ``catalogue`` inside the ``with`` block."""
    return _HOLDER.use(catalogue, name="use_campaign_catalogue")


def register_campaign(spec: VerifySpec, build: Callable[[VerifySpec], Campaign] | None = None) -> VerifySpec:
    """Register ``spec`` under ``spec.name``; ``build(spec)`` makes the campaign (default
    :meth:`Campaign.from_spec`), so a packaged campaign may build its loop another way (its
    bounds still come from the verified block's ``settling_guarantee``)."""
    catalogue = campaign_catalogue()
    catalogue.specs[spec.name] = spec
    catalogue.builders[spec.name] = build or Campaign.from_spec
    return spec


def register_group(name: str, members) -> tuple[str, ...]:
    """A name for several packaged campaigns run together (and drawn in one figure), e.g.
    ``reviewers``: ``timebound verify reviewers`` runs every member."""
    members = tuple(members)
    catalogue = campaign_catalogue()
    if name in catalogue.specs:
        raise ValueError(f"group {name!r}: a campaign has that name")
    catalogue.groups[name] = members
    return members


def campaign_names() -> list[str]:
    return sorted(campaign_catalogue().specs)


def group_names() -> dict[str, tuple[str, ...]]:
    return dict(campaign_catalogue().groups)


def resolve_campaigns(args, **changes) -> list[Campaign]:
    """:func:`resolve_campaign` for every argument, a group name expanding to its members."""
    groups = campaign_catalogue().groups
    out = []
    for arg in args:
        for name in groups.get(arg, (arg,)):
            out.append(resolve_campaign(name, **changes))
    return out


def get_campaign(name: str, **changes) -> Campaign:
    """The packaged campaign ``name``, with spec fields changed by ``changes``."""
    catalogue = campaign_catalogue()
    if name not in catalogue.specs:
        raise VerifySpecError("campaign", name, f"unknown campaign; packaged: {sorted(catalogue.specs)}")
    spec = catalogue.specs[name].with_(**changes) if changes else catalogue.specs[name]
    return catalogue.builders[name](spec)


def default_spec_for_scenario(scenario: str, **changes) -> VerifySpec:
    """The campaign ``timebound verify SCENARIO`` runs (see the module docstring): the ball of
    the scenario's nominal position error around the reference."""
    from ..scenarios import load_scenario

    scen = load_scenario(scenario)
    band = scen.simulation.bands[0] if scen.simulation.bands else 1e-3
    name = scen.id.replace("/", "_")
    probe = VerifySpec(name=name, scenario=scenario, runs=1, band=band, initial=InitialSpec(kind="nominal"), chunk_size=1)
    radius = Campaign.from_spec(probe).nominal_error
    spec = VerifySpec(
        name=name,
        scenario=scenario,
        runs=260,
        band=band,
        initial=InitialSpec(kind="ball", radius=radius if radius > 0 else 1.0),
        chunk_size=130,
    )
    return spec.with_(**changes) if changes else spec


def resolve_campaign(arg: str, **changes) -> Campaign:
    """Turn a ``timebound verify`` argument into a campaign (see the module docstring);
    ``changes`` override spec fields (``runs``, ``seed``, ``chunk_size``, ``band`` ...)."""
    changes = {k: v for k, v in changes.items() if v is not None}
    if arg in campaign_catalogue().specs:
        return get_campaign(arg, **changes)
    p = Path(arg)
    if p.suffix == ".toml" and p.exists():
        from .spec import read_campaign_toml

        data = read_campaign_toml(p)
        if "runs" in data and "scenario" in data:
            spec = load_verify_spec(p)
            return Campaign.from_spec(spec.with_(**changes) if changes else spec)
    return Campaign.from_spec(default_spec_for_scenario(arg, **changes))


def _load_packaged(catalogue: CampaignCatalogue) -> None:
    """Add the packaged campaigns and groups (:mod:`timebound.verify.packaged`) to
    ``catalogue`` on first use; the flag is set only once every one is in, so a failure raises
    again on the next use instead of leaving a half-filled catalogue."""
    if catalogue.packaged_loaded:
        return
    from . import packaged

    for spec in packaged.CAMPAIGNS:
        if spec.name not in catalogue.specs:
            catalogue.specs[spec.name] = spec
            catalogue.builders[spec.name] = Campaign.from_spec
    for name, members in packaged.GROUPS.items():
        if name not in catalogue.groups:
            if name in catalogue.specs:
                raise ValueError(f"group {name!r}: a campaign has that name")
            catalogue.groups[name] = tuple(members)
    catalogue.packaged_loaded = True
