"""Every packaged scenario and every case runs from ``timebound simulate``.

Both auv2019 scenarios used to crash there: ``Scenario.build()`` did not attach the
controller's simulation oracle that the paper's reproduce code attached by hand.
The runs are shortened with ``--t1`` to two saved points, so the test checks that each
loop builds, compiles and steps, not the paper's results.
"""

from __future__ import annotations

import math

import pytest
import xarray as xr

from timebound.cli import main
from timebound.scenarios import load_scenario, packaged_scenarios


# in the default run: both auv2019 files (the crash item 5) and the first file of
# every other paper; every other scenario and case (31 distinct structures, 83 runs in all,
# 20-60 s of compilation each on a loaded machine) runs with -m slow.
def _runs():
    """Every packaged scenario (no case) and every case."""
    out, papers = [], set()
    for sid in packaged_scenarios():
        scen = load_scenario(sid)
        paper = sid.split("/")[0]
        for case, sc in [(None, scen)] + [(c, scen.case(c)) for c in scen.case_names()]:
            default = case is None and (paper == "auv2019" or paper not in papers)
            papers.add(paper)
            marks = [] if default else [pytest.mark.slow]
            out.append(pytest.param(sid, case, sc.simulation, marks=marks, id=f"{sid}:{case or '-'}"))
    return out


RUNS = _runs()


def test_every_packaged_scenario_and_case_is_listed():
    # 21 packaged files with 62 cases between them (counted in the files, not by this code)
    assert len({p.values[0] for p in RUNS}) == len(packaged_scenarios()) >= 21
    assert sum(p.values[1] is not None for p in RUNS) >= 62
    # both auv2019 files (which crashed here) and one file of every paper are in the default run
    default = {p.values[0] for p in RUNS if not p.marks}
    assert default >= {"auv2019/deadzone", "auv2019/no_deadzone"}
    assert {s.split("/")[0] for s in default} == {s.split("/")[0] for s in packaged_scenarios()}


@pytest.mark.parametrize("sid,case,sim", RUNS)
def test_simulate_runs_every_packaged_scenario_and_case(sid, case, sim, tmp_path, capsys):
    tick = sim.Ts or sim.dt
    t1 = sim.t0 + 2 * tick * sim.save_every
    out = tmp_path / "run.nc"
    argv = ["simulate", sid, "--t1", repr(t1), "--out", str(out)] + (["--case", case] if case else [])
    rc = main(argv)
    text = capsys.readouterr()
    assert rc == 0, text.err + text.out
    assert "status=ok" in text.out
    ds = xr.open_dataset(out, engine="h5netcdf")
    assert ds.sizes["time"] == 3
    assert math.isclose(float(ds["time"][-1]), t1, rel_tol=1e-9, abs_tol=1e-12)
    ds.close()


def test_t1_override_is_validated(capsys):
    assert main(["simulate", "demo/computed_torque", "--t1", "0.0105", "--out", "/tmp/unused.nc"]) == 2
    err = capsys.readouterr().err
    assert "--t1" in err and "t1" in err and "multiple" in err
