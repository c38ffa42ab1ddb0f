"""A tune study on the MuJoCo plant (examples/tune/panda_mujoco_friction.toml): RFTSC's gains on
the Panda with joint friction unknown to the controller, Theorem 2's bound kept at <= 1 s and the
measured settling on MuJoCo within it."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

pytestmark = [pytest.mark.requires_mujoco, pytest.mark.requires_robots]

STUDY = Path(__file__).resolve().parents[1] / "examples" / "tune" / "panda_mujoco_friction.toml"


@pytest.mark.slow
def test_friction_study_keeps_the_bound_and_the_measured_settling_within_it(tmp_path):
    from timebound.cli import main

    rc = main(["tune", str(STUDY), "--trials", "2", "--no-verify", "--out", str(tmp_path), "--no-progress"])
    assert rc == 0
    text = (tmp_path / "report.md").read_text()
    bound = float(re.search(r"zhao2010 Theorem 2: ([0-9.eE+-]+) s \(run nominal\)", text).group(1))
    assert 0.0 < bound <= 1.0
    settling, own_bound = (float(x) for x in re.search(r"settling ([0-9.eE+-]+) s vs bound ([0-9.eE+-]+) s", text).groups())
    assert settling <= own_bound
    assert "waived: ['(A3) covers the model error']" in text
    assert (tmp_path / "tuned_scenario.toml").is_file()
