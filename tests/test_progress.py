"""Progress bars: off when not a terminal; per paper and case on ``reproduce``; per slice or
chunk on a long ``simulate_batch``, without changing any result."""

from __future__ import annotations

import io
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest
from rich.console import Console

import timebound as tb
from timebound import progressbar
from timebound.cli import build_parser
from timebound.cli.reproduce import run_papers_with_progress
from timebound.papers import Paper, PaperCatalogue, use_paper_catalogue
from timebound.plants import IntegratorChain
from timebound.report.paper_report import PaperReport
from timebound.signals import Constant
from timebound.sim import native

CFG = tb.SimConfig(t1=1.0, dt=1e-3, save_every=100)


def _loop(kp=4.0, kd=4.0):
    return tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(kp, kd), reference=Constant([0.0]))


class _TTY(io.StringIO):
    def isatty(self):
        return True


def _recording_console():
    return Console(file=io.StringIO(), force_terminal=True, width=120)


def test_off_when_not_a_terminal(monkeypatch):
    monkeypatch.delenv("TIMEBOUND_NO_PROGRESS", raising=False)
    monkeypatch.setenv("TERM", "xterm")
    monkeypatch.setattr(sys, "stdout", io.StringIO())
    assert not progressbar.on_terminal()
    monkeypatch.setenv("FORCE_COLOR", "1")  # colour forced in a CI log is not a terminal
    assert not progressbar.on_terminal()
    monkeypatch.setattr(sys, "stdout", _TTY())
    assert progressbar.on_terminal()
    monkeypatch.setenv("TIMEBOUND_NO_PROGRESS", "1")
    assert not progressbar.on_terminal()
    monkeypatch.delenv("TIMEBOUND_NO_PROGRESS")
    monkeypatch.setenv("TERM", "dumb")
    assert not progressbar.on_terminal()
    # nothing is drawn, and a job is a no-op
    with progressbar.job("work", total=3) as line:
        assert not line.shown
        line.advance(1)
    assert sys.stdout.getvalue() == ""
    assert build_parser().parse_args(["reproduce", "--no-progress", "demo"]).no_progress


def test_reproduce_shows_the_paper_and_each_case(tmp_path, monkeypatch):
    seen = []

    def reproduce(out_dir, *, fast=False):
        for case in ("case_a", "case_b"):
            tb.simulate(_loop(), np.array([1.0, 0.0]), CFG, name=case, backend="xla")
            seen.append(progressbar.shown_lines())
        return PaperReport("demo", "", "", [], pd.DataFrame())

    paper = Paper("demo", reproduce)  # the demo paper's scenario files, a stand-in reproduction
    args = build_parser().parse_args(["reproduce", "demo", "--out", str(tmp_path)])
    with use_paper_catalogue(PaperCatalogue({"demo": paper})), progressbar.display(True, console=_recording_console()):
        reports = list(run_papers_with_progress([paper], tmp_path, args, Console(file=io.StringIO())))
    assert [p.id for p, _ in reports] == ["demo"]
    assert seen[0] == {"papers": (0, 1), "demo: case_a": (1, None)}
    assert seen[1] == {"papers": (0, 1), "demo: case_b": (2, None)}


@pytest.mark.parametrize("backend", ["native", "xla"])
def test_a_batch_bar_advances_per_slice_and_changes_no_result(backend, monkeypatch):
    if backend == "native" and not native.native_available():
        pytest.skip("no C compiler")
    monkeypatch.setattr("os.cpu_count", lambda: 1)  # slices of 4 lane chunks (256 runs)
    rng = np.random.default_rng(3)
    B = 600
    x0s = np.column_stack([rng.uniform(-1, 1, B), np.zeros(B)])
    arrays, static = eqx.partition(tb.stack_systems([_loop()]), eqx.is_array)
    systems = eqx.combine(jax.tree.map(lambda a: jnp.repeat(a, B, axis=0), arrays), static)
    kp = rng.uniform(1.0, 9.0, (B, 1))  # gains per run
    systems = eqx.tree_at(lambda s: (s.controller.kp, s.controller.kd), systems, (jnp.asarray(kp), jnp.asarray(2 * np.sqrt(kp))))
    chunk = None if backend == "native" else 250
    quiet = tb.simulate_batch(systems, x0s, CFG, vary_system=True, backend=backend, chunk_size=chunk, progress=False)
    steps = []
    real_advance = progressbar.Job.advance
    monkeypatch.setattr(progressbar.Job, "advance", lambda self, n=1: (steps.append(n), real_advance(self, n)))
    with progressbar.display(True, console=_recording_console()):
        shown = tb.simulate_batch(systems, x0s, CFG, vary_system=True, backend=backend, chunk_size=chunk, progress=True)
    assert steps == ([256, 256, 88] if backend == "native" else [250, 250, 100])
    assert shown.attrs["backend"] == backend
    for key in quiet.signals:
        np.testing.assert_array_equal(shown.signals[key], quiet.signals[key])
    np.testing.assert_array_equal(shown.status, quiet.status)
    np.testing.assert_array_equal(shown.settling_online, quiet.settling_online)
