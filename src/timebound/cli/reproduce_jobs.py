"""Reproduce several packaged papers side by side, one worker process per CPU core
(``timebound reproduce --jobs N``).

Each paper runs whole in one worker (:func:`~timebound.papers.registry.run_paper`, the same
code and outputs as a sequential run: a paper's results do not depend on which process ran
it). Workers are started with ``spawn`` (JAX does not survive ``fork``), reused for several
papers (JAX is imported once per worker), and share the on-disk caches: generated native
libraries and JAX's persistent compilation cache. Papers are handed out longest first (by
the wall time of the previous run in the output folder, else :data:`EXPECTED_S`), so that
the last one to finish is a short one. A paper registered in this process only
(:func:`~timebound.papers.registry.register_paper`) is not known to a worker: it runs here,
after the others.
"""

from __future__ import annotations

import concurrent.futures
import json
import multiprocessing
import os
from collections.abc import Iterator, Sequence
from pathlib import Path

from ..report.paper_report import SUMMARY, PaperReport
from ..papers.registry import PACKAGED_PAPERS, Paper, run_paper

__all__ = ["run_papers_parallel", "paper_worker", "expected_s", "usable_cores", "EXPECTED_S"]

#: wall seconds of a cold full run per packaged paper (README: 2-core machine, 2026-12-24),
#: only used to order the work when the output folder has no earlier run
EXPECTED_S = {"ptsmc2025": 35.0, "panda": 30.0, "panda_mujoco": 60.0, "wang2024": 18.0, "zhao2010": 16.0, "gao2021": 13.0, "auv2019": 11.0, "demo": 2.0}


def expected_s(paper_id: str, out_root: Path) -> float:
    try:
        return float(json.loads((out_root / paper_id / SUMMARY).read_text())["wall_time_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return EXPECTED_S.get(paper_id, max(EXPECTED_S.values()))


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def paper_worker(paper_id: str, out_dir: str, fast: bool, plugins: tuple[str, ...], omp_threads: int) -> PaperReport:
    os.environ["TIMEBOUND_NO_PROGRESS"] = "1"  # the parent draws the only progress display
    # Each worker's OpenMP batches get their share of the cores, not all of them (read when the
    # first batch library loads); a user's own OMP_NUM_THREADS is kept. Lanes are independent,
    # so the thread count never changes a result.
    os.environ.setdefault("OMP_NUM_THREADS", str(omp_threads))
    if plugins:
        from .scenarios import load_plugins

        load_plugins(list(plugins), where="--plugin")
    return run_paper(paper_id, Path(out_dir), fast=fast)


def run_papers_parallel(papers: Sequence[Paper], out_root: Path, *, jobs: int, fast: bool = False,
                        plugins: Sequence[str] = ()) -> Iterator[tuple[Paper, PaperReport]]:
    """``(paper, report)`` for every paper of ``papers``, in the order they finish, reproduced
    into ``out_root/<id>`` by ``jobs`` worker processes (see the module docstring).

    Arguments:
        papers: the papers to reproduce.
        out_root: the output folder (one sub-folder per paper).
        jobs: the number of worker processes (at least 1).
        fast: coarser steps where a paper allows it.
        plugins: ``--plugin`` modules each worker imports first.

    Returns:
        An iterator of ``(paper, report)``; a paper that raises raises here.
    """
    if int(jobs) < 1:
        raise ValueError(f"jobs = {jobs!r}: must be an integer >= 1")
    out_root = Path(out_root)
    remote = [p for p in papers if p.id in PACKAGED_PAPERS]
    local = [p for p in papers if p.id not in PACKAGED_PAPERS]
    remote.sort(key=lambda p: -expected_s(p.id, out_root))
    if remote:
        ctx = multiprocessing.get_context("spawn")
        workers = min(int(jobs), len(remote))
        omp_threads = max(1, usable_cores() // workers)
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(paper_worker, p.id, str(out_root / p.id), fast, tuple(plugins), omp_threads): p for p in remote}
            for fut in concurrent.futures.as_completed(futures):
                yield futures[fut], fut.result()
    for p in local:
        yield p, run_paper(p.id, out_root / p.id, fast=fast)
