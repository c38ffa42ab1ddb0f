"""Registry of reproducible papers: ``timebound reproduce PAPER_ID``."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

from ..report.paper_report import PaperReport


@dataclasses.dataclass(frozen=True)
class Paper:
    id: str
    title: str
    citation: str
    reproduce: Callable[..., PaperReport]  # reproduce(out_dir: Path, *, fast: bool = False) -> PaperReport


_PAPERS: dict[str, Paper] = {}


def register_paper(paper_id: str, *, title: str, citation: str):
    """Decorator for ``reproduce(out_dir: Path, *, fast: bool = False) -> PaperReport``."""

    def deco(fn: Callable[..., PaperReport]):
        _PAPERS[paper_id] = Paper(paper_id, title, citation, fn)
        return fn

    return deco


def get_paper(paper_id: str) -> Paper:
    if paper_id not in _PAPERS:
        raise KeyError(f"unknown paper id {paper_id!r}; known: {sorted(_PAPERS)}")
    return _PAPERS[paper_id]


def all_papers() -> list[Paper]:
    return [p for _, p in sorted(_PAPERS.items())]


def run_paper(paper_id: str, out_dir: Path, *, fast: bool = False) -> PaperReport:
    import time

    paper = get_paper(paper_id)
    start = time.perf_counter()
    report = paper.reproduce(Path(out_dir), fast=fast)
    report.wall_time_s = time.perf_counter() - start
    report.write(Path(out_dir))
    return report
