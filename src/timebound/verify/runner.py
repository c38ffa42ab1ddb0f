"""The verify driver: chunks, atomic writes, resume, progress, summary.

Layout of an output folder::

    .lock                    held (fcntl) by the process writing the folder
    manifest.json            the campaign (spec, fingerprint, chunk count); fixed at first run
    chunks/chunk_000012.parquet   one table per finished chunk, written atomically and fsync'ed
    summary.parquet          every run, sorted by run, with violation causes (atomic)
    report.md                counts per verdict and cause, worst margins, timing
    timings.json             the last session (not part of the summary): wall time, runs/s over
                             the chunks, the backend of each chunk batch, the split of the wall
                             time (compile, run, bounds, diagnostics, writing, other) and the
                             diagnostic reruns of the explanation, counted and timed apart

A rerun on the same folder with the same campaign computes only the chunks that are
missing or fail their check (an interrupted run loses at most the chunks in flight); a
different campaign on a used folder is refused (``fresh=True`` clears it).

Every chunk file carries its fingerprint in the Parquet key-value metadata
(``timebound.chunk``): the campaign fingerprint, the chunk index, the run indices, the
run seeds and a SHA-256 checksum of the table's content. On resume a chunk is reused only
if it reads, its fingerprint matches this campaign and chunk, its runs and seeds are the
ones this campaign gives the chunk, and its checksum matches; any other chunk (empty,
truncated, copied from another campaign or seed, edited) is recomputed, and the outcome
lists it with the reason. Only one process writes a folder at a time: a second one
(even with ``fresh=True``) is refused while the first holds the lock. Temporary files an
interrupted writer left behind are removed once the lock is held.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .. import walltime
from ..outputs import atomic_write, claim_manifest, remove_stale_tmp
from .campaign import Campaign
from .executors import AbstractExecutor, InProcessExecutor
from .explain import explain_violations
from .resolution import mark_unresolved
from .sampling import run_seed

__all__ = ["run_verify", "VerifyOutcome", "VerifyError", "chunk_path", "load_summary", "check_chunk", "CHUNK_META_KEY", "session_timing", "timing_lines"]

CHUNK_META_KEY = b"timebound.chunk"


class VerifyError(RuntimeError):
    pass


@dataclass(frozen=True)
class VerifyOutcome:
    out_dir: Path
    summary: pd.DataFrame
    chunks_computed: tuple[int, ...]
    chunks_reused: tuple[int, ...]
    wall_s: float
    chunks_rejected: tuple[tuple[int, str], ...] = ()  # chunk files on disk that failed their check (recomputed)
    timing: dict | None = None  # the session's timings (timings.json: backend, runs/s, split of the wall time)

    @property
    def summary_path(self) -> Path:
        return self.out_dir / "summary.parquet"

    def counts(self) -> dict[str, int]:
        return {str(k): int(v) for k, v in self.summary["verdict"].value_counts().sort_index().items()}


def _write_parquet(df: pd.DataFrame, path: Path, *, fsync: bool = False) -> Path:
    return atomic_write(path, lambda tmp: df.to_parquet(tmp, engine="pyarrow", index=False, compression="zstd"), fsync=fsync)


def _write_text(text: str, path: Path, *, fsync: bool = False) -> Path:
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text), fsync=fsync)


def chunk_path(out_dir: Path, chunk: int) -> Path:
    return Path(out_dir) / "chunks" / f"chunk_{chunk:06d}.parquet"


def load_summary(out_dir) -> pd.DataFrame:
    return pd.read_parquet(Path(out_dir) / "summary.parquet")


def table_checksum(df: pd.DataFrame) -> str:
    """SHA-256 of a table's column names, dtypes and values (row order included)."""
    h = hashlib.sha256(json.dumps([[str(c), str(t)] for c, t in zip(df.columns, df.dtypes)]).encode())  # df.dtypes: no Series per column
    h.update(np.ascontiguousarray(pd.util.hash_pandas_object(df, index=False).to_numpy()).tobytes())
    return h.hexdigest()


def _expected_chunk(campaign: Campaign, chunk: int, fingerprint: str) -> dict:
    runs = campaign.chunk_runs(chunk)
    return {
        "campaign": fingerprint,
        "chunk": int(chunk),
        "runs": [int(r) for r in runs],
        "seeds": [int(run_seed(campaign.spec.seed, int(r))) for r in runs],
    }


def _write_chunk(df: pd.DataFrame, path: Path, expected: dict) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    meta = dict(expected, checksum=table_checksum(df))
    table = pa.Table.from_pandas(df, preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), CHUNK_META_KEY: json.dumps(meta).encode()})
    return atomic_write(path, lambda tmp: pq.write_table(table, tmp, compression="zstd"), fsync=True)


def read_chunk(path: Path) -> tuple[pd.DataFrame, dict | None]:
    """A chunk's table and its fingerprint (None when it has none); raises on unreadable files."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    raw = (table.schema.metadata or {}).get(CHUNK_META_KEY)
    return table.to_pandas(), (json.loads(raw) if raw is not None else None)


def check_chunk(path: Path, expected: dict) -> tuple[pd.DataFrame | None, str | None]:
    """``(table, None)`` if the chunk file at ``path`` is the one ``expected`` describes,
    else ``(None, reason)``."""
    try:
        if path.stat().st_size == 0:
            return None, "empty file"
        df, meta = read_chunk(path)
    except Exception as exc:  # any unreadable file (truncated, not Parquet): recompute it
        return None, f"unreadable ({type(exc).__name__}: {str(exc)[:120]})"
    if meta is None:
        return None, "no fingerprint"
    for key in ("campaign", "chunk", "runs", "seeds"):
        if meta.get(key) != expected[key]:
            what = {"campaign": "from another campaign", "chunk": "from another chunk", "runs": "holds other runs", "seeds": "holds other seeds"}[key]
            return None, f"{what} (fingerprint field {key!r} does not match)"
    if "run" not in df or df["run"].tolist() != expected["runs"] or "seed" not in df or df["seed"].tolist() != expected["seeds"]:
        return None, "its run or seed column does not match its fingerprint"
    if meta.get("checksum") != table_checksum(df):
        return None, "checksum mismatch (content changed)"
    return df, None


@contextmanager
def folder_lock(out: Path):
    """Hold an exclusive ``fcntl`` lock on ``out/.lock`` (raise :class:`VerifyError` if
    another process holds it). The lock file names the holder's pid."""
    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out / ".lock", os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            raise VerifyError(
                f"{out} is being written by another process (pid {holder}); wait for it to finish or use another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        try:
            yield
        finally:
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _manifest(campaign: Campaign) -> dict:
    from .._version import __version__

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


def _progress_bar(enabled: bool, console, total: int, completed: int, name: str):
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
    with folder_lock(out):
        return _run_locked(campaign, out, executor=executor, progress=progress, console=console, fresh=fresh, max_chunks=max_chunks)


def _run_locked(campaign, out: Path, **kwargs):
    """Run the campaign inside a timing recording (:mod:`timebound.walltime`) of its own, whose
    split of the wall time the report states; an enclosing recording (``timebound reproduce``)
    receives its totals afterwards."""
    parent = walltime.active()
    with walltime.recording() as rec:
        try:
            return _run_recorded(campaign, out, rec, parent, **kwargs)
        finally:
            if parent is not None:
                parent.absorb(rec, _PARENT_CATEGORIES)


# what an enclosing recording (a paper's, whose report splits compile, run, NetCDF, figures)
# receives of a verify session; bounds and writing fall in its "other"
_PARENT_CATEGORIES = ("compile", "run")


def _run_recorded(campaign, out: Path, rec: walltime.Recorder, parent: walltime.Recorder | None, *, executor, progress, console,
                  fresh, max_chunks):
    start = time.perf_counter()
    if fresh and out.exists():
        for sub in ("chunks",):
            shutil.rmtree(out / sub, ignore_errors=True)
        for f in ("manifest.json", "summary.parquet", "report.md", "timings.json"):
            (out / f).unlink(missing_ok=True)
    remove_stale_tmp(out)
    remove_stale_tmp(out / "chunks")
    manifest = _manifest(campaign)
    fingerprint = manifest["fingerprint"]
    claim_manifest(
        out / "manifest.json", manifest, VerifyError, fsync=True,
        mismatch=lambda old: (f"{out} holds a different campaign ({old.get('name')!r}, fingerprint "
                              f"{str(old.get('fingerprint', ''))[:12]}); use another --out, or --fresh to discard it"),
    )
    n_chunks = campaign.spec.n_chunks
    expected = {c: _expected_chunk(campaign, c, fingerprint) for c in range(n_chunks)}
    done, rejected, tables = [], [], {}
    for c in range(n_chunks):
        path = chunk_path(out, c)
        if not path.exists():
            continue
        df, reason = check_chunk(path, expected[c])
        if reason is None:
            done.append(c)
            tables[c] = df
        else:
            rejected.append((c, reason))
            path.unlink(missing_ok=True)
    todo = [c for c in range(n_chunks) if c not in tables]
    if max_chunks is not None:
        todo = todo[:max_chunks]
    done_runs = sum(len(campaign.chunk_runs(c)) for c in done)
    executor = executor or InProcessExecutor()
    computed = []
    prog, task = _progress_bar(progress, console, campaign.spec.runs, done_runs, campaign.spec.name)
    with prog:
        for chunk, table in executor.map_chunks(campaign, todo):
            with walltime.timed("writing"):
                _write_chunk(table, chunk_path(out, chunk), expected[chunk])
            computed.append(chunk)
            tables[chunk] = table
            prog.update(task, advance=len(table))
    chunks_wall = time.perf_counter() - start
    n_new = sum(len(campaign.chunk_runs(c)) for c in computed)
    finished = len(done) + len(computed) == n_chunks
    summary = diagnostics = None
    if finished:
        summary, diagnostics = _summary_timed(campaign, out, tables, rec)
        if parent is not None:
            parent.absorb(diagnostics, _PARENT_CATEGORIES)
    wall = time.perf_counter() - start
    timing = session_timing(rec, wall, chunks_wall, n_new, diagnostics, in_process=isinstance(executor, InProcessExecutor))
    _write_text(
        json.dumps({**timing, "chunks_computed": len(computed), "chunks_rejected": [{"chunk": c, "reason": r} for c, r in rejected]},
                   indent=2),
        out / "timings.json",
    )
    if not finished:
        return None
    _write_text(report_text(campaign, summary, timing=timing, computed=len(computed), reused=len(done)), out / "report.md")
    return VerifyOutcome(out, summary, tuple(sorted(computed)), tuple(done), wall, tuple(rejected), timing)


def _summary_timed(campaign, out: Path, tables, rec: walltime.Recorder):
    """The summary (written) and the recording of its diagnostic reruns: the explanation's
    re-simulations run in a recording of their own, added to ``rec`` as ``diagnostics``
    (so they are counted apart from the chunks' compile and run time)."""
    with walltime.recording() as diagnostics:
        summary = assemble_summary(campaign, out, tables)
    rec.add("diagnostics", diagnostics.summary()["wall"])
    with walltime.timed("writing"):
        _write_parquet(summary, out / "summary.parquet", fsync=True)
    return summary, diagnostics


def session_timing(rec: walltime.Recorder, wall: float, chunks_wall: float, runs: int, diagnostics: walltime.Recorder | None,
                   *, in_process: bool = True) -> dict:
    """What ``timings.json`` and the report state about a session: the wall time and its split
    (``compile``: tracing, C translation, ``cc``, XLA compiles; ``run``: the chunks' batch
    simulations; ``bounds``: the guarantees; ``diagnostics``: the explanation's reruns, with
    their count; ``writing``: chunk and summary files; ``other``: the rest, tables and summary
    assembly), the runs computed and their rate over the chunks' wall time, and the backend
    each chunk batch ran on (``None`` when the chunks ran in other processes: an executor's
    workers, not measured here)."""
    totals = rec.summary(wall)
    backends: dict = {}
    for sm in rec.simulations:
        key = f"{sm.backend} ({sm.backend_reason})" if sm.backend_reason else sm.backend
        backends[key] = backends.get(key, 0) + 1
    reruns = diagnostics.simulations if diagnostics is not None else []
    return {
        "wall_s": wall,
        "chunks_wall_s": chunks_wall,
        "runs_computed": runs,
        "runs_per_s": runs / chunks_wall if runs and chunks_wall > 0 else None,
        "backends": backends if (in_process or rec.simulations) else None,
        "split_s": {k: totals.get(k, 0.0) for k in ("compile", "run", "bounds", "diagnostics", "writing", "other")},
        "diagnostic_reruns": int(sum(sm.runs for sm in reruns)),
        "diagnostic_batches": len(reruns),
        "diagnostic_backends": sorted({sm.backend for sm in reruns}),
    }


def assemble_summary(campaign: Campaign, out: Path, tables: dict[int, pd.DataFrame] | None = None) -> pd.DataFrame:
    tables = tables or {}
    parts = [tables[c] if c in tables else pd.read_parquet(chunk_path(out, c)) for c in range(campaign.spec.n_chunks)]
    df = pd.concat(parts, ignore_index=True).sort_values("run", kind="stable").reset_index(drop=True)
    if len(df) != campaign.spec.runs or not np.array_equal(df["run"].to_numpy(), np.arange(campaign.spec.runs)):
        raise VerifyError(f"{out}: the chunk tables do not hold runs 0..{campaign.spec.runs - 1} exactly once")
    df = mark_unresolved(campaign, df)
    cause, text = explain_violations(campaign, df)
    df["cause"] = cause.astype(str)
    df["explanation"] = text.astype(str)
    return df


def largest_ratio(df: pd.DataFrame) -> np.ndarray:
    """``settling / bound`` per row, ``inf`` for a run that never settled or failed."""
    ratio = df["settling"].to_numpy(float) / df["bound"].to_numpy(float)
    bad = ~np.isfinite(df["settling"].to_numpy(float)) | (df["status"] != "ok").to_numpy()
    return np.where(bad, np.inf, ratio)


def timing_lines(timing: dict, computed: int, reused: int) -> list[str]:
    """The report's lines on a session (:func:`session_timing`): wall time and rate, backend,
    split of the wall time with the diagnostic reruns."""
    split = timing["split_s"]
    parts = ", ".join(f"{k} {split[k]:.2f} s" for k in ("compile", "run", "bounds", "diagnostics", "writing", "other"))
    rate = timing["runs_per_s"]
    rate_text = f"{timing['runs_computed']} runs computed in {timing['chunks_wall_s']:.2f} s of chunks" + (
        f" ({rate:,.0f} runs/s)" if rate is not None else "")
    backends = timing["backends"]
    if backends is None:
        backend_text = "the chunks ran in the executor's workers (their backend and split are not measured here)"
    elif backends:
        backend_text = "; ".join(f"{k}: {v} batch{'es' if v != 1 else ''}" for k, v in backends.items())
    else:
        backend_text = "no batch simulated this session"
    n_re = timing["diagnostic_reruns"]
    rerun_text = (f"{n_re} diagnostic reruns in {timing['diagnostic_batches']} batches "
                  f"({', '.join(timing['diagnostic_backends'])}), {split['diagnostics']:.2f} s" if n_re else "no diagnostic reruns")
    return [
        f"Wall time this session: {timing['wall_s']:.1f} s ({computed} chunks computed, {reused} reused from disk); {rate_text}.",
        f"Backend: {backend_text}.",
        f"Split of the wall time: {parts}; {rerun_text}.",
    ]


def report_text(campaign: Campaign, df: pd.DataFrame, *, timing: dict, computed: int, reused: int) -> str:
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
        from .explain import CAUSE_LABELS

        lines += ["", "Every violation counts, whatever its cause (the cause is a diagnosis).", "", "| cause | runs |", "|---|---|"]
        for k, v in viol["cause"].value_counts().sort_index().items():
            lines.append(f"| {CAUSE_LABELS.get(k, k)} | {v} |")
        lines += ["", "First violations:", ""]
        for _, r in viol.head(10).iterrows():
            lines.append(f"- run {r['run']} (seed {r['seed']}): {r['explanation']}")
    checked = df[df["bound_applicable"].to_numpy(bool)]
    if len(checked):
        # a run that never settled (or failed) while its bound applied counts as inf
        ratio = largest_ratio(checked)
        worst = checked.iloc[int(np.argmax(ratio))]
        settled = checked[np.isfinite(checked["settling"]) & (checked["status"] == "ok")]
        rng = (f"; settling time range of the settled runs {settled['settling'].min():.4g}..{settled['settling'].max():.4g} s"
               if len(settled) else "")
        n_uns = int(len(checked) - len(settled))
        lines += ["", f"Largest settling/bound ratio: {np.max(ratio):.4g} (run {int(worst['run'])}; runs that never settle or fail "
                  f"count as inf: {n_uns}){rng}."]
    from .verdict import judge

    lines += ["", judge(df).line()]
    from .stats import sampling_distribution, violation_statement

    n_viol = int((df["verdict"] == "violation").sum())
    lines += ["", violation_statement(len(df), n_viol, sampling_distribution(spec)).text()]
    lines += ["", *timing_lines(timing, computed, reused), ""]
    return "\n".join(lines)
