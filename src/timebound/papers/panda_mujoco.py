"""Physics in the loop: the three Panda designs of ``panda/`` on the MuJoCo Panda.

Not a paper: the designs of :mod:`timebound.papers.panda` (RFTSC (17) of zhao2010; integral FTSM
(26) + reaching law (28) with the FTDO (21) of wang2024; FxTIDTC (19) with the FxTESDO (6) of
gao2021) run on the Franka Panda *stepped by MuJoCo* (:class:`~timebound.plants.mujoco.MujocoPlant`,
its MJCF generated from the same example-robot-data URDF). The controllers and observers keep
their model of ``panda/`` (the URDF rigid body, armature 0.1, every link mass and inertia at 80 %);
what MuJoCo adds is unknown to them. Scenario files ``panda_mujoco/<law>.toml``, four cases each:

* ``friction``: armature 0.2 kg m^2, viscous damping 0.5 N m s/rad and dry friction
  (``frictionloss``) 0.5 N m per joint;
* ``payload``: a 2 kg point payload 5 cm off the flange from ``t_switch`` (3 s);
* ``table``: the move's goal 4.2 cm below a table plane: the end-effector sphere presses on it
  (MuJoCo's soft, frictionless contact); the contact torque is an unmodelled disturbance;
* ``torque_limits``: the friction physics and the payload, MuJoCo's motor ``ctrlrange`` at the
  Panda's documented limits (87, 87, 87, 87, 12, 12, 12) N m.

The reference is ``panda/rftsc``'s quintic move (0-2 s) then a hold, for every law. Every case of a
law is one compiled program: the MJCF always has the table (at z = -10 m, out of reach, but in the
case ``table``), and the cases differ only in array leaves.

The physics the controller does not model, computed from MuJoCo at every saved sample ``t_k``
(:func:`physics_signals`): MuJoCo's acceleration ``q''`` and constraint torque ``qfrc_constraint``
(``mj_forward`` at the saved state and command, the parameters of the plant active at ``t_k``), and
the lumped disturbance of the controller's model,

    ``rho = M0(q) q'' + C0(q, q') q' + G0(q) - u``,

the torque that makes the nominal model (RBDA eq. 6.13 CRBA, Table 5.1 RNEA) reproduce MuJoCo's
motion (it holds the armature, friction, payload, contact torque and, in ``torque_limits``, the
clamp ``u - clamp(u)``). Claims (data in the scenario files): settling into 1e-3 rad after the
move (F, M, T, L); ``rho`` against each design's hypothesis (H1: zhao2010's (A3)
``||rho|| <= b0 + b1 ||q|| + b2 ||q'||^2``, the bound RFTSC records as ``rho_bound``; H2: the FTDO's
gain condition ``|varpi_i| <= mu4`` with ``varpi = M0^-1 rho``; H3: gao2021's exact case ``d' = 0``,
reported as a lower bound on ``L`` of its Assumption 1); the observers' estimate against MuJoCo's
contact torque on the table (O2, O3). ``fast=True``: payload at 2.5 s, horizon 3 s.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from ..observers.ftdo import FTDO
from ..report import MetricTable, PaperOutput, save_figure
from ..scenarios import Scenario, load_scenario
from ..sim import ClosedLoop, Result, SimConfig, simulate
from .registry import Paper

__all__ = ["FILES", "CASES", "TIMELINE", "PhysicsRun", "physics_scenario", "run_cases", "physics_signals",
           "nominal_terms", "claim_values", "reproduce"]

PAPER_ID = "panda_mujoco"
FILES = ("rftsc", "ftsm_ftdo", "fxtidtc_fxtesdo")
CASES = ("friction", "payload", "table", "torque_limits")
BAND = 1e-3
#: the case whose MuJoCo ctrlrange holds the Panda's documented joint torque limits (read from the files)
LIMITED = "torque_limits"
#: (settling checked from [s], payload switch [s], horizon [s]) of the full and the fast timeline
TIMELINE = {False: (2.0, 3.0, 5.0), True: (2.0, 2.5, 3.0)}
#: a sample is "in contact" where ||qfrc_constraint|| exceeds this [N m] (case table: no friction)
CONTACT_EPS = 1e-6
#: rows per call of :func:`nominal_terms` (one compiled shape for every run)
CHUNK = 512


def physics_scenario(file: str, case: str, *, fast: bool = False) -> Scenario:
    """Scenario ``panda_mujoco/<file>``, case ``case``; ``fast`` moves the payload to 2.5 s and ends at 3 s."""
    if file not in FILES:
        raise ValueError(f"file={file!r}: must be one of {FILES}")
    if case not in CASES:
        raise ValueError(f"case={case!r}: must be one of {CASES}")
    scen = load_scenario(f"{PAPER_ID}/{file}").case(case)
    if not fast:
        return scen
    _, t_switch, t1 = TIMELINE[True]
    return scen.with_overrides({"plant.params.t_switch": t_switch, "simulation.t1": t1}, where="fast timeline")


@dataclasses.dataclass(frozen=True)
class PhysicsRun:
    """One simulated case: its result, closed loop, settings and the scenario it came from."""

    file: str
    case: str
    result: Result
    system: ClosedLoop
    config: SimConfig
    scenario: Scenario
    fast: bool

    @property
    def name(self) -> str:
        return f"{self.file}.{self.case}"

    @property
    def timeline(self) -> tuple[float, float, float]:
        return TIMELINE[self.fast]


def run_cases(files=FILES, cases=CASES, *, fast: bool = False) -> dict[str, PhysicsRun]:
    """Simulate every case of every file; keyed by ``<file>.<case>``. The cases of one file are one
    compiled program run with other array values."""
    runs = {}
    for file in files:
        for case in cases:
            scen = physics_scenario(file, case, fast=fast)
            system, x0, cfg = scen.build()
            res = simulate(system, x0, cfg, name=f"{PAPER_ID}.{file}.{case}")
            res.attrs.update({"paper": PAPER_ID, "scenario": f"{PAPER_ID}/{file}", "case": case, "fast": int(fast)})
            runs[f"{file}.{case}"] = PhysicsRun(file, case, res, system, cfg, scen, fast)
    return runs


def nominal_terms() -> Callable:
    """A jitted ``f(model, q, qd, qdd) -> (M0(q) qdd + C0 q' + G0, M0(q))`` over a batch of samples
    (``model`` an argument, so one compile serves every law with the same model structure)."""
    import equinox as eqx
    import jax

    def one(model, q, qd, qdd):
        return model.inverse_dynamics(q, qd, qdd), model.mass_matrix(q)

    return eqx.filter_jit(jax.vmap(one, in_axes=(None, 0, 0, 0)))


def _in_chunks(terms: Callable, model, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """``terms(model, *arrays)`` in chunks of :data:`CHUNK` rows (the last padded with its last row),
    so that runs of any length share one compiled shape."""
    n = arrays[0].shape[0]
    outs: list[list[np.ndarray]] = []
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        pad = [np.concatenate([a[start:stop], np.repeat(a[stop - 1:stop], CHUNK - (stop - start), axis=0)]) for a in arrays]
        outs.append([np.asarray(o)[: stop - start] for o in terms(model, *pad)])
    return tuple(np.concatenate(parts) for parts in zip(*outs))


def _nominal_model(scen: Scenario):
    """The controller's own model (``controller.params.model`` of the scenario file)."""
    from ..scenarios.registry import build_block

    return build_block("plant", scen.controller.params["model"], "controller.params.model")


def _mujoco_parameters(plant) -> tuple[np.ndarray, ...]:
    """The run-time parameters of a :class:`~timebound.plants.mujoco.MujocoPlant` in the order of
    :meth:`~timebound.plants.mujoco.MujocoModel.set_parameters`."""
    fields = ("armature", "damping", "frictionloss", "torque_limit", "payload_mass", "payload_com", "table_height", "contact_timeconst")
    return tuple(np.asarray(getattr(plant, f), dtype=float) for f in fields)


def physics_signals(run: PhysicsRun, terms: Callable) -> dict[str, np.ndarray]:
    """MuJoCo's view of a run at its saved samples ``t_k`` (``mj_forward`` at the saved state and
    command, with the parameters of the plant active at ``t_k``):

    * ``qacc``: MuJoCo's ``q''``; ``constraint``: ``qfrc_constraint`` (contact and dry friction);
      ``actuator``: ``actuator_force`` (the command clamped to ``ctrlrange``);
    * ``rho``: the lumped disturbance ``M0(q) q'' + C0(q, q') q' + G0(q) - u`` of the
      controller's model ``M0, C0, G0``; ``varpi``: ``M0(q)^-1 rho`` (acceleration units).

    ``terms``: :func:`nominal_terms`."""
    res, switch = run.result, run.system.plant
    q, qd, u = (np.asarray(res[k], dtype=float) for k in ("q", "qd", "u"))
    qacc, constraint, actuator = (np.full_like(q, np.nan) for _ in range(3))
    t_switch = float(switch.t_switch)
    for after, plant in ((False, switch.before), (True, switch.after)):
        rows = (res.time >= t_switch) == after
        if not np.any(rows):
            continue
        got = plant.model.forward_many(q[rows], qd[rows], u[rows], np.zeros_like(u[rows]), _mujoco_parameters(plant))
        if got[3] == 0:  # after a MuJoCo warning that side stays NaN (the plant's derivative is NaN then too)
            qacc[rows], constraint[rows], actuator[rows] = got[:3]
    tau0, mass = _in_chunks(terms, _nominal_model(run.scenario), q, qd, qacc)
    rho = tau0 - u
    return {"qacc": qacc, "constraint": constraint, "actuator": actuator, "rho": rho, "varpi": np.linalg.solve(mass, rho[..., None])[..., 0]}


def _rel_rms(a: np.ndarray, b: np.ndarray) -> float:
    """``sqrt(mean ||a - b||^2) / sqrt(mean ||b||^2)`` over the rows."""
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))) / np.sqrt(np.mean(np.sum(b**2, axis=1))))


def _documented_limits(run: PhysicsRun) -> np.ndarray:
    """``tau_max`` per joint: the ctrlrange of the case torque_limits of the run's file."""
    return np.asarray(physics_scenario(run.file, LIMITED).plant.params["before"]["params"]["torque_limit"], dtype=float)


def claim_values(runs: dict[str, PhysicsRun], physics: dict[str, dict[str, np.ndarray]]) -> MetricTable:
    """The metrics the claims read, per run (``physics``: :func:`physics_signals` per run)."""
    table = MetricTable()
    for name, run in runs.items():
        res, cfg, phys = run.result, run.config, physics[name]
        settle = run.timeline[0]
        after = res.time >= settle
        table.add(name, "max_err_after_settle", np.max(np.abs(res["e"][after]), axis=0))
        table.add(name, "settle_1e-3_max", np.max(res.settling_online[list(cfg.bands).index(BAND)]))
        table.add(name, "run_ok", float(res.status == "ok"))
        tau_max = _documented_limits(run)
        table.add(name, "tau_max", tau_max)
        table.add(name, "commanded_peak", np.asarray(res.u_peak, dtype=float))
        table.add(name, "saturated_fraction", np.mean(np.abs(res["u"]) >= tau_max, axis=0))
        rho = phys["rho"]
        table.add(name, "rho_max_norm", np.max(np.linalg.norm(rho, axis=1)))
        table.add(name, "rho_rate_max_norm", np.max(np.linalg.norm(np.diff(rho, axis=0), axis=1) / np.diff(res.time)))
        if "rho_bound" in res.signals:
            table.add(name, "a3_ratio", np.max(np.linalg.norm(rho, axis=1) / np.asarray(res["rho_bound"], dtype=float)))
        if isinstance(run.system.observer, FTDO):
            table.add(name, "varpi_max", np.max(np.abs(phys["varpi"]), axis=0))
            table.add(name, "mu4", np.broadcast_to(np.asarray(run.system.observer.mu4, dtype=float), (rho.shape[1],)))
        if run.case == "table":
            contact = phys["constraint"]
            touching = np.linalg.norm(contact, axis=1) > CONTACT_EPS
            table.add(name, "contact_fraction", np.mean(touching))
            table.add(name, "contact_torque_peak", np.max(np.abs(contact), axis=0))
            if run.system.observer is not None and np.any(touching):
                d_hat = np.asarray(res["d_hat"], dtype=float)
                table.add(name, "dhat_contact_rel_rms", _rel_rms(d_hat[touching], contact[touching]))
                table.add(name, "dhat_rho_rel_rms", _rel_rms(d_hat[touching], rho[touching]))
    return table


def metrics_row(run: PhysicsRun, phys: dict[str, np.ndarray]) -> dict:
    """One row of ``metrics.csv``: settling, errors, torques, the lumped disturbance's size."""
    res, cfg = run.result, run.config
    after = res.time >= run.timeline[0]
    row = {"run": run.name, "dt": cfg.dt, "status": res.status, "fast": run.fast}
    for b, band in enumerate(cfg.bands):
        row[f"settle_{band:g}_max"] = float(np.max(res.settling_online[b]))
    row["max_rho_norm"] = float(np.max(np.linalg.norm(phys["rho"], axis=1)))
    row["max_constraint_norm"] = float(np.max(np.linalg.norm(phys["constraint"], axis=1)))
    for j in range(res["e"].shape[1]):
        row[f"max_err_after_settle_j{j + 1}"] = float(np.max(np.abs(res["e"][after, j])))
        row[f"peak_u_j{j + 1}"] = float(res.u_peak[j])
        row[f"max_rho_j{j + 1}"] = float(np.max(np.abs(phys["rho"][:, j])))
    return row


def _figure(runs: dict[str, PhysicsRun], physics: dict[str, dict[str, np.ndarray]]):
    """Top row, per law: the largest joint error of every case. Bottom row: on the table, the
    norm of MuJoCo's contact torque, of the lumped disturbance rho and of the observer's d_hat."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    files = [f for f in FILES if any(r.file == f for r in runs.values())]
    fig, axes = plt.subplots(2, len(files), figsize=(5.5 * len(files), 7.0), squeeze=False)
    for col, file in enumerate(files):
        ax = axes[0, col]
        for case in CASES:
            run = runs.get(f"{file}.{case}")
            if run is not None:
                ax.semilogy(run.result.time, np.maximum(np.max(np.abs(run.result["e"]), axis=1), 1e-9), lw=0.8, label=case)
        ax.axhline(BAND, color="k", ls=":", lw=1.0, label="1e-3 rad")
        ax.axvline(TIMELINE[False][0], color="r", ls=":", lw=0.8, label="settling checked from here")
        ax.set_ylim(1e-8, 1.0)
        ax.set_title(f"{PAPER_ID}/{file}")
        ax.set_ylabel("max_i |e_i| [rad]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="x-small")
        ax = axes[1, col]
        table = runs.get(f"{file}.table")
        if table is not None:
            t, phys = table.result.time, physics[table.name]
            ax.plot(t, np.linalg.norm(phys["constraint"], axis=1), color="k", lw=1.2, label="||contact torque|| (MuJoCo)")
            ax.plot(t, np.linalg.norm(phys["rho"], axis=1), color="C1", lw=0.8, ls="--", label="||rho||")
            if table.system.observer is not None:
                ax.plot(t, np.linalg.norm(table.result["d_hat"], axis=1), color="C0", lw=0.8, ls=":", label="||d_hat||")
            ax.set_ylabel("case table [N m]")
            ax.legend(fontsize="x-small")
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
    fig.suptitle("MuJoCo Panda: errors per case (top); contact torque, lumped disturbance and estimate on the table (bottom)")
    fig.tight_layout()
    return fig


def reproduce(out_dir: Path, *, fast: bool = False) -> PaperOutput:
    out_dir = Path(out_dir)
    runs = run_cases(fast=fast)
    terms = nominal_terms()
    physics = {name: physics_signals(run, terms) for name, run in runs.items()}
    files = [run.result.save(out_dir / f"{name}.nc") for name, run in runs.items()]
    figures = save_figure(_figure(runs, physics), out_dir / "panda_mujoco")
    table = pd.DataFrame([metrics_row(run, physics[name]) for name, run in runs.items()])
    settle, t_switch, t1 = TIMELINE[fast]
    notes = [
        f"Timeline{' (fast)' if fast else ''}: quintic move 0-2 s, payload (cases payload, torque_limits) from {t_switch:g} s, "
        f"horizon {t1:g} s; the claims check max |e| from {settle:g} s on.",
        "rho = M0(q) q'' + C0(q, q') q' + G0(q) - u at the saved samples, q'' MuJoCo's acceleration (mj_forward at the saved state "
        "and command, the parameters of the plant active then), M0, C0, G0 the controller's model (masses at 80 %, armature 0.1). "
        "Window maxima, rho, its rate, the contact torque and the observers' errors are read on the saved grid ("
        + ", ".join(f"{f}: every {runs[f'{f}.friction'].config.save_every} ticks of {runs[f'{f}.friction'].config.tick:g} s" for f in FILES)
        + "); settling times and peak torques are every tick.",
        "Contact torque = MuJoCo's qfrc_constraint in the case table (no joint friction there, so it is the contact alone); "
        f"a sample is in contact where its norm exceeds {CONTACT_EPS:g} N m.",
        "No theorem bound is evaluated here (the guarantee protocol does not read MuJoCo's physics); the claims are the packaged "
        "Panda criterion and each design's hypothesis against the measured rho.",
    ]
    for f in FILES:
        notes += [f"{f}: flag [{fl.tag}] {fl.item}: {fl.note}" for fl in load_scenario(f"{PAPER_ID}/{f}").flags]
    return PaperOutput(values=claim_values(runs, physics), metrics=table, figures=figures, results=files, notes=notes)


PAPER = Paper(PAPER_ID, reproduce, FILES)
