"""Resume trusts only chunks that pass their fingerprint check.

A small packaged campaign (the PD double integrator, 12 runs in 3 chunks of 4) is run
once; chunk files are then emptied, truncated, replaced by another seed's chunk or edited,
and a resume must recompute exactly those, ending with the same summary as the clean run.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import stat

import pandas as pd
import pytest

from timebound.verify import VerifyError, get_campaign, run_verify
from timebound.verify.runner import CHUNK_META_KEY, chunk_path, folder_lock, read_chunk


def _camp(seed=None):
    kw = {"runs": 12, "chunk_size": 4}
    if seed is not None:
        kw["seed"] = seed
    return get_campaign("pd-double-integrator", **kw)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean")
    res = run_verify(_camp(), out, progress=False)
    other = tmp_path_factory.mktemp("other_seed")
    run_verify(_camp(seed=99), other, progress=False)
    return out, res, other


def _copy(src, dst):
    dst.mkdir(parents=True, exist_ok=True)
    for p in src.rglob("*"):
        if p.is_file() and p.name != ".lock":
            q = dst / p.relative_to(src)
            q.parent.mkdir(parents=True, exist_ok=True)
            q.write_bytes(p.read_bytes())


def test_chunks_carry_a_fingerprint(clean):
    out, res, _ = clean
    camp = _camp()
    _, meta = read_chunk(chunk_path(out, 1))
    assert meta["campaign"] == camp.fingerprint() and meta["chunk"] == 1
    assert meta["runs"] == [4, 5, 6, 7]
    from timebound.verify import run_seed

    assert meta["seeds"] == [run_seed(camp.spec.seed, k) for k in range(4, 8)]
    assert len(meta["checksum"]) == 64
    assert res.chunks_rejected == ()


def test_bad_chunks_are_recomputed(clean, tmp_path):
    out, res, other = clean
    _copy(out, tmp_path)
    chunk_path(tmp_path, 0).write_bytes(b"")  # empty
    raw = chunk_path(out, 1).read_bytes()
    chunk_path(tmp_path, 1).write_bytes(raw[: len(raw) // 2])  # truncated
    chunk_path(tmp_path, 2).write_bytes(chunk_path(other, 2).read_bytes())  # another seed's chunk
    again = run_verify(_camp(), tmp_path, progress=False)
    reasons = dict(again.chunks_rejected)
    assert sorted(reasons) == [0, 1, 2] and again.chunks_computed == (0, 1, 2)
    assert reasons[0] == "empty file"
    assert reasons[1].startswith("unreadable")
    assert "another campaign" in reasons[2]
    pd.testing.assert_frame_equal(again.summary, res.summary, check_exact=True)
    # the recomputed chunks pass on the next resume
    third = run_verify(_camp(), tmp_path, progress=False)
    assert third.chunks_computed == () and third.chunks_rejected == ()


def test_edited_or_unfingerprinted_chunk_is_recomputed(clean, tmp_path):
    import pyarrow.parquet as pq

    out, res, _ = clean
    _copy(out, tmp_path)
    # same fingerprint, one value changed: the checksum catches it
    table = pq.read_table(chunk_path(out, 1))
    df = table.to_pandas()
    df.loc[0, "settling"] = df.loc[0, "settling"] + 1.0
    import pyarrow as pa

    edited = pa.Table.from_pandas(df, preserve_index=False).replace_schema_metadata(table.schema.metadata)
    pq.write_table(edited, chunk_path(tmp_path, 1))
    # a plain Parquet file with the right rows but no fingerprint
    pd.read_parquet(chunk_path(out, 2)).to_parquet(chunk_path(tmp_path, 2), index=False)
    # a chunk moved to another index
    chunk_path(tmp_path, 0).write_bytes(chunk_path(out, 1).read_bytes())
    again = run_verify(_camp(), tmp_path, progress=False)
    reasons = dict(again.chunks_rejected)
    assert "checksum" in reasons[1]
    assert reasons[2] == "no fingerprint"
    assert "another chunk" in reasons[0]
    pd.testing.assert_frame_equal(again.summary, res.summary, check_exact=True)
    assert CHUNK_META_KEY in pq.read_schema(chunk_path(tmp_path, 2)).metadata


def test_stale_tmp_files_are_removed_and_files_respect_umask(clean, tmp_path):
    out, _, _ = clean
    _copy(out, tmp_path)
    stale = [tmp_path / ".summary.parquet.abc123.tmp", tmp_path / "chunks" / ".chunk_000001.parquet.x9y8.tmp"]
    for f in stale:
        f.write_bytes(b"partial")
    keep = tmp_path / "notes.tmp"  # not one of ours (no leading dot): left alone
    keep.write_text("mine")
    old = os.umask(0o022)
    try:
        chunk_path(tmp_path, 2).unlink()
        run_verify(_camp(), tmp_path, progress=False)
    finally:
        os.umask(old)
    assert not any(f.exists() for f in stale) and keep.exists()
    for f in (chunk_path(tmp_path, 2), tmp_path / "summary.parquet", tmp_path / "report.md"):
        assert stat.S_IMODE(f.stat().st_mode) == 0o644, f


def _hold_lock(path, ready, release):
    from pathlib import Path

    with folder_lock(Path(path)):
        ready.set()
        release.wait(60)


def test_second_writer_is_refused_even_with_fresh(clean, tmp_path):
    out, _, _ = clean
    _copy(out, tmp_path)
    ctx = mp.get_context("spawn")
    ready, release = ctx.Event(), ctx.Event()
    proc = ctx.Process(target=_hold_lock, args=(str(tmp_path), ready, release))
    proc.start()
    try:
        assert ready.wait(120)
        with pytest.raises(VerifyError, match=rf"being written by another process \(pid {proc.pid}\)"):
            run_verify(_camp(), tmp_path, progress=False, fresh=True)
        # --fresh did not delete the other writer's chunks
        assert all(chunk_path(tmp_path, c).exists() for c in range(3))
    finally:
        release.set()
        proc.join(60)
    # once the holder is gone the folder is usable again
    assert run_verify(_camp(), tmp_path, progress=False).chunks_computed == ()


def test_unreadable_manifest_is_a_clear_error(clean, tmp_path):
    out, _, _ = clean
    _copy(out, tmp_path)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(VerifyError, match="manifest.json is unreadable"):
        run_verify(_camp(), tmp_path, progress=False)
    json.loads((out / "manifest.json").read_text())
