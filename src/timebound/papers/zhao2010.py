"""Reproduction of zhao2010: D. Zhao, S. Li, Q. Zhu, F. Gao, *A New Robust Finite-Time
Control Approach for Robotic Manipulators* (IET Control Theory & Applications, ~2010;
docs/papers/zhao2010.md).

Scenario files ``zhao2010/case1`` … ``zhao2010/case4`` and ``zhao2010/fig9`` (one per case of
Section 4, cases within a file are the laws compared). Claims C1–C14 of docs/papers/zhao2010.md §11.
Every run uses the printed (``cos q2``) gravity form in plant and controller alike; the
claim-carrying runs are repeated with the physical form (``cos q1``), and the claims that
depend on them must hold for both forms.

The scenario files use the built-in controller blocks ``ftsc`` (7), ``rftsc`` (17)/(25),
``asc`` (26), ``robust_asc`` (27), ``saturated_ftsc`` (Remark 13) and ``hong_nonsmooth_pd``
((4), (5)) of :mod:`timebound.scenarios.builtin`.

Numerics: sampled RK4, torque computed at the start of each step and held (``Ts = dt``),
``dt = 1e-4`` s, 10 s horizon; ``fast=True`` uses ``dt = 5e-4`` s. Settling times are the
simulator's online last exits, at tick resolution; peak torques and window error maxima
are over every tick too (the ``[simulation] windows`` of the files: t < 3.5 s, 3.5 <= t < 5 s,
t >= 5 s), not over the saved 1 ms grid, which misses one-tick spikes of rule (8)
(Fig. 9, K = 0.8: 28.5 N m on joint 2 at t = 3.4859 s, 20.7 N m on the saved grid).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from .. import metrics
from ..controllers.backstepping import ASC, FTSC, RFTSC
from ..plants import ParameterSwitch
from ..report import MetricTable, PaperOutput, save_figure
from ..scenarios import Scenario, load_scenario, parse_scenario
from ..sim import ClosedLoop, Result, RunItem, SimConfig, simulate_many
from .registry import Paper

__all__ = [
    "FILES",
    "CaseRun",
    "case_scenario",
    "run_cases",
    "lumped_uncertainty",
    "metrics_row",
    "settled_at",
    "window_max",
    "claim_values",
    "reproduce",
]

PAPER_ID = "zhao2010"
FILES = ("case1", "case2", "case3", "case4", "fig9")
GravityForm = Literal["printed", "physical"]

#: every (file, case) of the paper, run with the printed gravity form
PRINTED_RUNS: tuple[tuple[str, str], ...] = (
    ("case1", "ftsc"),
    ("case1", "asc"),
    ("case2", "rftsc"),
    ("case2", "robust_asc"),
    ("case3", "rftsc"),
    ("case3", "robust_asc"),
    ("case4", "rftsc"),
    ("case4", "robust_asc_k4"),
    ("case4", "rftsc_delta_floor"),
    ("fig9", "rftsc_k0.8"),
    ("fig9", "rftsc_k4"),
)
#: the claim-carrying runs repeated with the physical gravity form (C1, C2, C4, C6, C9, C10)
PHYSICAL_RUNS: tuple[tuple[str, str], ...] = (
    ("case1", "ftsc"),
    ("case2", "rftsc"),
    ("case3", "rftsc"),
    ("case4", "rftsc"),
    ("case4", "robust_asc_k4"),
)
FIGURES: dict[str, tuple[str, str, str]] = {
    "fig1": ("case1", "ftsc", "Fig. 1: Case 1, FTSC (7)"),
    "fig2": ("case1", "asc", "Fig. 2: Case 1, ASC (26)"),
    "fig3": ("case2", "rftsc", "Fig. 3: Case 2, RFTSC (17)"),
    "fig4": ("case2", "robust_asc", "Fig. 4: Case 2, robust ASC (27)"),
    "fig5": ("case3", "rftsc", "Fig. 5: Case 3, RFTSC, 0.5 kg picked up at 5 s"),
    "fig6": ("case3", "robust_asc", "Fig. 6: Case 3, robust ASC, 0.5 kg picked up at 5 s"),
    "fig7": ("case4", "rftsc", "Fig. 7: Case 4, RFTSC K = 1.8, 10 sin(100 t) on 3.5-5 s"),
    "fig8": ("case4", "robust_asc_k4", "Fig. 8: Case 4, robust ASC K = 4, 10 sin(100 t) on 3.5-5 s"),
}
FAST_DT = 5e-4


# ----------------------------------------------------------------------------- running
def _set_gravity(data, form: str):
    if isinstance(data, dict):
        return {k: (form if k == "gravity_form" else _set_gravity(v, form)) for k, v in data.items()}
    if isinstance(data, list):
        return [_set_gravity(v, form) for v in data]
    return data


def case_scenario(file: str, case: str, *, gravity: GravityForm = "printed", fast: bool = False) -> Scenario:
    """The scenario of ``zhao2010/<file>`` case ``case``, with every ``gravity_form`` (plant and
    nominal model) set to ``gravity`` and, when ``fast``, ``dt = 5e-4`` s (1 ms saved grid)."""
    if gravity not in ("printed", "physical"):
        raise ValueError(f"gravity={gravity!r}: must be 'printed' or 'physical'")
    scen = load_scenario(f"{PAPER_ID}/{file}").case(case)
    data = _set_gravity(scen.model_dump(), gravity)
    if fast:
        data["simulation"]["dt"] = FAST_DT
        data["simulation"]["save_every"] = 2
    return parse_scenario(data, source=f"{PAPER_ID}/{file} case {case} ({gravity})")


@dataclasses.dataclass(frozen=True)
class CaseRun:
    file: str
    case: str
    gravity: str
    result: Result
    system: ClosedLoop
    config: SimConfig

    @property
    def key(self) -> str:
        return f"{self.file}.{self.case}" + ("" if self.gravity == "printed" else "@physical")


def run_cases(specs, *, fast: bool = False) -> dict[str, CaseRun]:
    """Simulate ``[(file, case, gravity), ...]``. Runs whose closed loops share a structure
    (same blocks, different numbers) are simulated as one compiled, vmapped batch."""
    items, specs_of = [], {}
    for file, case, gravity in specs:
        system, x0, cfg = case_scenario(file, case, gravity=gravity, fast=fast).build()
        key = f"{file}.{case}.{gravity}"
        items.append(RunItem(key, system, x0, cfg))
        specs_of[key] = (file, case, gravity)
    results = simulate_many(items)
    runs: dict[str, CaseRun] = {}
    by_key = {it.key: it for it in items}
    for key, res in results.items():  # batch by batch, as computed
        it, (file, case, gravity) = by_key[key], specs_of[key]
        res.attrs.update({"paper": PAPER_ID, "scenario": f"{PAPER_ID}/{file}", "case": case, "gravity_form": gravity,
                          "law": str(it.system.controller.describe())})
        run = CaseRun(file, case, gravity, res, it.system, it.config)
        runs[run.key] = run
    return runs


# ----------------------------------------------------------------------------- analysis
def lumped_uncertainty(run: CaseRun) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``||rho(t)||`` and the (A3) bound ``b0 + b1 ||q|| + b2 ||q'||^2`` on the saved grid.

    ``rho = M0(q) q'' + C0(q, q') q' + G0(q) - tau`` (eq. (2)), with ``q''`` the true
    acceleration of the simulated plant under the applied torque (and disturbance, zero in
    Cases 2–3). Returns ``(t, ||rho||, bound)``.
    """
    res, plant, ctrl = run.result, run.system.plant, run.system.controller
    nominal = ctrl.model

    def rho_at(t, q, qd, u, d):
        active = plant.active(t) if isinstance(plant, ParameterSwitch) else plant
        qdd = active.forward_dynamics(q, qd, u + d)
        return nominal.mass_matrix(q) @ qdd + nominal.bias(q, qd) - u

    rho = jax.vmap(rho_at)(*(jnp.asarray(a) for a in (res.time, res["q"], res["qd"], res["u_applied"], res["d"])))
    return res.time, np.linalg.norm(np.asarray(rho), axis=1), np.asarray(res["rho_bound"])


def window_max(res: Result, name: str, t0: float, t1: float) -> np.ndarray:
    """``max |u_j|`` (``name = "u"``) or ``max |e_i|`` (``"e"``) over every tick of the window
    ``t0 <= t < t1`` of the scenario's ``[simulation] windows`` (the simulator's online metric)."""
    return np.asarray(res.in_window(t0, t1)[f"{name}_peak"], dtype=float)


def metrics_row(run: CaseRun) -> dict:
    """One metrics row: settling times in every band, peak torques, errors, energy."""
    res, cfg = run.result, run.config
    t, e, u = res.time, res["e"], res["u"]
    desc = run.system.controller.describe()
    row = {"file": run.file, "case": run.case, "law": desc["law"], "gravity": run.gravity, "singularity": desc.get("singularity", ""),
           "dt": cfg.dt, "status": res.status}
    for b, band in enumerate(cfg.bands):
        for j in range(e.shape[1]):
            row[f"settle_{band:g}_j{j + 1}"] = float(res.settling_online[b, j])
    pre = window_max(res, "u", 0.0, 3.5)
    win = window_max(res, "e", 3.5, 5.0)
    late = window_max(res, "e", 5.0, np.inf)
    energy = metrics.control_energy(t, u)
    for j in range(e.shape[1]):
        row[f"peak_u_j{j + 1}"] = float(res.u_peak[j])
        row[f"peak_u_pre3.5_j{j + 1}"] = float(pre[j])
        row[f"final_err_j{j + 1}"] = float(abs(e[-1, j]))
        row[f"max_err_3.5-5_j{j + 1}"] = float(win[j])
        row[f"max_err_5-10_j{j + 1}"] = float(late[j])
        row[f"energy_j{j + 1}"] = float(energy[j])
    return row


def _band_index(cfg: SimConfig, band: float) -> int:
    return int(np.argmin(np.abs(np.log(np.asarray(cfg.bands)) - np.log(band))))


def settled_at(run: CaseRun, band: float) -> np.ndarray:
    """Per joint, the time the run settles into the band ``band`` (one of the scenario's
    settling bands), by the simulator's online metric (inf if it never does)."""
    return np.asarray(run.result.settling_online[_band_index(run.config, band)], dtype=float)


def _at(res: Result, t: float) -> int:
    k = int(np.argmin(np.abs(res.time - t)))
    if abs(res.time[k] - t) > 1e-9:
        raise ValueError(f"t={t}: not on the saved grid")
    return k


def _run_values(table: MetricTable, run: CaseRun) -> None:
    """The per-run quantities the claims read: settling times in every band (per joint and as
    a vector), final errors, peak torques (whole run and before 3.5 s), window error maxima."""
    res, key = run.result, run.key
    for b, band in enumerate(run.config.bands):
        s = np.asarray(res.settling_online[b], dtype=float)
        table.add(key, f"settle_{band:g}", s)
        table.add(key, f"settle_{band:g}_max", s.max())
        for j in range(s.size):
            table.add(key, f"settle_{band:g}_j{j + 1}", s[j])
    table.add(key, "final_abs_err", np.abs(res["e"][-1]))
    table.add(key, "peak_u", res.u_peak)
    table.add(key, "peak_u_pre3.5", window_max(res, "u", 0.0, 3.5))
    table.add(key, "max_err_3.5-5", window_max(res, "e", 3.5, 5.0))
    table.add(key, "max_err_after5", window_max(res, "e", 5.0, np.inf))


def claim_values(runs: dict[str, CaseRun]) -> tuple[MetricTable, dict]:
    """The metrics that claims C1–C14 are checked on (reconstruction §11), and the series of
    the Theorem 1 bound and of (A3) for the notes and figures."""
    table, info = MetricTable(), {}
    for run in runs.values():
        _run_values(table, run)

    # C7: robust ASC, Case 3, error after the payload relative to just before it
    ra3 = runs["case3.robust_asc"].result
    before, after = np.abs(ra3["e"][_at(ra3, 4.99)]), window_max(ra3, "e", 5.0, np.inf)
    table.add("case3.robust_asc", "abs_err_4.99", before)
    table.add("case3.robust_asc", "max_err_5-10", after)
    table.add("case3.robust_asc", "max_err_5-10_max", after.max())
    table.add("case3.robust_asc", "payload_degradation", after.max() / before.max())
    table.add("case3.robust_asc", "payload_degradation_per_joint", after / before)

    # C8: robust ASC (K = 4) against RFTSC (K = 1.8), Case 4, 2 % settling
    s8_a, s8_r = (np.asarray(runs[k].result.settling_online[_band_index(runs[k].config, 0.02)], dtype=float)
                  for k in ("case4.robust_asc_k4", "case4.rftsc"))
    table.add("case4.robust_asc_k4", "settle_0.02_abs_diff_to_rftsc", np.abs(s8_a - s8_r))

    # C12: Fig. 9, K = 0.8 against K = 4
    s_lo, s_hi = settled_at(runs["fig9.rftsc_k0.8"], 0.02), settled_at(runs["fig9.rftsc_k4"], 0.02)
    table.add("fig9", "settle_0.02_max_k0.8_minus_k4", s_lo.max() - s_hi.max())
    table.add("fig9", "settle_0.02_k0.8_minus_k4", s_lo - s_hi)

    # C13: Theorem 1 bound, Case 1, from t = 0 and after the joint-2 step at 0.2 s
    run1 = runs["case1.ftsc"]
    res1, ctrl1 = run1.result, run1.system.controller
    ref0 = np.asarray(res1["ref"][0])
    b0 = float(ctrl1.settling_time_bound(jnp.asarray(res1["q"][0] - ref0), jnp.asarray(res1["qd"][0])))
    k2 = _at(res1, 0.2)
    step2 = np.ones(2)  # both references are 1 rad from t = 0.2 s on
    b2 = 0.2 + float(ctrl1.settling_time_bound(jnp.asarray(res1["q"][k2] - step2), jnp.asarray(res1["qd"][k2])))
    table.add("case1.ftsc", "theorem1_bound_t0", b0)
    table.add("case1.ftsc", "theorem1_bound_after_step2", b2)
    info["C13"] = {"bound_t0": b0, "bound_step2": b2, "converged": settled_at(run1, 1e-6).tolist()}

    # C14: (A3) against the lumped uncertainty, Cases 2 and 3
    t2_, rho2, bnd2 = lumped_uncertainty(runs["case2.rftsc"])
    t3_, rho3, bnd3 = lumped_uncertainty(runs["case3.rftsc"])
    pre3, post3 = (t3_ > 4.0) & (t3_ < 5.0), t3_ > 9.0
    table.add("case2.rftsc", "rho_norm_end", rho2[-1])
    table.add("case2.rftsc", "a3_bound_end", bnd2[-1])
    table.add("case2.rftsc", "a3_violated_fraction", np.mean(rho2 > bnd2))
    table.add("case3.rftsc", "rho_norm_median_4-5", np.median(rho3[pre3]))
    table.add("case3.rftsc", "rho_norm_median_after9", np.median(rho3[post3]))
    table.add("case3.rftsc", "a3_bound_median_after9", np.median(bnd3[post3]))
    info["C14"] = {"t2": t2_, "rho2": rho2, "bound2": bnd2, "t3": t3_, "rho3": rho3, "bound3": bnd3}
    return table, info


# ----------------------------------------------------------------------------- figures
def _figure_positions_torques(runs: list[tuple[CaseRun, str]], title: str):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, len(runs), figsize=(6.5 * len(runs), 7.5), sharex=True, squeeze=False)
    for col, (run, label) in enumerate(runs):
        res = run.result
        for j in range(2):
            ax = axes[j, col]
            ax.plot(res.time, res["ref"][:, j], "k-", lw=1.2, label="desired")
            ax.plot(res.time, res["q"][:, j], "r--", lw=1.2, label="actual")
            ax.set_ylabel(f"q{j + 1} [rad]")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="lower right", fontsize="small")
        ax = axes[2, col]
        for j, style in enumerate(("b-", "g-")):
            ax.plot(res.time, res["u"][:, j], style, lw=0.8, label=f"tau{j + 1} (peak {res.u_peak[j]:.1f} N m)")
        ax.set_ylabel("torque [N m]")
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
        axes[0, col].set_title(label)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _figure_fig9(lo: CaseRun, hi: CaseRun):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    for ax, (run, j, tag) in zip(axes.flat, ((lo, 0, "(a) joint 1, K = 0.8"), (lo, 1, "(b) joint 2, K = 0.8"),
                                             (hi, 0, "(c) joint 1, K = 4"), (hi, 1, "(d) joint 2, K = 4"))):
        res = run.result
        ax.plot(res.time, res["ref"][:, j], "k-", lw=1.2, label="desired")
        ax.plot(res.time, res["q"][:, j], "r--", lw=1.2, label="actual")
        ax.set_title(tag)
        ax.set_ylabel(f"q{j + 1} [rad]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right", fontsize="small")
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Fig. 9: RFTSC with low and high gains, 10 sin(100 t) on 3.5-5 s")
    fig.tight_layout()
    return fig


def _figure_a3(info: dict):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    for ax, (t, rho, bnd, label) in zip(axes, ((info["t2"], info["rho2"], info["bound2"], "Case 2, RFTSC"),
                                               (info["t3"], info["rho3"], info["bound3"], "Case 3, RFTSC (payload at 5 s)"))):
        ax.semilogy(t, np.maximum(rho, 1e-6), "r-", lw=0.8, label="||rho|| (true - nominal)")
        ax.semilogy(t, bnd, "k--", lw=1.2, label="b0 + b1||q|| + b2||q'||^2")
        ax.set_title(label)
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3, which="both")
        ax.legend(loc="upper right", fontsize="small")
    axes[0].set_ylabel("N m")
    fig.suptitle("(A3) in the paper's own example (claim C14)")
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- reproduce
def reproduce(out_dir: Path, *, fast: bool = False) -> PaperOutput:
    out_dir = Path(out_dir)
    scenarios = {f: load_scenario(f"{PAPER_ID}/{f}") for f in FILES}
    specs = [(f, c, "printed") for f, c in PRINTED_RUNS] + [(f, c, "physical") for f, c in PHYSICAL_RUNS]
    runs = run_cases(specs, fast=fast)
    values, info = claim_values(runs)

    files = [run.result.save(out_dir / f"{run.key.replace('@', '_')}.nc") for run in runs.values()]
    figures = []
    for name, (file, case, title) in FIGURES.items():
        run = runs[f"{file}.{case}"]
        figures += save_figure(_figure_positions_torques([(run, f"{case} (gravity: {run.gravity})")], title), out_dir / name)
    figures += save_figure(_figure_fig9(runs["fig9.rftsc_k0.8"], runs["fig9.rftsc_k4"]), out_dir / "fig9")
    figures += save_figure(_figure_a3(info["C14"]), out_dir / "fig_a3_uncertainty_bound")

    table = pd.DataFrame([metrics_row(run) for run in runs.values()])
    dt = next(iter(runs.values())).config.dt
    notes = [
        f"Gravity form: every case ran with the printed form (cos q2, the paper's typo) in plant and controller; "
        f"{len(PHYSICAL_RUNS)} claim-carrying runs ({', '.join(f'{f}.{c}' for f, c in PHYSICAL_RUNS)}) also ran with the physical "
        "form (cos q1); C1, C2, C4, C6, C9 and C10 must hold for both.",
        f"Numerics: sampled RK4, torque held over each step, dt = {dt:g} s{' (fast mode)' if fast else ''}; settling = last exit "
        "from the band, tick resolution; peak torques and window error maxima over every tick (not the saved 1 ms grid).",
        f"Theorem 1 bound (C13): {info['C13']['bound_t0']:.4f} s from t = 0, {info['C13']['bound_step2']:.4f} s after the joint-2 step.",
        "C14 is a finding about the paper, not a defect of the reproduction: the example violates (A3) at the set-point, so "
        "Theorem 2 does not strictly apply in Cases 2-4 (docs/papers/zhao2010.md finding 4).",
        "Fig. 1 of the paper is said to show coupling; with the exact model (Case 1) the joints decouple completely "
        "(joint 2 moves < 1e-5 rad before its step here, ZOH round-off only).",
    ]
    notes += [f"flag [{f.tag}] {f.item}: {f.note}" for f in scenarios["case1"].flags]
    notes += [f"flag [{f.tag}] {f.item}: {f.note}" for f in scenarios["case4"].flags if f.item in ("cases.rftsc_delta_floor", "C10 window", "Case 4 text 'entered steady state after t = 3.5 s'")]
    notes += [f"flag [{f.tag}] {f.item}: {f.note}" for f in scenarios["fig9"].flags if f.item == "C12 tolerance"]
    return PaperOutput(values=values, metrics=table, figures=figures, results=files, notes=notes)


PAPER = Paper(PAPER_ID, reproduce, FILES)
