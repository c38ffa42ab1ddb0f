"""Registry of reproducible papers: ``timebound reproduce PAPER_ID``.

A paper's title, citation and claims come from its scenario files
(``scenarios/data/PAPER_ID/*.toml``); its ``reproduce`` function computes metrics, figures and
result files (:class:`~timebound.report.PaperOutput`), and :func:`run_paper` evaluates the
claims with :func:`timebound.report.report`.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Mapping
from pathlib import Path

from .._swappable import Swappable
from ..report.paper_report import PaperOutput, PaperReport, paper_title_and_citation, report
from ..scenarios.schema import Scenario, load_scenario, packaged_scenarios


@dataclasses.dataclass(frozen=True)
class Paper:
    """A reproducible paper. ``files``: its scenario files in claim order (default: all of
    ``scenarios/data/ID/``, sorted)."""

    id: str
    reproduce: Callable[..., PaperOutput | PaperReport]  # reproduce(out_dir: Path, *, fast: bool = False)
    files: tuple[str, ...] = ()

    @property
    def scenarios(self) -> tuple[Scenario, ...]:
        return paper_catalogue().scenarios_of(self.id, self.files)

    @property
    def title(self) -> str:
        return paper_title_and_citation(self.id, self.scenarios)[0]

    @property
    def citation(self) -> str:
        return paper_title_and_citation(self.id, self.scenarios)[1]


#: The packaged reproductions, listed explicitly (no module registers itself by being imported).
PACKAGED_PAPERS: tuple[str, ...] = ("auv2019", "demo", "gao2021", "panda", "panda_mujoco", "ptsmc2025", "wang2024", "zhao2010")

class PaperCatalogue:
    """The papers ``timebound reproduce`` knows, and their scenarios as loaded once.

    ``packaged``: the packaged papers by id (default: the modules of :data:`PACKAGED_PAPERS`,
    imported on first use; a test may give its own); ``user``: the papers added with
    :func:`register_paper`.
    """

    def __init__(self, packaged: Mapping[str, Paper] | None = None) -> None:
        self._packaged = dict(packaged) if packaged is not None else None
        self.user: dict[str, Paper] = {}
        self._scenarios: dict[tuple[str, tuple[str, ...]], tuple[Scenario, ...]] = {}

    def packaged(self) -> dict[str, Paper]:
        """The packaged papers by id (their modules imported on the first call)."""
        if self._packaged is None:
            import importlib

            papers = (importlib.import_module(f"{__package__}.{name}").PAPER for name in PACKAGED_PAPERS)
            self._packaged = {paper.id: paper for paper in papers}
        return self._packaged

    def papers(self) -> dict[str, Paper]:
        """Every paper by id: the packaged ones and the user's."""
        return {**self.packaged(), **self.user}

    def scenarios_of(self, paper_id: str, files: tuple[str, ...]) -> tuple[Scenario, ...]:
        """The scenario files ``files`` of ``paper_id`` (default: all of its folder, sorted), loaded once."""
        key = (paper_id, files)
        if key not in self._scenarios:
            names = files or tuple(n.split("/", 1)[1] for n in packaged_scenarios() if n.split("/", 1)[0] == paper_id)
            self._scenarios[key] = tuple(load_scenario(f"{paper_id}/{f}") for f in names)
        return self._scenarios[key]


_HOLDER = Swappable(PaperCatalogue)  # the process's catalogue, made on first use


def paper_catalogue() -> PaperCatalogue:
    """The catalogue in use: the one of the innermost :func:`use_paper_catalogue` block, else
    the process's."""
    return _HOLDER.get()


def use_paper_catalogue(catalogue: PaperCatalogue) -> contextlib.AbstractContextManager[PaperCatalogue]:
    """Reproduce from and register into ``catalogue`` inside the ``with`` block."""
    return _HOLDER.use(catalogue, name="use_paper_catalogue")


def register_paper(paper: Paper) -> Paper:
    """Add a user's :class:`Paper` (``Paper(id, reproduce, files)``) to ``timebound reproduce``.

    Arguments:
        paper: the paper; its id must not be a packaged paper's or an already added one's.

    Returns:
        ``paper``.
    """
    if not isinstance(paper, Paper):
        raise TypeError(f"paper = {paper!r}: must be a timebound.papers.Paper")
    catalogue = paper_catalogue()
    if paper.id in catalogue.packaged() or (paper.id in catalogue.user and catalogue.user[paper.id] is not paper):
        raise ValueError(f"paper id {paper.id!r} is already taken")
    catalogue.user[paper.id] = paper
    return paper


def get_paper(paper_id: str) -> Paper:
    papers = paper_catalogue().papers()
    if paper_id not in papers:
        raise KeyError(f"unknown paper id {paper_id!r}; known: {sorted(papers)}")
    return papers[paper_id]


def all_papers() -> list[Paper]:
    return [p for _, p in sorted(paper_catalogue().papers().items())]


def run_paper(paper_id: str, out_dir: Path, *, fast: bool = False) -> PaperReport:
    """Reproduce ``paper_id`` into ``out_dir``: its metrics and figures, the verdict of every claim
    of its scenario files, ``report.md``, ``claims.csv``, ``metrics.csv``. The report records the
    wall time, where it went (compile, run, NetCDF, figures; :mod:`timebound.walltime`) and the
    backend of every simulation."""
    import time

    from .. import walltime

    paper = get_paper(paper_id)
    start = time.perf_counter()
    with walltime.recording() as rec:
        out = paper.reproduce(Path(out_dir), fast=fast)
        rep = out if isinstance(out, PaperReport) else report(paper_id, paper.scenarios, out, fast=fast)
    rep.title, rep.citation, rep.fast = paper.title, paper.citation, fast
    rep.wall_time_s = time.perf_counter() - start
    rep.timing = rec.summary(rep.wall_time_s) | {"xla_cache_requests": rec.xla_cache_requests, "xla_cache_hits": rec.xla_cache_hits}
    rep.simulations = [s.as_dict() for s in rec.simulations]
    rep.write(Path(out_dir))
    return rep
