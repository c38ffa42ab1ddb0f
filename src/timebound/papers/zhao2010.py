"""Reproduction of seed 004: D. Zhao, S. Li, Q. Zhu, F. Gao, *A New Robust Finite-Time
Control Approach for Robotic Manipulators* (IET Control Theory & Applications, ~2010;
spec-004).

Scenario files ``zhao2010/case1`` … ``zhao2010/case4`` and ``zhao2010/fig9`` (one per case of
Section 4, cases within a file are the laws compared). Claims C1–C14 of spec-004 §11.
Every run uses the printed (``cos q2``) gravity form in plant and controller alike; the
claim-carrying runs are repeated with the physical form (``cos q1``), and the claims that
depend on them must hold for both forms.

The scenario files use the built-in controller blocks ``ftsc`` (7), ``rftsc`` (17)/(25),
``asc`` (26), ``robust_asc`` (27), ``saturated_ftsc`` (Remark 13) and ``hong_nonsmooth_pd``
((4), (5)) of :mod:`timebound.scenarios.builtin`.

Numerics: sampled RK4, torque computed at the start of each step and held (``Ts = dt``),
``dt = 1e-4`` s, 10 s horizon; ``fast=True`` uses ``dt = 5e-4`` s. Settling times are the
simulator's online last exits, at tick resolution; peak torques are over every tick,
except the pre-window peaks of C10, which are taken on the saved 1 ms grid.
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
from ..report import ClaimResult, PaperReport, check, save_figure
from ..scenarios import Scenario, load_scenario, parse_scenario
from ..sim import ClosedLoop, Result, SimConfig, simulate, simulate_batch, stack_systems
from .registry import register_paper

__all__ = [
    "FILES",
    "CaseRun",
    "case_scenario",
    "run_cases",
    "lumped_uncertainty",
    "metrics_row",
    "evaluate_claims",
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


def _structure_key(system: ClosedLoop):
    leaves, treedef = jax.tree.flatten(system)
    return treedef, tuple(np.shape(leaf) for leaf in leaves)


def run_cases(specs, *, fast: bool = False) -> dict[str, CaseRun]:
    """Simulate ``[(file, case, gravity), ...]``. Runs whose closed loops share a structure
    (same blocks, different numbers) are simulated as one compiled, vmapped batch."""
    built = []
    for file, case, gravity in specs:
        scen = case_scenario(file, case, gravity=gravity, fast=fast)
        system, x0, cfg = scen.build()
        built.append((file, case, gravity, system, x0, cfg))
    groups: dict = {}
    for item in built:
        groups.setdefault((_structure_key(item[3]), item[5]), []).append(item)
    runs: dict[str, CaseRun] = {}
    for (_, cfg), items in groups.items():
        if len(items) == 1:
            file, case, gravity, system, x0, _ = items[0]
            results = [simulate(system, x0, cfg, name=f"{file}.{case}")]
        else:
            stacked = stack_systems([it[3] for it in items])
            batch = simulate_batch(stacked, np.stack([it[4] for it in items]), cfg, vary_system=True)
            results = [batch[i] for i in range(len(items))]
        for (file, case, gravity, system, _, _), res in zip(items, results):
            res.name = f"{file}.{case}.{gravity}"
            res.attrs.update({"paper": PAPER_ID, "scenario": f"{PAPER_ID}/{file}", "case": case, "gravity_form": gravity,
                              "law": str(system.controller.describe())})
            run = CaseRun(file, case, gravity, res, system, cfg)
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


def _window_max(res: Result, name: str, t0: float, t1: float) -> np.ndarray:
    m = (res.time >= t0) & (res.time <= t1)
    return np.max(np.abs(res[name][m]), axis=0)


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
    pre = _window_max(res, "u", -np.inf, 3.5 - 1e-12)
    win = _window_max(res, "e", 3.5, 5.0)
    late = _window_max(res, "e", 5.0, np.inf)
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


def _settle(run: CaseRun, band: float) -> np.ndarray:
    return np.asarray(run.result.settling_online[_band_index(run.config, band)], dtype=float)


def _fmt(v, unit="s", digits=3) -> str:
    return "/".join(f"{x:.{digits}f}" for x in np.atleast_1d(v)) + (f" {unit}" if unit else "")


def _at(res: Result, t: float) -> int:
    k = int(np.argmin(np.abs(res.time - t)))
    if abs(res.time[k] - t) > 1e-9:
        raise ValueError(f"t={t}: not on the saved grid")
    return k


def evaluate_claims(scenarios: dict[str, Scenario], runs: dict[str, CaseRun]) -> tuple[list[ClaimResult], dict]:
    """Claims C1–C14 of spec-004 §11 from the runs; returns the results and the numbers used."""
    claims = {c.id: c for s in scenarios.values() for c in s.claims}
    out: list[ClaimResult] = []
    info: dict = {}
    phys = "@physical"

    def r(key):
        return runs[key]

    have_phys = f"case1.ftsc{phys}" in runs

    # C1, C2: FTSC Case 1, 1e-4 band
    ft = _settle(r("case1.ftsc"), 1e-4)
    ft_p = _settle(r(f"case1.ftsc{phys}"), 1e-4) if have_phys else ft
    bands_txt = "; bands 0.02/1e-3/1e-6: " + ", ".join(
        f"{_fmt(_settle(r('case1.ftsc'), b))}" for b in (0.02, 1e-3, 1e-6)
    )
    for cid, j, target in (("C1", 0, 1.7), ("C2", 1, 1.9)):
        ok = abs(ft[j] - target) <= 0.1 and abs(ft_p[j] - target) <= 0.1
        txt = f"{ft[j]:.4f} s (printed gravity), {ft_p[j]:.4f} s (physical)"
        out.append(check(claims[cid], txt + (bands_txt if j == 0 else ""), bool(ok)))

    # C3: ASC slower in every band
    bands = r("case1.ftsc").config.bands
    asc_all = np.asarray(r("case1.asc").result.settling_online)
    ft_all = np.asarray(r("case1.ftsc").result.settling_online)
    ok = bool(np.all(asc_all > ft_all))
    txt = "; ".join(f"{b:g}: ASC {_fmt(asc_all[i])} vs FTSC {_fmt(ft_all[i])}" for i, b in enumerate(bands))
    out.append(check(claims["C3"], txt, ok))

    # C4: RFTSC Case 2, both joints 1.9 ± 0.15
    rf = _settle(r("case2.rftsc"), 1e-4)
    rf_p = _settle(r(f"case2.rftsc{phys}"), 1e-4) if have_phys else rf
    ok = bool(np.all(np.abs(rf - 1.9) <= 0.15) and np.all(np.abs(rf_p - 1.9) <= 0.15))
    out.append(check(claims["C4"], f"{_fmt(rf, digits=4)} (printed), {_fmt(rf_p, digits=4)} (physical)", ok))

    # C5: robust ASC worse than RFTSC, Case 2
    e_r = np.abs(r("case2.rftsc").result["e"][-1])
    e_a = np.abs(r("case2.robust_asc").result["e"][-1])
    s_r, s_a = _settle(r("case2.rftsc"), 0.02), _settle(r("case2.robust_asc"), 0.02)
    ok = bool(np.all(e_a > 5 * e_r) or np.all(s_a > s_r))
    txt = (f"final |e|: robust ASC {_fmt(e_a, 'rad', 4)} vs RFTSC {e_r[0]:.2e}/{e_r[1]:.2e} rad "
           f"(ratio {_fmt(e_a / e_r, '', 0)}); 2 % settling {_fmt(s_a)} vs {_fmt(s_r)}")
    out.append(check(claims["C5"], txt, ok))

    # C6: RFTSC Case 3 after the payload
    m6 = _window_max(r("case3.rftsc").result, "e", 5.0, np.inf)
    m6_p = _window_max(r(f"case3.rftsc{phys}").result, "e", 5.0, np.inf) if have_phys else m6
    ok = bool(np.all(m6 < 0.01) and np.all(m6_p < 0.01))
    out.append(check(claims["C6"], f"max_(t>=5) |e| = {_fmt(m6, 'rad', 4)} (printed), {_fmt(m6_p, 'rad', 4)} (physical)", ok))

    # C7: robust ASC Case 3 degrades after 5 s
    ra3 = r("case3.robust_asc").result
    before = np.abs(ra3["e"][_at(ra3, 4.99)])
    after = _window_max(ra3, "e", 5.0, 10.0)
    ratio = after.max() / before.max()
    ok = bool(ratio >= 3 and after.max() > 0.03)
    txt = (f"|e(4.99 s)| = {_fmt(before, 'rad', 4)}; max on 5-10 s = {_fmt(after, 'rad', 4)}; largest-joint ratio {ratio:.2f} "
           f"(per joint {_fmt(after / before, '', 2)})")
    low = [f"joint {j + 1}" for j in range(after.size) if after[j] / before[j] < 3]
    note7 = f"per-joint ratio below 3 for {', '.join(low)}; the verdict uses the largest joint error" if low else ""
    out.append(check(claims["C7"], txt, ok, note=note7))

    # C8: Case 4 similar step responses (2 % settling)
    s8_a, s8_r = _settle(r("case4.robust_asc_k4"), 0.02), _settle(r("case4.rftsc"), 0.02)
    ok = bool(np.all(np.abs(s8_a - s8_r) <= 0.5))
    out.append(check(claims["C8"], f"2 % settling: robust ASC K=4 {_fmt(s8_a)}, RFTSC K=1.8 {_fmt(s8_r)}", ok))

    # C9: robust ASC K = 4 peak torques
    p9 = r("case4.robust_asc_k4").result.u_peak
    p9_p = r(f"case4.robust_asc_k4{phys}").result.u_peak if have_phys else p9
    want9 = np.array([184.0, 104.0])
    ok = bool(np.all(np.abs(p9 - want9) <= 1.0) and np.all(np.abs(p9_p - want9) <= 1.0))
    out.append(check(claims["C9"], f"{_fmt(p9, 'N m', 2)} (printed), {_fmt(p9_p, 'N m', 2)} (physical)", ok))

    # C10: RFTSC K = 1.8 peak torques before the window
    r10 = r("case4.rftsc")
    p10 = _window_max(r10.result, "u", -np.inf, 3.5 - 1e-12)
    p10_p = _window_max(r(f"case4.rftsc{phys}").result, "u", -np.inf, 3.5 - 1e-12) if have_phys else p10
    want10 = np.array([59.0, 28.0])
    ok = bool(np.all(np.abs(p10 - want10) <= 1.0) and np.all(np.abs(p10_p - want10) <= 1.0))
    whole = r10.result.u_peak
    floor = r("case4.rftsc_delta_floor").result.u_peak
    txt = (f"t < 3.5 s: {_fmt(p10, 'N m', 2)} (printed), {_fmt(p10_p, 'N m', 2)} (physical); whole run (every tick, "
           f"dt = {r10.config.dt:g} s): {_fmt(whole, 'N m', 2)}; with the delta-floor variant: {_fmt(floor, 'N m', 2)}")
    out.append(check(claims["C10"], txt, ok, note="in-window spikes come from rule (8) at zero crossings of x1i (spec-004 finding 5)"))

    # C11: behaviour in the disturbance window
    w_r = _window_max(r("case4.rftsc").result, "e", 3.5, 5.0)
    w_a = _window_max(r("case4.robust_asc_k4").result, "e", 3.5, 5.0)
    ok = bool(np.all(w_r < 0.01) and np.all(w_a < 0.01))
    out.append(check(claims["C11"], f"max |e| on 3.5-5 s: RFTSC {_fmt(w_r, 'rad', 5)}, robust ASC {_fmt(w_a, 'rad', 5)}", ok))

    # C12: Fig. 9 gain variants
    lo, hi = r("fig9.rftsc_k0.8"), r("fig9.rftsc_k4")
    s_lo, s_hi = _settle(lo, 0.02), _settle(hi, 0.02)
    arm_gain = s_lo.max() - s_hi.max()
    w_lo, w_hi = _window_max(lo.result, "e", 3.5, 5.0), _window_max(hi.result, "e", 3.5, 5.0)
    ok = bool(arm_gain > 1.5 and np.all(w_lo < 0.02) and np.all(w_hi < 0.02))
    txt = (f"2 % settling K=0.8 {_fmt(s_lo)}, K=4 {_fmt(s_hi)}: arm faster by {arm_gain:.3f} s (per joint {_fmt(s_lo - s_hi)}); "
           f"max |e| on 3.5-5 s: {_fmt(w_lo, 'rad', 4)} (K=0.8), {_fmt(w_hi, 'rad', 4)} (K=4)")
    note = "joint 2 alone is faster by less than 1.5 s" if (s_lo - s_hi)[1] <= 1.5 else ""
    out.append(check(claims["C12"], txt, ok, note=note))

    # C13: Theorem 1 bound, Case 1
    run1 = r("case1.ftsc")
    res1, ctrl1 = run1.result, run1.system.controller
    conv = _settle(run1, 1e-6)
    ref0 = np.asarray(res1["ref"][0])
    b0 = float(ctrl1.settling_time_bound(jnp.asarray(res1["q"][0] - ref0), jnp.asarray(res1["qd"][0])))
    k2 = _at(res1, 0.2)
    step2 = np.ones(2)  # both references are 1 rad from t = 0.2 s on
    b2 = 0.2 + float(ctrl1.settling_time_bound(jnp.asarray(res1["q"][k2] - step2), jnp.asarray(res1["qd"][k2])))
    ok = bool(conv[0] <= b0 and conv.max() <= b2)
    txt = f"joint 1: {conv[0]:.4f} s <= {b0:.4f} s; both joints after the 0.2 s step: {conv.max():.4f} s <= {b2:.4f} s"
    out.append(check(claims["C13"], txt, ok))
    info["C13"] = {"bound_t0": b0, "bound_step2": b2, "converged": conv.tolist()}

    # C14: (A3) against the lumped uncertainty, Cases 2 and 3
    t2_, rho2, bnd2 = lumped_uncertainty(r("case2.rftsc"))
    t3_, rho3, bnd3 = lumped_uncertainty(r("case3.rftsc"))
    pre3 = (t3_ > 4.0) & (t3_ < 5.0)
    post3 = t3_ > 9.0
    viol2 = float(np.mean(rho2 > bnd2))
    violated = bool(rho2[-1] > bnd2[-1])
    txt = (f"set-point (t = 10 s): ||rho|| = {rho2[-1]:.3f} N m > bound {bnd2[-1]:.3f} N m (Case 2); Case 3 before the payload "
           f"{np.median(rho3[pre3]):.3f}, after {np.median(rho3[post3]):.3f} N m vs bound {np.median(bnd3[post3]):.3f}; "
           f"violated on {100 * viol2:.0f} % of Case 2's samples")
    out.append(
        check(claims["C14"], txt, None if violated else False, verdict="finding" if violated else None,
              note="a finding about the paper: Theorem 2's assumption (A3) fails in its own example; RFTSC still converges" if violated else "expected violation not observed")
    )
    info["C14"] = {"t2": t2_, "rho2": rho2, "bound2": bnd2, "t3": t3_, "rho3": rho3, "bound3": bnd3}
    return out, info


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
@register_paper(
    PAPER_ID,
    title="Zhao, Li, Zhu, Gao: a new robust finite-time control approach for robotic manipulators (FTSC / RFTSC)",
    citation="D. Zhao, S. Li, Q. Zhu, F. Gao, A New Robust Finite-Time Control Approach for Robotic Manipulators, "
    "IET Control Theory & Applications (author manuscript, ~2010); spec-004",
)
def reproduce(out_dir: Path, *, fast: bool = False) -> PaperReport:
    out_dir = Path(out_dir)
    scenarios = {f: load_scenario(f"{PAPER_ID}/{f}") for f in FILES}
    specs = [(f, c, "printed") for f, c in PRINTED_RUNS] + [(f, c, "physical") for f, c in PHYSICAL_RUNS]
    runs = run_cases(specs, fast=fast)
    claims, info = evaluate_claims(scenarios, runs)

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
        "from the band, tick resolution; peak torques over every tick except C10's pre-window peaks (saved 1 ms grid).",
        f"Theorem 1 bound (C13): {info['C13']['bound_t0']:.4f} s from t = 0, {info['C13']['bound_step2']:.4f} s after the joint-2 step.",
        "C14 is a finding about the paper, not a defect of the reproduction: the example violates (A3) at the set-point, so "
        "Theorem 2 does not strictly apply in Cases 2-4 (spec-004 finding 4).",
        "Fig. 1 of the paper is said to show coupling; with the exact model (Case 1) the joints decouple completely "
        "(joint 2 moves < 1e-5 rad before its step here, ZOH round-off only).",
    ]
    notes += [f"flag [{f.tag}] {f.item}: {f.note}" for f in scenarios["case1"].flags]
    notes += [f"flag [{f.tag}] {f.item}: {f.note}" for f in scenarios["case4"].flags if f.item in ("cases.rftsc_delta_floor", "C10 window", "Case 4 text 'entered steady state after t = 3.5 s'")]
    notes += [f"flag [{f.tag}] {f.item}: {f.note}" for f in scenarios["fig9"].flags if f.item == "C12 tolerance"]
    return PaperReport(
        paper_id=PAPER_ID,
        title="Zhao, Li, Zhu, Gao (~2010): robust finite-time set-point control of a two-link arm (FTSC / RFTSC)",
        citation=scenarios["case1"].citation,
        claims=claims,
        metrics=table,
        figures=figures,
        results=files,
        notes=notes,
    )
