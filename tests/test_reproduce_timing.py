"""Where reproduce's wall time goes (timebound.walltime): per simulation the backend that ran
it, why, where its program came from and its compile and run seconds; per paper the split
into compile / run / NetCDF / figures / other, in summary.json, report.md and index.md."""

from __future__ import annotations

import json
import os
import time

import numpy as np
import pandas as pd
import pytest

import timebound as tb
from timebound import walltime
from timebound.sim import ProgramCache, use_program_cache
from timebound.papers import Paper, PaperCatalogue, get_paper, run_paper, use_paper_catalogue
from timebound.plants import IntegratorChain
from timebound.report import update_index
from timebound.report.paper_report import PaperReport, save_figure
from timebound.signals import Constant

CFG = tb.SimConfig(t1=0.5, dt=1e-3, save_every=50)


def _loop(kp=4.0, kd=4.0):
    return tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(kp, kd), reference=Constant([0.0]))


def test_nothing_is_kept_outside_a_recording():
    assert walltime.active() is None
    with walltime.timed("netcdf"), walltime.simulation("x", 1) as sim:
        sim.ran("xla", "requested")
    assert walltime.active() is None


def test_timed_adds_the_block_to_its_category():
    with walltime.recording() as rec:
        with walltime.timed("figures"):
            time.sleep(0.05)
    assert 0.05 <= rec.totals["figures"] < 1.0
    s = rec.summary()
    assert s["wall"] >= s["figures"] and s["other"] >= 0.0
    assert s["wall"] == pytest.approx(sum(s[k] for k in ("compile", "run", "netcdf", "figures", "other")), abs=2e-3)


def test_xla_simulations_compile_once_per_structure():
    x0 = np.array([1.0, 0.0])
    cfg = tb.SimConfig(t1=0.5, dt=1e-3, save_every=25)  # a config no other test jits: the first call compiles
    with walltime.recording() as rec:
        tb.simulate(_loop(), x0, cfg, name="first", backend="xla")
        tb.simulate(_loop(kp=9.0), x0, cfg, name="new gain", backend="xla")  # a float gain: same program
    first, second = rec.simulations
    assert (first.name, first.backend, first.backend_reason, first.runs) == ("first", "xla", "requested", 1)
    assert first.program in ("compiled", "disk cache") and first.compile_s > 0.0
    assert second.program == "reused" and second.compile_s == 0.0
    assert rec.totals["compile"] >= first.compile_s - 5e-4  # compile_s is rounded to the millisecond
    assert rec.totals["run"] == pytest.approx(first.run_s + second.run_s, abs=2e-3)


@pytest.mark.requires_cc
def test_native_programs_are_built_then_reused(tmp_path):
    with use_program_cache(ProgramCache(tmp_path / "native")):
        _built_then_reused()


def _built_then_reused():
    x0s = np.array([[1.0, 0.0], [0.5, 0.0]])
    cfg = tb.SimConfig(t1=0.25, dt=1e-3, save_every=50, bands=(1e-2, 3e-3))  # a config no other test builds
    with walltime.recording() as rec:
        b = tb.simulate_batch(tb.stack_systems([_loop(), _loop(kp=9.0)]), x0s, cfg, vary_system=True, name="pair", backend="native")
        tb.simulate_batch(tb.stack_systems([_loop(kp=2.0), _loop(kp=3.0)]), x0s, cfg, vary_system=True, name="again", backend="native")
    assert b.attrs["backend"] == "native"
    built, reused = rec.simulations
    assert (built.name, built.backend, built.runs, built.program) == ("pair", "native", 2, "built")
    assert built.compile_s > 0.0 and built.run_s >= 0.0
    assert reused.program == "reused" and reused.compile_s < built.compile_s


def test_reproduce_records_time_and_backend_per_simulation(tmp_path, monkeypatch):
    def reproduce(out_dir, *, fast=False):
        res = tb.simulate(_loop(), np.array([1.0, 0.0]), CFG, name="case_a", backend="xla")
        res.save(out_dir / "case_a.nc")
        import matplotlib.pyplot as plt

        save_figure(plt.figure(), out_dir / "fig")
        return PaperReport("demo", "", "", [], pd.DataFrame())

    with use_paper_catalogue(PaperCatalogue({"demo": Paper("demo", reproduce)})):
        rep = run_paper("demo", tmp_path / "demo")
    summary = json.loads((tmp_path / "demo" / "summary.json").read_text())
    t = summary["timing"]
    assert t["wall"] == pytest.approx(rep.wall_time_s, abs=1e-3) and t["netcdf"] > 0 and t["figures"] > 0
    assert t["cpu"] > 0
    assert [(s["name"], s["backend"], s["backend_reason"]) for s in summary["simulations"]] == [("case_a", "xla", "requested")]
    md = (tmp_path / "demo" / "report.md").read_text()
    assert "## Timing and backends" in md and "| case_a | 1 | xla |" in md
    index = update_index(tmp_path).read_text()
    assert "simulations by backend" in index and "| xla 1 |" in index
    assert "| case_a | 1 | xla |" in index


# --- reproduce --jobs N: papers side by side in worker processes ---------------------------------
def test_jobs_order_longest_first_and_bad_values(tmp_path):
    from timebound.cli import reproduce_jobs as jobs
    from timebound.cli import build_parser

    (tmp_path / "demo").mkdir()
    (tmp_path / "demo" / "summary.json").write_text(json.dumps({"wall_time_s": 500.0}))
    assert jobs.expected_s("demo", tmp_path) == 500.0  # the previous run's wall time wins
    assert jobs.expected_s("zhao2010", tmp_path) == jobs.EXPECTED_S["zhao2010"]
    assert jobs.expected_s("not_packaged", tmp_path) == max(jobs.EXPECTED_S.values())
    assert build_parser().parse_args(["reproduce", "--jobs", "2"]).jobs == 2
    assert build_parser().parse_args(["reproduce"]).jobs == 1
    for bad in ("0", "-1", "two"):
        with pytest.raises(SystemExit):
            build_parser().parse_args(["reproduce", "--jobs", bad])
    with pytest.raises(ValueError, match="jobs = 0"):
        next(jobs.run_papers_parallel([], tmp_path, jobs=0))


def test_a_worker_takes_its_share_of_the_openmp_threads(monkeypatch):
    """Two workers on the cores: each worker's OpenMP batches get OMP_NUM_THREADS = its share
    (set before any batch library loads); a user's own setting is kept."""
    from timebound.cli import reproduce_jobs as jobs

    monkeypatch.setattr(jobs, "run_paper", lambda paper_id, out_dir, fast: os.environ.get("OMP_NUM_THREADS"))
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setenv("TIMEBOUND_NO_PROGRESS", "0")
    assert jobs.paper_worker("demo", "unused", False, (), 3) == "3"
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    assert jobs.paper_worker("demo", "unused", False, (), 3) == "7"
    if hasattr(os, "sched_getaffinity"):  # Linux: the cores this process may run on
        assert jobs.usable_cores() == len(os.sched_getaffinity(0))


@pytest.mark.slow
def test_a_paper_in_a_worker_process_gives_the_sequential_outputs(tmp_path):
    """The demo paper run by a worker process (spawned, own JAX) has the claims and metrics of
    the same paper run here."""
    from timebound.cli import reproduce_jobs as jobs

    (done,) = list(jobs.run_papers_parallel([get_paper("demo")], tmp_path / "par", jobs=2))
    here = run_paper("demo", tmp_path / "seq" / "demo")
    paper, rep = done
    assert paper.id == "demo" and (tmp_path / "par" / "demo" / "summary.json").is_file()
    assert [(c.id, c.verdict, c.measured) for c in rep.claims] == [(c.id, c.verdict, c.measured) for c in here.claims]
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "par" / "demo" / "metrics.csv"), pd.read_csv(tmp_path / "seq" / "demo" / "metrics.csv"))
    assert [s["backend"] for s in rep.simulations] == [s["backend"] for s in here.simulations]


def test_a_paper_whose_verify_folder_is_busy_is_a_clear_error_not_a_traceback(tmp_path, capsys):
    """Another process writing a paper's verify folder (two `reproduce` into one --out): the
    command names the folder and exits 2, with no traceback."""
    from timebound.cli import main
    from timebound.verify.runner import folder_lock

    def reproduce(out_dir, *, fast=False):
        with folder_lock(out_dir / "verify"):  # the paper's own verify session
            raise AssertionError("never reached: the folder is held")

    held = tmp_path / "demo" / "verify"
    held.mkdir(parents=True)
    with use_paper_catalogue(PaperCatalogue({"demo": Paper("demo", reproduce)})), folder_lock(held):
        rc = main(["reproduce", "demo", "--out", str(tmp_path), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "being written by another process" in err and str(held) in err and "Traceback" not in err
