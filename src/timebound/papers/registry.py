"""Registry of reproducible papers: ``timebound reproduce PAPER_ID``.

A paper's title, citation and claims come from its scenario files
(``scenarios/data/PAPER_ID/*.toml``); its ``reproduce`` function computes metrics, figures and
result files (:class:`~timebound.report.PaperOutput`), and :func:`run_paper` evaluates the
claims with :func:`timebound.report.report`.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from pathlib import Path

from ..report.paper_report import PaperOutput, PaperReport, paper_title_and_citation, report
from ..scenarios.schema import Scenario, load_scenario, packaged_scenarios


@functools.cache
def _scenarios(paper_id: str, files: tuple[str, ...]) -> tuple[Scenario, ...]:
    names = files or tuple(n.split("/", 1)[1] for n in packaged_scenarios() if n.split("/", 1)[0] == paper_id)
    return tuple(load_scenario(f"{paper_id}/{f}") for f in names)


@dataclasses.dataclass(frozen=True)
class Paper:
    """A reproducible paper. ``files``: its scenario files in claim order (default: all of
    ``scenarios/data/ID/``, sorted)."""

    id: str
    reproduce: Callable[..., PaperOutput | PaperReport]  # reproduce(out_dir: Path, *, fast: bool = False)
    files: tuple[str, ...] = ()

    @property
    def scenarios(self) -> tuple[Scenario, ...]:
        return _scenarios(self.id, self.files)

    @property
    def title(self) -> str:
        return paper_title_and_citation(self.id, self.scenarios)[0]

    @property
    def citation(self) -> str:
        return paper_title_and_citation(self.id, self.scenarios)[1]


#: The packaged reproductions, listed explicitly (no module registers itself by being imported).
PACKAGED_PAPERS: tuple[str, ...] = ("auv2019", "demo", "gao2021", "panda", "panda_mujoco", "ptsmc2025", "wang2024", "zhao2010")

_USER_PAPERS: dict[str, Paper] = {}


@functools.cache
def _packaged() -> dict[str, Paper]:
    import importlib

    out: dict[str, Paper] = {}
    for name in PACKAGED_PAPERS:
        paper = importlib.import_module(f"{__package__}.{name}").PAPER
        out[paper.id] = paper
    return out


def register_paper(paper: Paper) -> Paper:
    """Add a user's :class:`Paper` (``Paper(id, reproduce, files)``) to ``timebound reproduce``.

    Arguments:
        paper: the paper; its id must not be a packaged paper's or an already added one's.

    Returns:
        ``paper``.
    """
    if not isinstance(paper, Paper):
        raise TypeError(f"paper = {paper!r}: must be a timebound.papers.Paper")
    if paper.id in _packaged() or (paper.id in _USER_PAPERS and _USER_PAPERS[paper.id] is not paper):
        raise ValueError(f"paper id {paper.id!r} is already taken")
    _USER_PAPERS[paper.id] = paper
    return paper


def _papers() -> dict[str, Paper]:
    return {**_packaged(), **_USER_PAPERS}


def get_paper(paper_id: str) -> Paper:
    papers = _papers()
    if paper_id not in papers:
        raise KeyError(f"unknown paper id {paper_id!r}; known: {sorted(papers)}")
    return papers[paper_id]


def all_papers() -> list[Paper]:
    return [p for _, p in sorted(_papers().items())]


def run_paper(paper_id: str, out_dir: Path, *, fast: bool = False) -> PaperReport:
    """Reproduce ``paper_id`` into ``out_dir``: its metrics and figures, the verdict of every claim
    of its scenario files, ``report.md``, ``claims.csv``, ``metrics.csv``. The report records the
    wall time, where it went (compile, run, NetCDF, figures; :mod:`timebound._timing`) and the
    backend of every simulation."""
    import time

    from .. import _timing

    paper = get_paper(paper_id)
    start = time.perf_counter()
    with _timing.recording() as rec:
        out = paper.reproduce(Path(out_dir), fast=fast)
        rep = out if isinstance(out, PaperReport) else report(paper_id, paper.scenarios, out, fast=fast)
    rep.title, rep.citation, rep.fast = paper.title, paper.citation, fast
    rep.wall_time_s = time.perf_counter() - start
    rep.timing = rec.summary(rep.wall_time_s) | {"xla_cache_requests": rec.xla_cache_requests, "xla_cache_hits": rec.xla_cache_hits}
    rep.simulations = [s.as_dict() for s in rec.simulations]
    rep.write(Path(out_dir))
    return rep
