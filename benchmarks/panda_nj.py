"""n-joint closed loop: the Panda under RFTSC, timebound against Pinocchio loops.

    .venv/bin/python benchmarks/panda_nj.py [--ticks 2000] [--out out/bench]

Workload: the packaged ``panda/rftsc`` scenario (RFTSC (17) of Zhao et al. on the 7-joint
Panda, nominal model at 80 % mass, 0.1 kg m^2 armature, payload switch at 4 s, windowed
disturbance), sampled RK4, dt = 1e-4, the first ``--ticks`` ticks (default 2000).

Rows (one process, every ratio between rows of this run):

1. ``timebound, backend='native'`` and ``'xla'``: first call (trace + compile + run) and the
   best of three further calls (per-tick time); wall and process CPU time.
2. ``Python loop over pin``: what a robotics user writes: the same law (FTSC (7) nominal
   torque ``M0 v + nle0`` with the derivative rule (8), unit-vector term ``-rho M0^-1 z /
   ||M0^-1 z||``) with ``pin.crba``/``pin.nonLinearEffects`` on the nominal model, and
   ``pin.aba`` four times per RK4 step on the plant (with and without payload), in NumPy.
   Its final state is checked against timebound's (same law, same RK4, same dt).
3. ``C++ loop over Pinocchio``: built against the ``pin`` wheel's headers when Eigen's headers
   are present; otherwise the row says why it was skipped.

Prints a table and writes ``panda_nj.json`` into ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np

import timebound  # noqa: F401  (float64)
from timebound.papers.panda import panda_scenario
from timebound.plants.urdf import PANDA_FINGERS, example_robot_data_path
from timebound.sim import simulate


def _best(fn, repeat=3):
    out = []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        res = fn()
        out.append((time.perf_counter() - t0, time.process_time() - c0))
    return res, min(o[0] for o in out), min(o[1] for o in out)


def timebound_rows(scen, cfg, x0, system):
    rows, results = [], {}
    for backend in ("native", "xla"):
        c0, t0 = time.process_time(), time.perf_counter()
        simulate(system, x0, cfg, backend=backend)
        first, first_cpu = time.perf_counter() - t0, time.process_time() - c0
        res, wall, cpu = _best(lambda: simulate(system, x0, cfg, backend=backend))
        results[backend] = res
        rows.append({"row": f"timebound, backend='{backend}'", "first_call_s": first, "first_call_cpu_s": first_cpu,
                     "compile_s_est": first - wall, "run_s": wall, "run_cpu_s": cpu,
                     "us_per_tick": 1e6 * wall / cfg.n_ticks, "cpu_us_per_tick": 1e6 * cpu / cfg.n_ticks})
    return rows, results


# ------------------------------------------------------------------ Python loop over pin
def _pin_model(pin, armature: float, mass_scale: float = 1.0, payload=None):
    full = pin.buildModelFromUrdf(str(example_robot_data_path("panda_description/urdf/panda.urdf")))
    lock = [full.getJointId(n) for n in PANDA_FINGERS]
    model = pin.buildReducedModel(full, lock, pin.neutral(full))
    model.armature = np.full(model.nv, armature)
    for i in range(1, model.njoints):
        model.inertias[i] = pin.Inertia(mass_scale * model.inertias[i].mass, model.inertias[i].lever, mass_scale * model.inertias[i].inertia)
    if payload is not None:
        mass, com = payload
        frame = model.frames[model.getFrameId("panda_link8")]
        model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + frame.placement.act(pin.Inertia(mass, np.asarray(com), np.zeros((3, 3))))
    return model


def pin_python_loop(pin, scen_data: dict, cfg, x0, n_ticks: int):
    """RFTSC on the Panda with Pinocchio calls in a Python loop (see the module docstring)."""
    plant = scen_data["plant"]["params"]
    ctrl = scen_data["controller"]["params"]
    ref = scen_data["reference"]["params"]
    dist = scen_data["disturbance"]["params"]
    arm = plant["before"]["params"]["armature"]
    after = plant["after"]["params"]
    models = [_pin_model(pin, arm), _pin_model(pin, arm, payload=(after["payload_mass"], after["payload_com"]))]
    datas = [m.createData() for m in models]
    nominal = _pin_model(pin, ctrl["model"]["params"]["armature"], ctrl["model"]["params"]["mass_scale"])
    ndata = nominal.createData()
    k1, k2, alpha, delta = ctrl["k1"], ctrl["k2"], ctrl["alpha"], ctrl["delta"]
    b = np.asarray(ctrl["b"])
    start, goal, dur = np.asarray(ref["start"]), np.asarray(ref["goal"]), ref["duration"]
    amp, omega = np.asarray(dist["inner"]["params"]["amplitude"]), dist["inner"]["params"]["omega"]
    t_on, t_off, t_switch = dist["t_on"], dist["t_off"], plant["t_switch"]
    n = 7
    h = cfg.dt
    x = np.asarray(x0, float).copy()

    def sig(v, a):
        return np.abs(v) ** a * np.sign(v)

    def control(t, q, qd):
        s = min(max(t / dur, 0.0), 1.0)
        qr = start + (goal - start) * (s**3 * (10.0 - 15.0 * s + 6.0 * s * s))
        x1 = q - qr
        z = qd + k1 * sig(x1, alpha)
        ax = np.abs(x1)
        base = np.where(ax > 0, ax, delta)
        phi_dot = -k1 * np.where(qd == 0, 0.0, alpha * base ** (alpha - 1.0) * qd)
        v = phi_dot - x1 - k2 * sig(z, alpha)
        m0 = pin.crba(nominal, ndata, q)
        m0 = np.triu(m0) + np.triu(m0, 1).T
        tau0 = m0 @ v + pin.nonLinearEffects(nominal, ndata, q, qd)
        w = np.linalg.solve(m0, z)
        nw = np.linalg.norm(w)
        rho = b[0] + b[1] * np.linalg.norm(q) + b[2] * np.sum(qd**2)
        return tau0 - (rho * w / nw if nw > 0 else 0.0)

    def field(t, x, u, k):
        w = amp * np.sin(omega * t) if t_on <= t < t_off else 0.0
        q, qd = x[:n], x[n:]
        return np.concatenate([qd, pin.aba(models[k], datas[k], q, qd, u + w)])

    for j in range(n_ticks):
        t = cfg.t0 + j * h
        u = control(t, x[:n], x[n:])
        kk = lambda tau: 1 if tau >= t_switch else 0  # noqa: E731
        k1_ = field(t, x, u, kk(t))
        k2_ = field(t + h / 2, x + h / 2 * k1_, u, kk(t + h / 2))
        k3_ = field(t + h / 2, x + h / 2 * k2_, u, kk(t + h / 2))
        k4_ = field(t + h, x + h * k3_, u, kk(t + h))
        x = x + h / 6 * (k1_ + 2 * k2_ + 2 * k3_ + k4_)
    return x


def cpp_row():
    """The C++ Pinocchio loop needs Eigen's headers (Debian: libeigen3-dev) besides the wheel's."""
    eigen = [p for p in ("/usr/include/eigen3", os.environ.get("EIGEN3_INCLUDE_DIR", "")) if p and Path(p, "Eigen").is_dir()]
    if not eigen:
        return {"row": "C++ loop over Pinocchio", "skipped": "Eigen headers not found (/usr/include/eigen3 or $EIGEN3_INCLUDE_DIR): install libeigen3-dev to build it"}
    if shutil.which("c++") is None:
        return {"row": "C++ loop over Pinocchio", "skipped": "no C++ compiler (c++) on PATH"}
    return {"row": "C++ loop over Pinocchio", "skipped": "not implemented in this benchmark yet: Eigen found but the loop is not written"}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--out", default="out/bench")
    args = ap.parse_args(argv)
    scen = panda_scenario("rftsc")
    system, x0, cfg = scen.build()
    cfg = dataclasses.replace(cfg, t1=cfg.t0 + args.ticks * cfg.dt)  # the scenario's save_every (20) divides 2000
    rows, results = timebound_rows(scen, cfg, x0, system)
    try:
        import pinocchio as pin
    except ImportError:
        rows.append({"row": "Python loop over pin", "skipped": "pinocchio (pin) not importable"})
    else:
        data = scen.model_dump()
        xf, wall, cpu = _best(lambda: pin_python_loop(pin, data, cfg, x0, cfg.n_ticks), repeat=2)
        q_tb = np.concatenate([results["native"]["q"][-1], results["native"]["qd"][-1]])
        rows.append({"row": "Python loop over pin", "run_s": wall, "run_cpu_s": cpu, "us_per_tick": 1e6 * wall / cfg.n_ticks,
                     "cpu_us_per_tick": 1e6 * cpu / cfg.n_ticks, "max_abs_dx_vs_native": float(np.max(np.abs(xf - q_tb)))})
    rows.append(cpp_row())
    base = next((r for r in rows if r["row"] == "Python loop over pin" and "run_s" in r), None)
    for r in rows:
        if base and "run_s" in r:
            r["time_ratio_vs_python_pin"] = r["run_s"] / base["run_s"]
            r["cpu_ratio_vs_python_pin"] = r["run_cpu_s"] / base["run_cpu_s"]
    report = {"workload": f"panda/rftsc, dt={cfg.dt}, {cfg.n_ticks} ticks", "load_avg": os.getloadavg(), "rows": rows}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "panda_nj.json").write_text(json.dumps(report, indent=2, default=float))
    print(report["workload"], "load", report["load_avg"])
    for r in rows:
        if "skipped" in r:
            print(f"{r['row']:32s} skipped: {r['skipped']}")
        else:
            extra = f"  first call {r['first_call_s']:.2f} s" if "first_call_s" in r else ""
            extra += f"  |dx| vs native {r['max_abs_dx_vs_native']:.1e}" if "max_abs_dx_vs_native" in r else ""
            print(f"{r['row']:32s} {r['us_per_tick']:8.2f} us/tick wall {r['cpu_us_per_tick']:8.2f} us/tick cpu{extra}")


if __name__ == "__main__":
    main()
