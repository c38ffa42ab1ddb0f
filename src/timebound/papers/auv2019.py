"""Reproduction of auv2019: FTSMDO + adaptive fixed-time SMC, AUV depth control
(scenarios ``auv2019/no_deadzone`` for Figs. 2–7 and ``auv2019/deadzone`` for Figs. 8–10).

The scenario files use the built-in blocks ``auv_depth_plane`` (plant), ``ftsmdo`` and
``ured`` (observers) and ``adaptive_fixed_time_smc`` (controller) of
:mod:`timebound.scenarios.builtin`. :func:`prepare_loop` completes a built loop: the
controller's simulation oracle for ``e_n'`` (``s_source = "oracle"``) and the observer's
reference for ``Z(0) = 0`` are taken from the loop itself.

Claims are checked against independent sources: the bounds (12) and (18)
(:mod:`timebound.bounds`), the lumped disturbance ``D = g h_dz(v) + d`` recomputed from the
recorded applied and commanded inputs (not from the observer), and an isolated Lemma-3 run
(FTSMDO on a first-order chain with a constant disturbance) for the non-uniformity of (12).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.optimize

from .. import bounds, metrics
from ..controllers.adaptive_smc import fixed_time_smc_exponents
from ..controllers.linear import ZeroControl
from ..observers.ftsmdo import FTSMDO, LumpedChainModel, SlidingAuxiliary
from ..observers.ured import URED
from ..plants.auv import AUVDepthPlane
from ..plants.integrator_chain import IntegratorChain
from ..report import MetricTable, PaperOutput, save_figure
from ..scenarios import load_scenario
from ..scenarios.schema import bind_loop
from ..signals import Constant, SinusoidalDisturbance
from ..sim import ClosedLoop, SimConfig, simulate
from .registry import Paper

__all__ = ["prepare_loop", "lumped_disturbance", "lemma3_run", "first_factor_12", "reproduce"]

PAPER_ID = "auv2019"


def prepare_loop(system: ClosedLoop) -> ClosedLoop:
    """Attach the controller's oracle and give the observer the loop's reference (for
    ``initial = "Z_zero"``) when it has none (the blocks' ``bind_loop``, which
    :meth:`~timebound.scenarios.Scenario.build` already applies; idempotent)."""
    return bind_loop(system)


def lumped_disturbance(plant: AUVDepthPlane | IntegratorChain, res, m: float = 1.0) -> np.ndarray:
    """``D = g h_dz(v) + d`` of (8) from a result's recorded ``u`` (commanded ``v``),
    ``u_applied`` (``DZ(v) = m v + h_dz(v)``) and exogenous ``d``; independent of the observer."""
    v, applied, w = res["u"][:, 0], res["u_applied"][:, 0], res["d"][:, 0]
    if isinstance(plant, AUVDepthPlane):
        g, d = float(plant.input_gain), np.asarray(plant.chain_disturbance(w))
    else:
        g, d = 1.0, w
    return g * (applied - m * v) + d


# ------------------------------------------------------------------ Lemma 3 in isolation
def lemma3_run(phi1: float, phi2: float, eta: float, p: float, x0: float, D0: float, *, t1: float = 6.0, dt: float = 1e-4):
    """The FTSMDO on ``x' = D0`` (order-1 chain, ``u = 0``), ``sigma(0) = x0``, ``y(0) = 0``:
    Lemma 3's closed loop ``sigma' = -phi1 sig^{1/2} sigma - phi2 sig^p sigma + zeta``,
    ``zeta(0) = D0``. Returns the result (signal ``sigma``)."""
    chain = IntegratorChain(1)
    obs = FTSMDO(SlidingAuxiliary([], LumpedChainModel(chain), Constant([0.0]), "Z_zero"), phi1, phi2, eta, p)
    loop = ClosedLoop(plant=chain, controller=ZeroControl(1), reference=Constant([0.0]), observer=obs,
                      disturbance=SinusoidalDisturbance(0.0, offset=D0))
    return simulate(loop, np.array([x0]), SimConfig(t1=t1, dt=dt, mode="continuous", save_every=10))


# ------------------------------------------------------------------ metrics
def _hf_ratio(t, v, window_s: float = 0.05, t_start: float = 2.0) -> float:
    """RMS of ``v`` minus its centred moving average over ``window_s``, over RMS(v)."""
    dt = float(t[1] - t[0])
    w = max(3, int(round(window_s / dt)) | 1)
    ma = np.convolve(v, np.ones(w) / w, mode="same")
    m = (t >= t_start) & (t <= t[-1] - window_s)
    return float(np.sqrt(np.mean((v[m] - ma[m]) ** 2)) / np.sqrt(np.mean(v[m] ** 2)))


def _value_at(t, y, t0: float) -> float:
    """``y`` at the first saved time ``>= t0`` (``nan`` if ``t0`` is not finite)."""
    if not np.isfinite(t0):
        return float("nan")
    return float(y[min(int(np.searchsorted(t, t0)), len(t) - 1)])


def _case_row(name: str, res, plant, m: float) -> dict:
    t = res.time
    e1 = res["e"][:, 0]
    D = lumped_disturbance(plant, res, m)
    err = D - res["d_hat"][:, 0]
    Dmax = float(np.max(np.abs(D)))
    last = t >= 15.0
    return {
        "case": name,
        "status": res.status,
        "T_e1_1e-2": float(res.settling_online[0, 0]),
        "T_e1_1e-3": float(res.settling_online[1, 0]),
        "max_e1_15_20": float(np.max(np.abs(e1[last]))),
        "max_D": Dmax,
        "T_obs_1pct": metrics.settling_time(t, err, 0.01 * Dmax),
        "resid_15_20": float(np.max(np.abs(err[last]))),
        "T_sigma_1e-3": metrics.settling_time(t, res["sigma"], 1e-3),
        "T_s_1e-2": metrics.settling_time(t, res["s"], 1e-2),
        "T_u_n_0.1": metrics.settling_time(t, res["u_n"], 0.1),
        "u_n_at_T_sigma": _value_at(t, res["u_n"], metrics.settling_time(t, res["sigma"], 1e-3)),
        "max_abs_v": float(res.u_peak[0]),
        "max_abs_delta_15_20": float(np.max(np.abs(res["u_applied"][last, 0]))),
        "hf_ratio_v": _hf_ratio(t, res["u"][:, 0]),
        "chattering_index_v": float(metrics.chattering_index(t, res["u"][:, 0], t_start=2.0)),
        "phi_hat_final": float(res["phi_hat"][-1]),
        "max_s_15_20": float(np.max(np.abs(res["s"][last]))),
    }


# ------------------------------------------------------------------ figures
def _fig_states(results, cases, plant, title):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(7, 6.5), sharex=True)
    for c in cases:
        r = results[c]
        for i, lab in enumerate(("z [m]", "w [m/s]", "p [m/s²]")):
            ax[i].plot(r.time, r["x"][:, i], label=c)
            ax[i].set_ylabel(lab)
    ax[0].plot(results[cases[0]].time, results[cases[0]]["ref"][:, 0], "k--", lw=0.8, label="z_d")
    ax[0].legend(fontsize=7)
    ax[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _fig_pitch(results, cases, title):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(7, 6.5), sharex=True)
    for c in cases:
        r = results[c]
        ax[0].plot(r.time, r["x"][:, 0], label=c)
        ax[1].plot(r.time, r["theta"], label=c)
        ax[2].plot(r.time, r["q_pitch"], label=c)
    ax[0].plot(results[cases[0]].time, results[cases[0]]["ref"][:, 0], "k--", lw=0.8, label="z_d")  # the reference, as in Fig. 2
    for a, lab in zip(ax, ("z [m]", "θ [rad]", "q [rad/s]")):
        a.set_ylabel(lab)
    ax[0].legend(fontsize=7)
    ax[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _fit_ylim(ax, t0: float, t1: float) -> None:
    """Scale the y axis of a zoomed panel to the data drawn inside ``[t0, t1]``."""
    lo, hi = np.inf, -np.inf
    for line in ax.get_lines():
        x, y = np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float)
        m = (x >= t0) & (x <= t1) & np.isfinite(y)
        if m.any():
            lo, hi = min(lo, y[m].min()), max(hi, y[m].max())
    if np.isfinite(lo) and hi > lo:
        pad = 0.05 * (hi - lo)
        ax.set_ylim(lo - pad, hi + pad)


def _fig_pairs(results, cases, series, ylabels, title, zoom=None):
    """One row per entry of ``series``: a function ``(name, result) -> [(label, y), ...]``."""
    import matplotlib.pyplot as plt

    ncol = 2 if zoom else 1
    fig, ax = plt.subplots(len(series), ncol, figsize=(7 * ncol, 2.4 * len(series) + 0.6), squeeze=False)
    for i, fn in enumerate(series):
        for c in cases:
            r = results[c]
            for lab, y in fn(c, r):
                for j in range(ncol):
                    ax[i, j].plot(r.time, y, label=lab, lw=1.0)
        for j in range(ncol):
            ax[i, j].set_ylabel(ylabels[i])
            if j == 1:
                ax[i, j].set_xlim(*zoom)
                _fit_ylim(ax[i, j], *zoom)
        ax[i, 0].legend(fontsize=7)
    for j in range(ncol):
        ax[-1, j].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------ reproduce
_FAST_CASES = {
    "no_deadzone": ["B_x001", "B_x111", "B_eta10_x001"],
    "deadzone": ["proposed_x001", "proposed_x111", "proposed_printed_sign_x001", "proposed_printed_sign_x111"],
}
FAST_DT = 1e-3


def _run_scenario(scen_id: str, out_dir: Path, fast: bool):
    scen = load_scenario(f"{PAPER_ID}/{scen_id}")
    names = _FAST_CASES[scen_id] if fast else scen.case_names()
    results, rows, files, plants = {}, [], [], {}
    for name in names:
        case = scen.case(name)
        system, x0, cfg = case.build()
        system = prepare_loop(system)
        if fast:
            cfg = dataclasses.replace(cfg, dt=FAST_DT, save_every=5)
        res = simulate(system, x0, cfg, name=f"{scen_id}.{name}")
        m = float(system.controller.model.m)
        results[name], plants[name] = res, system.plant
        rows.append(_case_row(name, res, system.plant, m) | {"scenario": scen_id})
        files.append(res.save(out_dir / f"{scen_id}_{name}.nc"))
    return scen, results, pd.DataFrame(rows), files, plants


def first_factor_12(phi1: float, phi2: float, p: float, eps: float) -> float:
    """First factor of (12): ``1/(phi2 (p-1) eps^(p-1)) + 2 eps^(1/2)/phi1`` (the times of the
    ``sig^p`` phase from infinity to ``eps`` and of the ``sig^(1/2)`` phase from ``eps`` to 0)."""
    return 1 / (phi2 * (p - 1) * eps ** (p - 1)) + 2 * math.sqrt(eps) / phi1


def _recurrence_residual(g) -> float:
    """``max_i |gamma_{i-1} (2 gamma_{i+1} - gamma_i) - gamma_i gamma_{i+1}|`` with ``gamma_{n+1} = 1``
    (Lemma 4's recurrence; zero for a consistent list)."""
    ge = np.append(np.asarray(g, dtype=float), 1.0)
    return max(abs(ge[i - 1] * (2 * ge[i + 1] - ge[i]) - ge[i] * ge[i + 1]) for i in range(1, 3))


#: Lemma 3's gains for the isolated runs of F2 and the split level of F9: phi1 = 9.456 > M h(phi1)
#: with phi2, eta and p of the paper, so that (12)'s conditions hold for L = 0 (an analysis
#: choice of this reproduction, not a scenario of the paper)
LEMMA3_GAINS = {"phi1": 9.456, "phi2": 8.0, "eta": 6.0, "p": 1.5}
#: gamma_n of the exponent list as printed, (19/20, 19/21, 19/22) (docs/papers/auv2019.md §0.4)
PRINTED_GAMMA_N = 19 / 22


def _gains(scen, case: str) -> tuple[dict, dict]:
    """The observer's and the controller's parameters of ``case`` as its scenario file gives them."""
    c = scen.case(case)
    return c.observer.params, c.controller.params


def _bound12(obs: dict, L: float, **kw):
    return bounds.fixed_time_super_twisting_bound(float(obs["phi1"]), float(obs["phi2"]), float(obs["eta"]), float(obs["p"]), L, **kw)


def claim_values(tab_a: pd.DataFrame, tab_b: pd.DataFrame, plants_a: dict, *, fast: bool = False, scen_a=None) -> MetricTable:
    """The metrics that claims C1-C10 and findings F1-F12 read: every column of the case table
    (run = case name), the bounds (12) and (18) for the gains of the scenario file ``scen_a``
    (default: the packaged ``auv2019/no_deadzone``), the Lemma 3 runs of F2, the split level
    of F9 and the exponent recurrence of F10."""
    scen_a = scen_a if scen_a is not None else load_scenario(f"{PAPER_ID}/no_deadzone")
    obs, ctl = _gains(scen_a, "B_x001")
    k, K, gamma_n, eta_n = ctl["k"], ctl["K"], float(ctl["gamma_n"]), float(ctl["eta_n"])
    v = MetricTable()
    for tab in (tab_a, tab_b):
        for _, row in tab.iterrows():
            for col, x in row.items():
                if col not in ("case", "status", "scenario"):
                    v.add(row["case"], col, x)
    cases = set(tab_a["case"]) | set(tab_b["case"])
    A = tab_a.set_index("case")
    v.add("B", "T_e1_1e-2_abs_diff", abs(A.loc["B_x001", "T_e1_1e-2"] - A.loc["B_x111", "T_e1_1e-2"]))

    # bounds (12) (Lemma 3) and (18) (Lemma 4) for the paper's gains
    L_B = float(np.max(np.abs(np.asarray(plants_a["B_x001"].chain_disturbance(1000.0)))))  # sup|d'| for d = a sin t
    b12_0, b12_L = _bound12(obs, 0.0), _bound12(obs, L_B)  # the paper's observer gains (F1)
    v.add("bounds", "sup_abs_dD", L_B)
    v.add("bounds", "bound12_applicable_L0", float(b12_0.applicable))
    v.add("bounds", "bound12_applicable_L", float(b12_L.applicable))
    v.add("bounds", "bound12_phi1_over_h_L0", float(obs["phi1"]) / b12_0.details["h"])  # (12) needs phi1 > M h(phi1)
    v.add("bounds", "bound12_M_L0", float(obs["eta"]) + 0.0)  # M = eta + L for L = 0
    v.add("bounds", "bound18", bounds.bi_limit_chain_bound(tuple(k), tuple(K), gamma_n, eta_n).value)
    v.add("bounds", "bound18_printed_gamma", bounds.bi_limit_chain_bound(tuple(k), tuple(K), PRINTED_GAMMA_N, eta_n).value)
    if "B_bound12_valid_x001" in cases:
        obs_v, ctl_v = _gains(scen_a, "B_bound12_valid_x001")
        b12v = _bound12(obs_v, L_B)
        v.add("bounds", "bound12_valid_gains", b12v.value)
        v.add("bounds", "bound12_valid_gains_applicable", float(b12v.applicable))
        un0 = float(A.loc["B_bound12_valid_x001", "u_n_at_T_sigma"])
        v.add("B_bound12_valid_x001", "abs_u_n_at_T_sigma", abs(un0))
        v.add("B_bound12_valid_x001", "reaching_time_bound_u_n", abs(un0) / float(ctl_v["eta_s"]))  # |u_n| / eta_s

    # F2: Lemma 3 in isolation, gains that satisfy (12)'s conditions
    g3 = LEMMA3_GAINS
    b12_ok = _bound12(g3, 0.0)
    runs = {"x0=1, zeta0=0": (1.0, 0.0), "x0=100, zeta0=0": (100.0, 0.0), "x0=0, zeta0=10": (0.0, 10.0), "x0=100, zeta0=-10": (100.0, -10.0)}
    t_sig, t_zeta = {}, {}
    for lab, (x0, D0) in runs.items():
        r = lemma3_run(g3["phi1"], g3["phi2"], g3["eta"], g3["p"], x0, D0, t1=4.0 if fast else 6.0, dt=1e-3 if fast else 1e-4)
        t_sig[lab] = metrics.settling_time(r.time, r["sigma"], 1e-3)
        t_zeta[lab] = metrics.settling_time(r.time, r["observer_y"] + D0, 1e-3)  # zeta = y + D, D = D0
    v.add("lemma3", "bound12", b12_ok.value)
    v.add("lemma3", "sigma_settling_zeta0_zero", [t for k, t in t_sig.items() if k.endswith("zeta0=0")])
    v.add("lemma3", "sigma_settling_zeta0_nonzero", [t for k, t in t_sig.items() if not k.endswith("zeta0=0")])
    v.add("lemma3", "zeta_settling", list(t_zeta.values()))
    v.add("lemma3", "zeta_lower_bound", max(abs(D0) for _, D0 in runs.values()) / g3["eta"])  # |zeta0| / (eta + L), L = 0

    # F9: the paper's "optimal" eps of (12) is not the minimiser of its first factor (docs/papers/auv2019.md §0.3)
    phi1, phi2, p = float(obs["phi1"]), float(obs["phi2"]), float(obs["p"])
    eps_star = (phi1 / phi2) ** (1 / (p - 0.5))
    eps_seed = (phi1 / phi2) ** (1 / (p + 0.5))
    opt = scipy.optimize.minimize_scalar(lambda le: first_factor_12(phi1, phi2, p, math.exp(le)), bounds=(-10, 10), method="bounded",
                                         options={"xatol": 1e-10})
    v.add("split_level", "minimiser_minus_eps_star", abs(math.exp(opt.x) - eps_star))
    v.add("split_level", "first_factor_seed_eps", first_factor_12(phi1, phi2, p, eps_seed))
    v.add("split_level", "first_factor_eps_star", first_factor_12(phi1, phi2, p, eps_star))
    v.add("split_level", "bound12_eps_star", _bound12(g3, 0.0).value)
    v.add("split_level", "bound12_seed_eps", _bound12(g3, 0.0, eps="seed").value)

    # F10: the printed gamma list breaks Lemma 4's recurrence (docs/papers/auv2019.md §0.4)
    g_rec, _ = fixed_time_smc_exponents(len(k), gamma_n, eta_n)
    g_pr, _ = fixed_time_smc_exponents(len(k), gamma_n, eta_n, "printed_reverse")
    v.add("exponents", "recurrence_residual_printed", _recurrence_residual(g_pr))
    v.add("exponents", "recurrence_residual_generated", _recurrence_residual(g_rec))
    return v


def reproduce(out_dir: Path, *, fast: bool = False) -> PaperOutput:
    out_dir = Path(out_dir)
    scen_a, res_a, tab_a, files_a, plants_a = _run_scenario("no_deadzone", out_dir, fast)
    scen_b, res_b, tab_b, files_b, plants_b = _run_scenario("deadzone", out_dir, fast)
    values = claim_values(tab_a, tab_b, plants_a, fast=fast, scen_a=scen_a)

    # figures
    figs = []
    fa = ["B_x001", "B_x111"]
    plant = plants_a["B_x001"]
    m1 = 1.0
    figs += save_figure(_fig_states(res_a, fa, plant, "Fig. 2: states (z, w, p), no dead-zone"), out_dir / "fig2_states_zwp")
    figs += save_figure(_fig_pitch(res_a, fa, "Fig. 3: original variables (z, θ, q)"), out_dir / "fig3_states_z_theta_q")
    figs += save_figure(_fig_pairs(
        res_a, fa,
        [lambda c, r: [(c, r["x"][:, 0])] + ([("z_d", r["ref"][:, 0])] if c == fa[0] else []),
         lambda c, r: [(f"D {c}", lumped_disturbance(plant, r, m1)), (f"D_hat {c}", r["d_hat"][:, 0])],
         lambda c, r: [(c, lumped_disturbance(plant, r, m1) - r["d_hat"][:, 0])]],
        ["z [m]", "D, D_hat", "D - D_hat"], "Fig. 4: depth tracking and disturbance estimate", zoom=(0, 3)), out_dir / "fig4_depth_disturbance")
    figs += save_figure(_fig_pairs(
        res_a, fa, [lambda c, r: [(f"delta_s {c}", r["u"][:, 0])], lambda c, r: [(f"d {c}", lumped_disturbance(plant, r, m1))]],
        ["δ_s [rad]", "d"], "Fig. 5: control input δ_s and disturbance d", zoom=(0, 2)), out_dir / "fig5_control")
    fo = [c for c in ("B_x001", "B_x111", "B_eta10_x001") if c in res_a]
    figs += save_figure(_fig_pairs(
        res_a, fo, [lambda c, r: [(c, np.abs(lumped_disturbance(plant, r, m1) - r["d_hat"][:, 0]) + 1e-12)]],
        ["|D - D_hat|"], "Fig. 6: observer error, both initial states (and eta = 10)"), out_dir / "fig6_observer")
    figs += save_figure(_fig_pairs(res_a, fa, [lambda c, r: [(c, r["phi_hat"])], lambda c, r: [(c, r["s"])]],
                                   ["φ_hat", "s"], "Fig. 7: adaptive gain and sliding variable", zoom=(0, 2)), out_dir / "fig7_adaptive")
    fb = list(res_b)
    pb = plants_b[fb[0]]
    figs += save_figure(_fig_pairs(
        res_b, fb, [lambda c, r: [(f"D {c}", lumped_disturbance(pb, r, 1.0))] if c.endswith("x001") and c.startswith("proposed") else [],
                    lambda c, r: [(f"D_hat {c}", r["d_hat"][:, 0])],
                    lambda c, r: [(c, lumped_disturbance(pb, r, 1.0) - r["d_hat"][:, 0])]],
        ["D", "D_hat (FTSMDO / URED)", "D - D_hat"], "Fig. 8: compound disturbance and its estimates, dead-zone", zoom=(0, 4)),
        out_dir / "fig8_deadzone_observers")
    figs += save_figure(_fig_pairs(res_b, fb, [lambda c, r: [(c, r["u"][:, 0])], lambda c, r: [(c, r["u_applied"][:, 0])]],
                                   ["v [rad]", "δ_s = DZ(v) [rad]"], "Fig. 9: commanded v and applied δ_s", zoom=(0, 4)),
                        out_dir / "fig9_deadzone_control")
    figs += save_figure(_fig_pairs(res_b, fb, [lambda c, r: [(c, r["x"][:, 0])], lambda c, r: [(c, r["e"][:, 0])]],
                                   ["z [m]", "e1 [m]"], "Fig. 10: depth and depth error, dead-zone", zoom=(5, 20)),
                        out_dir / "fig10_deadzone_tracking")

    table = pd.concat([tab_a, tab_b], ignore_index=True)
    notes = [f"flag ({s.id}): {f.item} [{f.tag}] {f.value}: {f.note}" for s in (scen_a, scen_b) for f in s.flags]
    notes.append(f"fast mode: dt = {FAST_DT} and a subset of cases" if fast else "full mode: every case at the scenario's dt")
    notes.append("settling times of the observer error, sigma, s and u_n, and the chattering index, are grid-sampled: read on the "
                 "saved grid (one tick in save_every of the scenario file, linear interpolation between saved points), not at every tick")
    not_run = {c for s in (scen_a, scen_b) for c in s.case_names()} - set(table["case"])
    return PaperOutput(values=values, metrics=table, figures=figs, results=files_a + files_b, notes=notes, not_run=not_run)


PAPER = Paper(PAPER_ID, reproduce)
