"""The verify driver: chunks, atomic writes, resume, progress, summary.

Layout of an output folder::

    manifest.json            the campaign (spec, fingerprint, chunk count); fixed at first run
    chunks/chunk_000012.parquet   one table per finished chunk, written atomically
    summary.parquet          every run, sorted by run, with violation causes (atomic)
    report.md                counts per verdict and cause, worst margins, timing
    timings.json             wall time and rate of the last session (not part of the summary)

A rerun on the same folder with the same campaign computes only the chunks that are
missing (an interrupted run loses at most the chunks in flight); a different campaign
on a used folder is refused (``fresh=True`` clears it).
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .._io import atomic_write
from .campaign import Campaign
from .executors import AbstractExecutor, InProcessExecutor
from .explain import explain_violations

__all__ = ["run_verify", "VerifyOutcome", "VerifyError", "chunk_path", "load_summary"]


class VerifyError(RuntimeError):
    pass


@dataclass(frozen=True)
class VerifyOutcome:
    out_dir: Path
    summary: pd.DataFrame
    chunks_computed: tuple[int, ...]
    chunks_reused: tuple[int, ...]
    wall_s: float

    @property
    def summary_path(self) -> Path:
        return self.out_dir / "summary.parquet"

    def counts(self) -> dict[str, int]:
        return {str(k): int(v) for k, v in self.summary["verdict"].value_counts().sort_index().items()}


def _write_parquet(df: pd.DataFrame, path: Path) -> Path:
    return atomic_write(path, lambda tmp: df.to_parquet(tmp, engine="pyarrow", index=False, compression="zstd"))


def _write_text(text: str, path: Path) -> Path:
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def chunk_path(out_dir: Path, chunk: int) -> Path:
    return Path(out_dir) / "chunks" / f"chunk_{chunk:06d}.parquet"


def load_summary(out_dir) -> pd.DataFrame:
    return pd.read_parquet(Path(out_dir) / "summary.parquet")


def _manifest(campaign: Campaign) -> dict:
    from .. import __version__

    return {
        "name": campaign.spec.name,
        "fingerprint": campaign.fingerprint(),
        "spec": campaign.spec.model_dump(mode="json"),
        "n_chunks": campaign.spec.n_chunks,
        "chunk_size": campaign.spec.chunk_size,
        "runs": campaign.spec.runs,
        "config": campaign.config.to_dict(),
        "timebound_version": __version__,
    }


def _progress(enabled: bool, console, total: int, completed: int, name: str):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, ProgressColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
    from rich.text import Text

    class RateColumn(ProgressColumn):
        """runs per second over this session (excluding chunks found on disk)."""

        def render(self, task):
            start = task.fields.get("t_start")
            done = task.completed - task.fields.get("resumed", 0)
            if start is None or done <= 0:
                return Text("-- runs/s")
            return Text(f"{done / max(time.perf_counter() - start, 1e-9):,.0f} runs/s")

    prog = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("runs"),
        RateColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
        disable=not enabled,
        transient=False,
    )
    task = prog.add_task(name, total=total, completed=completed, t_start=time.perf_counter(), resumed=completed)
    return prog, task


def run_verify(
    campaign: Campaign,
    out_dir,
    *,
    executor: AbstractExecutor | None = None,
    progress: bool = True,
    console=None,
    fresh: bool = False,
    max_chunks: int | None = None,
) -> VerifyOutcome | None:
    """Run (or resume) ``campaign`` into ``out_dir``; returns the outcome, or ``None`` when
    ``max_chunks`` stopped it before every chunk was done (for staged runs and tests)."""
    out = Path(out_dir)
    start = time.perf_counter()
    if fresh and out.exists():
        for sub in ("chunks",):
            shutil.rmtree(out / sub, ignore_errors=True)
        for f in ("manifest.json", "summary.parquet", "report.md", "timings.json"):
            (out / f).unlink(missing_ok=True)
    manifest = _manifest(campaign)
    mpath = out / "manifest.json"
    if mpath.exists():
        old = json.loads(mpath.read_text())
        if old.get("fingerprint") != manifest["fingerprint"]:
            raise VerifyError(
                f"{out} holds a different campaign ({old.get('name')!r}, fingerprint {old.get('fingerprint', '')[:12]}); "
                f"use another --out, or --fresh to discard it"
            )
    else:
        _write_text(json.dumps(manifest, indent=2, sort_keys=True), mpath)
    n_chunks = campaign.spec.n_chunks
    done = [c for c in range(n_chunks) if chunk_path(out, c).exists()]
    todo = [c for c in range(n_chunks) if c not in set(done)]
    if max_chunks is not None:
        todo = todo[:max_chunks]
    done_runs = sum(len(campaign.chunk_runs(c)) for c in done)
    executor = executor or InProcessExecutor()
    computed = []
    prog, task = _progress(progress, console, campaign.spec.runs, done_runs, campaign.spec.name)
    with prog:
        for chunk, table in executor.map_chunks(campaign, todo):
            _write_parquet(table, chunk_path(out, chunk))
            computed.append(chunk)
            prog.update(task, advance=len(table))
    wall = time.perf_counter() - start
    n_new = sum(len(campaign.chunk_runs(c)) for c in computed)
    _write_text(
        json.dumps(
            {"wall_s": wall, "chunks_computed": len(computed), "runs_computed": n_new, "runs_per_s": n_new / wall if wall > 0 else None},
            indent=2,
        ),
        out / "timings.json",
    )
    if len(done) + len(computed) < n_chunks:
        return None
    summary = assemble_summary(campaign, out)
    _write_parquet(summary, out / "summary.parquet")
    _write_text(report_text(campaign, summary, wall=wall, computed=len(computed), reused=len(done)), out / "report.md")
    return VerifyOutcome(out, summary, tuple(sorted(computed)), tuple(done), wall)


def assemble_summary(campaign: Campaign, out: Path) -> pd.DataFrame:
    parts = [pd.read_parquet(chunk_path(out, c)) for c in range(campaign.spec.n_chunks)]
    df = pd.concat(parts, ignore_index=True).sort_values("run", kind="stable").reset_index(drop=True)
    if len(df) != campaign.spec.runs or not np.array_equal(df["run"].to_numpy(), np.arange(campaign.spec.runs)):
        raise VerifyError(f"{out}: the chunk tables do not hold runs 0..{campaign.spec.runs - 1} exactly once")
    cause, text = explain_violations(campaign, df)
    df["cause"] = cause.astype(str)
    df["explanation"] = text.astype(str)
    return df


def report_text(campaign: Campaign, df: pd.DataFrame, *, wall: float, computed: int, reused: int) -> str:
    spec = campaign.spec
    lines = [
        f"# verify {spec.name}",
        "",
        f"Scenario `{spec.scenario}`" + (f" case `{spec.case}`" if spec.case else "") + f"; {spec.runs} runs, seed {spec.seed}, "
        f"chunks of {spec.chunk_size}; band {spec.band:g}; dt = {campaign.config.dt:g} s, Ts = {campaign.config.tick:g} s, "
        f"horizon {campaign.config.t1 - campaign.config.t0:g} s; mode {campaign.config.mode}, solver {campaign.config.solver}.",
        f"Initial states: {spec.initial.kind}"
        + (f", radii {campaign.radii.min():.3g}..{campaign.radii.max():.3g} ({spec.initial.n_radii} log-spaced)" if campaign.radii is not None else "")
        + f"; disturbance: {spec.disturbance.kind}; gains sampled: {[g.path for g in spec.gains] or 'none'}.",
        f"Bound: {df['bound_reason'].iloc[0] if len(df) else ''}.",
        f"Regularisation declared by the controller: {campaign.regularisation or 'none'}.",
        "",
        "| verdict | runs |",
        "|---|---|",
    ]
    for k, v in df["verdict"].value_counts().sort_index().items():
        lines.append(f"| {k} | {v} |")
    viol = df[df["verdict"] == "violation"]
    if len(viol):
        lines += ["", "| cause | runs |", "|---|---|"]
        for k, v in viol["cause"].value_counts().sort_index().items():
            lines.append(f"| {k} | {v} |")
        lines += ["", "First violations:", ""]
        for _, r in viol.head(10).iterrows():
            lines.append(f"- run {r['run']} (seed {r['seed']}): {r['explanation']}")
    app = df[df["bound_applicable"] & (df["status"] == "ok") & np.isfinite(df["settling"])]
    if len(app):
        ratio = app["settling"] / app["bound"]
        lines += ["", f"Largest settling/bound ratio: {ratio.max():.4g} (run {int(app.loc[ratio.idxmax(), 'run'])}); "
                  f"settling time range {app['settling'].min():.4g}..{app['settling'].max():.4g} s."]
    lines += ["", f"Wall time this session: {wall:.1f} s ({computed} chunks computed, {reused} reused from disk).", ""]
    return "\n".join(lines)
