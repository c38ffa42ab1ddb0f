"""tune survives kill -9 (issue 25): a study killed mid-run (SIGKILL, a separate process) and
resumed loses no finished trial, re-evaluates only what was not finished, and ends with the
trials (parameters and objective values, bit for bit) and the choice of an uninterrupted run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from timebound.tune import load_tune_spec, run_tune

STUDY = """
name = "ftsc-kill"
scenario = "zhao2010/case1"
case = "ftsc"
overrides = { "reference.params.delay" = [0.0, 0.0] }
t1 = 3.0
dt = 1e-3
runs = 4
band = 1e-3
seed = 3
initial = { kind = "box", half_width = 1.0 }

[[gains]]
name = "K1"
path = "controller.params.k1"
low = 1.0
high = 4.0

[[gains]]
name = "K2"
path = "controller.params.k2"
low = 1.0
high = 4.0

[[objectives]]
metric = "u_peak"

[[constraints]]
kind = "bound"
max = 2.0
over = "nominal"

[[constraints]]
kind = "hypotheses"

[budget]
trials = 12
startup_trials = 4
batch = 1
"""


def _trials(outcome):
    return [(r.number, r.params, tuple(r.evaluation.objectives), tuple(r.evaluation.violations)) for r in outcome.trials]


@pytest.mark.slow
def test_tune_killed_mid_study_resumes_to_the_uninterrupted_result(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(STUDY)
    spec = load_tune_spec(path)
    clean = run_tune(spec, tmp_path / "clean", verify=False)
    assert clean.complete and len(clean.trials) == 12

    out = tmp_path / "killed"
    env = dict(os.environ, PYTHONUNBUFFERED="1", PYTHONPATH=str(Path(__file__).parents[1] / "src"))
    cmd = [sys.executable, "-m", "timebound.cli", "tune", str(path), "--out", str(out), "--no-verify"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    seen, deadline = [], time.monotonic() + 300
    try:
        for line in proc.stdout:
            seen.append(line)
            if "trial 5/12" in line or time.monotonic() > deadline:
                break
    finally:
        os.kill(proc.pid, signal.SIGKILL)  # mid-study: trial 6 is being evaluated
        proc.wait()
    assert proc.returncode == -signal.SIGKILL and any("trial 5/12" in s for s in seen), "".join(seen)[-2000:]

    resumed = run_tune(spec, out, verify=False)
    assert resumed.complete and len(resumed.trials) == 12
    # nothing finished before the kill is evaluated again: at most the trial in flight and the 6 not started
    assert 7 - 1 <= resumed.evaluated <= 12 - 5, resumed.evaluated
    assert _trials(resumed) == _trials(clean)
    assert resumed.chosen == clean.chosen
