"""The MuJoCo plant on the native backend (sim/_mujoco_native.py, plants/_mujoco_ffi.py): per-slot
mjData in a batch, a cache key free of this process's addresses, the applied (clamped) torque."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytestmark = [pytest.mark.requires_mujoco, pytest.mark.requires_robots]


def _demo(t1=0.5, **plant):
    from timebound.scenarios import load_scenario

    scen = load_scenario("demo/computed_torque").with_overrides({"simulation.t1": t1})
    return scen.with_overrides({"plant": {"type": "mujoco", "params": {"model": "feng_yu_man_arm", **plant}}}).build()


def test_native_batch_lanes_equal_single_runs_bit_for_bit():
    """Six lanes (more than the driver's threads: slots are reused, their mjData reset per run),
    each with its own friction and damping: every lane equals its single native run bit for bit,
    though the lanes ran concurrently on per-slot model copies."""
    from timebound.sim import simulate, simulate_batch, stack_systems

    frictions, dampings = (0.0, 2.0, 0.5, 4.0, 1.0, 3.0), (0.0, 0.3, 1.0, 0.0, 2.0, 0.1)
    loops = [_demo(frictionloss=f, damping=d)[0] for f, d in zip(frictions, dampings)]
    _, x0, cfg = _demo()
    x0s = np.stack([x0 + 0.01 * i for i in range(len(loops))])
    batch = simulate_batch(stack_systems(loops), x0s, cfg, vary_system=True, backend="native", progress=False)
    assert batch.attrs["backend"] == "native"
    for i, loop in enumerate(loops):
        single = simulate(loop, x0s[i], cfg, backend="native")
        np.testing.assert_array_equal(batch[i]["q"], single["q"])
        np.testing.assert_array_equal(batch[i]["u"], single["u"])
    spread = [float(np.max(np.abs(batch[i]["q"] - batch[0]["q"]))) for i in range(1, len(loops))]
    assert min(spread) > 1e-6  # the lanes really differ: a shared model would have mixed them


def test_native_program_key_and_source_hold_no_address():
    """Two loops built apart (two compiled MuJoCo models at different addresses) get one program:
    the same key, and a generated C that names neither model's address."""
    from timebound.sim.native import NativeProgram

    (a, _, cfg), (b, _, _) = _demo(), _demo()
    pa, pb = a.plant.model, b.plant.model
    assert pa.model._address != pb.model._address
    prog_a, prog_b = NativeProgram(a, cfg, pretrace=False), NativeProgram(b, cfg, pretrace=False)
    assert prog_a.key == prog_b.key
    for addr in (pa.model._address, pa.data._address, pb.model._address, pb.data._address):
        assert str(addr) not in prog_a.source


COLD = textwrap.dedent("""
    import json, time
    t = time.perf_counter()
    from timebound.scenarios import load_scenario
    from timebound.sim import simulate
    from timebound.sim._cache import program_cache
    scen = load_scenario("demo/computed_torque").with_overrides({"simulation.t1": 0.2})
    loop, x0, cfg = scen.with_overrides({"plant": {"type": "mujoco", "params": {"model": "feng_yu_man_arm"}}}).build()
    res = simulate(loop, x0, cfg, backend="native")
    prog = list(program_cache().programs.values())[0]
    print(json.dumps({"cached": prog.timings["cached"], "key": prog.key, "q": res["q"][-1].tolist(), "s": time.perf_counter() - t}))
""")


@pytest.mark.slow
def test_a_new_process_finds_the_library_of_an_earlier_one(tmp_path):
    """Two fresh processes on one cache folder: the first builds the handler and the program, the
    second compiles nothing (same key) and computes the same bits."""
    import json

    env = dict(os.environ, TIMEBOUND_CACHE=str(tmp_path / "cache"))
    runs = [json.loads(subprocess.run([sys.executable, "-c", COLD], env=env, capture_output=True, text=True, check=True).stdout.splitlines()[-1])
            for _ in range(2)]
    assert runs[0]["cached"] is False and runs[1]["cached"] is True
    assert runs[0]["key"] == runs[1]["key"]
    assert runs[0]["q"] == runs[1]["q"]


def test_u_applied_is_the_torque_mujoco_applies():
    """``u_applied`` is the command clamped to the motors' ctrlrange (a hand clamp of ``u``) and
    MuJoCo's own ``actuator_force`` at the recorded states (the Python bindings), while ``u``
    keeps the command, which exceeds the limit here."""
    from timebound.sim import simulate

    limit = np.array([40.0, 8.0])
    loop, x0, cfg = _demo(t1=0.3, torque_limit=limit.tolist())
    res = simulate(loop, x0, cfg)
    u, applied = np.asarray(res["u"]), np.asarray(res["u_applied"])
    assert np.max(np.abs(u) - limit) > 1.0  # the clamp is active
    np.testing.assert_array_equal(applied, np.clip(u, -limit, limit))
    plant = loop.plant
    params = [np.asarray(getattr(plant, f)) for f in ("armature", "damping", "frictionloss", "torque_limit", "payload_mass", "payload_com", "table_height", "contact_timeconst")]
    q, qd = np.asarray(res["q"]), np.asarray(res["qd"])
    for k in range(0, len(res.time), max(1, len(res.time) // 10)):
        force = plant.model.forward(q[k], qd[k], u[k], np.zeros(2), params)[2]
        np.testing.assert_array_equal(force, applied[k])
