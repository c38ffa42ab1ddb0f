"""The three Panda laws of ``panda/`` on the MuJoCo Panda: friction, payload, table contact, torque limits.

    PYTHONPATH=src .venv/bin/python examples/mujoco/physics_cases.py [--laws rftsc,...] [--t1 10] [--out out/mujoco]

Each packaged Panda scenario (``panda/rftsc``, ``panda/ftsm_ftdo``, ``panda/fxtidtc_fxtesdo``: the
controller and observer keep their own model, the URDF rigid body with armature 0.1 and every
link mass and inertia at 80 %) is run with its plant replaced by a ``mujoco`` plant, in four cases:

* ``friction``: armature 0.2 kg m^2 (0.1 unknown to the controller), viscous damping 0.5 N m s/rad
  and dry friction (MuJoCo ``frictionloss``) 0.5 N m per joint, no payload;
* ``payload``: armature 0.1, a 2 kg point payload 5 cm off the flange from 4 s (as ``panda/``);
* ``table``: armature 0.1, the reference a quintic move from the ready pose to a pose whose flange
  is 4.2 cm below a table plane at z = 0.53 m (a 2 cm sphere at the flange touches it): the
  arm presses on the table; the contact torque (MuJoCo's ``qfrc_constraint``) is unmodelled;
* ``torque_limits``: the ``friction`` and ``payload`` physics together, MuJoCo's ``ctrlrange``
  at the Panda's limits (87, 87, 87, 87, 12, 12, 12) N m.

Per run: status; the largest joint error after the move (t >= 2 s) against the packaged
criterion 1e-3 rad; the last exit from the 1e-3 rad band; the peak command. The lumped
disturbance the controller's model sees, computed from MuJoCo as
``rho = M0(q) q'' + C0(q, q') q' + G0(q) - u`` with ``q''`` MuJoCo's acceleration at the saved
samples; for the table case, how closely the observer's ``d_hat`` follows ``rho`` and the contact
torque. Writes ``physics_cases.json`` and prints a table.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import numpy as np

LAWS = ("rftsc", "ftsm_ftdo", "fxtidtc_fxtesdo")
LIMITS = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
READY = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
PRESSED = [0.0, -0.485, 0.0, -2.356, 0.0, 1.571, 0.785]  # flange at z = 0.488 m
TABLE_HEIGHT = 0.53
FRICTION = {"armature": 0.2, "damping": 0.5, "frictionloss": 0.5}
PAYLOAD = {"payload_mass": 2.0, "payload_com": [0.0, 0.0, 0.05]}


def _plant(before: dict, after: dict | None = None) -> dict:
    after = before if after is None else after
    return {"type": "parameter_switch", "params": {
        "t_switch": 4.0, "before": {"type": "mujoco", "params": before}, "after": {"type": "mujoco", "params": after}}}


def cases() -> dict[str, dict]:
    base = {"armature": 0.1}
    table = {**base, "table": True, "table_height": TABLE_HEIGHT}
    limited = {**FRICTION, "torque_limit": LIMITS}
    return {
        "friction": {"plant": _plant(FRICTION)},
        "payload": {"plant": _plant(base, {**base, **PAYLOAD})},
        "table": {"plant": _plant(table), "reference": {"type": "quintic", "params": {"start": READY, "goal": PRESSED, "duration": 2.0}},
                  "initial_state": [0.05, -0.735, 0.05, -2.306, 0.05, 1.621, 0.835] + [0.0] * 7},
        "torque_limits": {"plant": _plant(limited, {**limited, **PAYLOAD})},
    }


def lumped_disturbance(plant, nominal, t, x, u):
    """``M0 q'' + C0 q' + G0 - u`` at the saved samples, ``q''`` from MuJoCo (the active side of the switch)."""
    n = 7
    acc = jax.jit(jax.vmap(lambda tt, xx, uu: plant.dynamics(tt, xx, uu, 0.0 * uu)[n:]))(t, x, u)
    inv = jax.jit(jax.vmap(lambda xx, aa: nominal.inverse_dynamics(xx[:n], xx[n:], aa)))(x, acc)
    return np.asarray(inv) - u


def run(law: str, case: str, overrides: dict, t1: float) -> dict:
    from timebound.plants import panda
    from timebound.scenarios import load_scenario
    from timebound.sim import simulate

    scen = load_scenario(f"panda/{law}").with_overrides({"simulation.t1": t1, **overrides})
    loop, x0, cfg = scen.build()
    t0 = time.perf_counter()
    res = simulate(loop, x0, cfg, name=f"{law}.{case}")
    wall = time.perf_counter() - t0
    t, q, u = res["time"], res["q"], res["u_applied"]
    x = np.concatenate([q, res["qd"]], axis=1)
    after = t >= 2.0
    err = np.abs(res["e"])
    row = {
        "law": law, "case": case, "status": res.status, "wall_s": wall, "backend_reason": res.attrs["backend_reason"],
        "max_err_after_2s": float(np.nanmax(err[after])) if np.any(after) else float("nan"),
        "criterion_1e-3_met": bool(np.nanmax(err[after]) < 1e-3) if np.any(after) else False,
        "settle_1e-3_last_exit_s": float(np.nanmax(res.settling_online[list(cfg.bands).index(1e-3)])),
        "peak_u": float(np.nanmax(np.abs(res["u"]))),
    }
    if not res.ok:
        return row
    nominal = panda(armature=[0.1] * 7).with_mass_scale(0.8)
    rho = lumped_disturbance(loop.plant, nominal, t, x, u)
    row["max_rho_norm"] = float(np.max(np.linalg.norm(rho, axis=1)))
    if case == "table":
        active = loop.plant.before
        contact = np.asarray(jax.jit(jax.vmap(active.constraint_torque))(x, u))
        touching = np.linalg.norm(contact, axis=1) > 1e-6
        row["contact_fraction"] = float(np.mean(touching))
        row["max_contact_torque"] = float(np.max(np.abs(contact)))
        if loop.observer is not None and np.any(touching):
            dh = res["d_hat"]
            row["d_hat_vs_rho_rel_rms"] = float(np.sqrt(np.mean((dh - rho)[touching] ** 2)) / np.sqrt(np.mean(rho[touching] ** 2)))
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laws", default=",".join(LAWS))
    ap.add_argument("--cases", default=",".join(cases()))
    ap.add_argument("--t1", type=float, default=10.0)
    ap.add_argument("--out", default="out/mujoco")
    args = ap.parse_args(argv)
    rows = []
    for law in args.laws.split(","):
        for case in args.cases.split(","):
            row = run(law, case, cases()[case], args.t1)
            rows.append(row)
            print(json.dumps({k: v for k, v in row.items() if k != "backend_reason"}), flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "physics_cases.json.tmp"
    tmp.write_text(json.dumps(rows, indent=2))
    tmp.replace(out / "physics_cases.json")
    return 0 if all(r["status"] == "ok" for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
