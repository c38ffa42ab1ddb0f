"""Franka Panda (7 joints, URDF) against the two-link arm: dynamics cost, single-run time, batch throughput.

    .venv/bin/python benchmarks/panda.py [--out out/bench] [--quick]
    PYTHONPATH=/path/to/adam benchmarks/panda.py     # also times adam-robotics' JAX backend

Three measurements, every one after a warm-up call (compile time reported apart):

1. dynamics: ``forward_dynamics`` (and ``mass_matrix``, ``bias``) of the Panda from
   :class:`~timebound.plants.urdf.UrdfManipulator` (own CRBA + RNEA in JAX), of the
   Feng-Yu-Man arm in closed form and from its URDF, and, when ``adam`` (adam-robotics)
   imports, of the Panda by adam's JAX backend (fixed base: base pose identity, base velocity
   zero; ``M`` = joint block of its mass matrix, ``bias`` = joint part of its RNEA, then the same
   Cholesky solve). One jitted call, and a vmapped batch of 1024 states (throughput).
2. single run: the same closed loop (integral FTSM + FTDO of wang2024, sampled RK4, 1 ms, 10 s)
   on the Panda (``panda/ftsm_ftdo``) and on the vertical two-link arm of wang2024
   (``wang2024/tracking`` with dt = 1 ms, 10 s, sampled): compile time and run time.
3. batch: both loops over 16 initial states (2 s horizon), ``simulate_batch``: runs/s and
   integrator steps/s.

Writes ``panda.json`` into ``--out`` and prints a table. Timings depend on the machine load;
the numbers in the issue-10 note were taken on the shared 2-core development machine.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import timebound  # noqa: F401  (float64)
from timebound.plants import feng_yu_man_arm
from timebound.plants.urdf import example_robot_data_path, feng_yu_man_urdf_arm, panda


def _time(fn, *args, repeat: int = 200) -> tuple[float, float]:
    """(first call incl. compile, median steady call) in seconds."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    samples = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeat):
            out = fn(*args)
        jax.block_until_ready(out)
        samples.append((time.perf_counter() - t0) / repeat)
    return first, float(np.median(samples))


def _adam_panda():
    """adam-robotics' JAX KinDynComputations of the same URDF and joints, or None when absent."""
    try:
        from adam.jax import KinDynComputations
    except ImportError:
        return None
    import re
    import tempfile

    text = example_robot_data_path("panda_description/urdf/panda.urdf").read_text()
    # adam 0.5.0 cannot build prismatic joints (its motion subspace stacks (1,) and (3,) zeros):
    # the fingers, locked at 0 in timebound's model, become fixed joints (the same rigid body).
    text = re.sub(r'(<joint name="panda_finger_joint[12]" type=)"prismatic"', r'\1"fixed"', text)
    text = re.sub(r"<mimic[^>]*/>", "", text)
    tmp = tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False)
    tmp.write(text)
    tmp.close()
    joints = [f"panda_joint{i}" for i in range(1, 8)]
    kd = KinDynComputations(tmp.name, joints, gravity=jnp.array([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]))
    base = jnp.eye(4)
    zero6 = jnp.zeros(6)

    def mass(q):
        return kd.mass_matrix(base, q)[6:, 6:]

    def bias(q, qd):
        return kd.bias_force(base, q, zero6, qd)[6:]

    def fd(q, qd, tau):
        cho = jax.scipy.linalg.cho_factor(mass(q))
        return jax.scipy.linalg.cho_solve(cho, tau - bias(q, qd))

    return {"mass_matrix": mass, "bias": bias, "forward_dynamics": fd}


def dynamics_bench(batch: int, repeat: int) -> tuple[list[dict], dict]:
    models = {
        "panda (own CRBA/RNEA)": panda(),
        "two-link closed form": feng_yu_man_arm(gravity_form="physical"),
        "two-link URDF (own)": feng_yu_man_urdf_arm(),
    }
    rows = []
    rng = np.random.default_rng(0)
    fns_by_model = {}
    for name, m in models.items():
        fns_by_model[name] = {
            "mass_matrix": lambda q, qd, tau, m=m: m.mass_matrix(q),
            "bias": lambda q, qd, tau, m=m: m.bias(q, qd),
            "forward_dynamics": lambda q, qd, tau, m=m: m.forward_dynamics(q, qd, tau),
        }
    adam = _adam_panda()
    if adam is not None:
        fns_by_model["panda (adam-robotics jax)"] = {
            "mass_matrix": lambda q, qd, tau: adam["mass_matrix"](q),
            "bias": lambda q, qd, tau: adam["bias"](q, qd),
            "forward_dynamics": lambda q, qd, tau: adam["forward_dynamics"](q, qd, tau),
        }
    agreement = {}
    states = {}
    for n in (7, 2):  # the same states for every model of n joints
        single_state = tuple(jnp.asarray(rng.uniform(-1, 1, n)) for _ in range(3))
        batch_state = tuple(jnp.asarray(rng.uniform(-1, 1, (batch, n))) for _ in range(3))
        states[n] = (single_state, batch_state)
    for name, fns in fns_by_model.items():
        (q1, qd1, tau1), (qb, qdb, taub) = states[7 if name.startswith("panda") else 2]
        for what, f in fns.items():
            single = jax.jit(f)
            vmapped = jax.jit(jax.vmap(f))
            c1, t1 = _time(single, q1, qd1, tau1, repeat=repeat)
            cb, tb = _time(vmapped, qb, qdb, taub, repeat=max(5, repeat // 20))
            rows.append({"model": name, "quantity": what, "compile_s": c1, "call_us": 1e6 * t1,
                         "batch": batch, "batch_compile_s": cb, "batch_states_per_s": batch / tb})
        if name.startswith("panda"):
            agreement[name] = np.asarray(jax.jit(jax.vmap(fns["forward_dynamics"]))(qb, qdb, taub))
    if "panda (adam-robotics jax)" in agreement:
        a, b = agreement["panda (adam-robotics jax)"], agreement["panda (own CRBA/RNEA)"]
        agreement = {"max_rel_diff_forward_dynamics_own_vs_adam": float(np.max(np.abs(a - b)) / np.max(np.abs(b)))}
    else:
        agreement = {"adam": "not importable (pip install adam-robotics[jax]; it pins an older jax, so install it apart)"}
    return rows, agreement


def _loops():
    from timebound.papers.panda import panda_scenario
    from timebound.scenarios import load_scenario, parse_scenario

    pand = panda_scenario("ftsm_ftdo")
    data = load_scenario("wang2024/tracking").case("ic1").model_dump()
    data["simulation"].update(t1=10.0, dt=1e-3, mode="sampled", save_every=10)
    two = parse_scenario(data, source="wang2024/tracking (10 s, 1 ms, sampled)")
    return {"panda/ftsm_ftdo": pand, "wang2024/tracking (2-link)": two}


def closed_loop_bench(n_batch: int) -> list[dict]:
    from timebound.sim import SimConfig, simulate, simulate_batch

    rows = []
    for name, scen in _loops().items():
        system, x0, cfg = scen.build()
        t0 = time.perf_counter()
        simulate(system, x0, cfg)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = simulate(system, x0, cfg)
        run = time.perf_counter() - t0
        steps = int(round((cfg.t1 - cfg.t0) / cfg.dt))
        bcfg = SimConfig(**{**cfg.__dict__, "t1": cfg.t0 + 2.0})
        rng = np.random.default_rng(1)
        n = x0.size // 2
        x0s = np.repeat(x0[None], n_batch, 0)
        x0s[:, :n] += rng.uniform(-0.05, 0.05, (n_batch, n))
        t0 = time.perf_counter()
        simulate_batch(system, x0s, bcfg)
        bfirst = time.perf_counter() - t0
        t0 = time.perf_counter()
        simulate_batch(system, x0s, bcfg)
        brun = time.perf_counter() - t0
        bsteps = int(round(2.0 / cfg.dt))
        rows.append({
            "loop": name, "status": res.status, "steps": steps, "compile_plus_run_s": first, "run_s": run,
            "compile_s_est": first - run, "us_per_step": 1e6 * run / steps,
            "batch": n_batch, "batch_horizon_s": 2.0, "batch_first_s": bfirst, "batch_run_s": brun,
            "batch_runs_per_s": n_batch / brun, "batch_steps_per_s": n_batch * bsteps / brun,
        })
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/bench")
    ap.add_argument("--quick", action="store_true", help="dynamics only, small batch")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dyn, agreement = dynamics_bench(batch=256 if args.quick else 1024, repeat=50 if args.quick else 200)
    loops = [] if args.quick else closed_loop_bench(n_batch=16)
    report = {"device": str(jax.devices()[0]), "jax": jax.__version__, "dynamics": dyn, "agreement": agreement, "closed_loop": loops}
    (out / "panda.json").write_text(json.dumps(report, indent=2))
    print(f"device {report['device']}, jax {report['jax']}")
    print(f"{'model':28s} {'quantity':17s} {'compile s':>9s} {'call us':>9s} {'batch states/s':>15s}")
    for r in dyn:
        print(f"{r['model']:28s} {r['quantity']:17s} {r['compile_s']:9.2f} {r['call_us']:9.1f} {r['batch_states_per_s']:15.0f}")
    print("agreement:", agreement)
    for r in loops:
        print(f"{r['loop']:28s} {r['status']}: compile ~{r['compile_s_est']:.1f} s, run {r['run_s']:.2f} s "
              f"({r['us_per_step']:.1f} us/step); batch of {r['batch']} x {r['batch_horizon_s']:g} s: "
              f"{r['batch_runs_per_s']:.2f} runs/s, {r['batch_steps_per_s']:.0f} steps/s")


if __name__ == "__main__":
    main()
