"""Reproduction of seed 002: FTSMDO + adaptive fixed-time SMC, AUV depth control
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
from fractions import Fraction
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
from ..report import PaperReport, check, save_figure
from ..scenarios import load_scenario
from ..scenarios.schema import bind_loop
from ..signals import Constant, SinusoidalDisturbance
from ..sim import ClosedLoop, SimConfig, simulate
from .registry import register_paper

__all__ = ["prepare_loop", "lumped_disturbance", "lemma3_run", "reproduce"]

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


def _first_factor_12(phi1: float, phi2: float, p: float, eps: float) -> float:
    """First factor of (12): ``1/(phi2 (p-1) eps^(p-1)) + 2 eps^(1/2)/phi1`` (the times of the
    ``sig^p`` phase from infinity to ``eps`` and of the ``sig^(1/2)`` phase from ``eps`` to 0)."""
    return 1 / (phi2 * (p - 1) * eps ** (p - 1)) + 2 * math.sqrt(eps) / phi1


def _fmt(x: float, unit: str = "s") -> str:
    return "inf" if not np.isfinite(x) else f"{x:.3g} {unit}".strip()


@register_paper(PAPER_ID)
def reproduce(out_dir: Path, *, fast: bool = False) -> PaperReport:
    out_dir = Path(out_dir)
    scen_a, res_a, tab_a, files_a, plants_a = _run_scenario("no_deadzone", out_dir, fast)
    scen_b, res_b, tab_b, files_b, plants_b = _run_scenario("deadzone", out_dir, fast)
    claims = {c.id: c for c in scen_a.claims + scen_b.claims}
    A = tab_a.set_index("case")
    Bt = tab_b.set_index("case")
    out = []

    # C1 tracking by 7 s, both initial states
    T = [A.loc[c, "T_e1_1e-2"] for c in ("B_x001", "B_x111")]
    out.append(check(claims["C1"], f"T(|e1|<1e-2) = {T[0]:.3f} s ([0;0;1]), {T[1]:.3f} s ([1;1;1])", bool(max(T) <= 7.0)))

    # C2 observer by 2 s
    To = [A.loc[c, "T_obs_1pct"] for c in ("B_x001", "B_x111")]
    out.append(check(claims["C2"], f"last exit of |D - D_hat| > 1% max|D| (= {0.01 * A.loc['B_x001', 'max_D']:.3g}): "
                     f"{To[0]:.3f} s, {To[1]:.3f} s", bool(max(To) <= 2.0)))

    # C3 near independence
    out.append(check(claims["C3"], f"|{T[0]:.3f} - {T[1]:.3f}| = {abs(T[0] - T[1]):.3f} s", bool(abs(T[0] - T[1]) <= 1.0)))

    # C4 chattering
    hf = [A.loc[c, "hf_ratio_v"] for c in ("B_x001", "B_x111")]
    out.append(check(claims["C4"], f"HF RMS / RMS(v) = {hf[0]:.2e}, {hf[1]:.2e}", bool(max(hf) < 0.01)))

    # bounds
    L_B = float(np.max(np.abs(np.asarray(plants_a["B_x001"].chain_disturbance(1000.0)))))  # sup|d'| for d = a sin t
    b12_0 = bounds.fixed_time_super_twisting_bound(4.0, 8.0, 6.0, 1.5, 0.0)
    b12_L = bounds.fixed_time_super_twisting_bound(4.0, 8.0, 6.0, 1.5, L_B)
    b18 = bounds.bi_limit_chain_bound((6, 11, 6), (6, 11, 6), 19 / 20, 21 / 20)
    b18_printed = bounds.bi_limit_chain_bound((6, 11, 6), (6, 11, 6), 19 / 22, 21 / 20)
    T3 = [A.loc[c, "T_e1_1e-3"] for c in ("B_x001", "B_x111")]
    out.append(check(claims["C5"], f"T1 (12): {b12_L.reason}; T2 (18) = {b18.value:.1f} s; measured T(|e1|<1e-3) = "
                     f"{T3[0]:.2f}, {T3[1]:.2f} s (below T2 alone, but (31) cannot be evaluated)", None, verdict="not_reproducible"))
    out.append(check(claims["F1"], f"L = 0: {b12_0.reason}. L = sup|D'| = {L_B:.3f}: {b12_L.reason}", None, verdict="finding"))

    # F2: Lemma 3 in isolation, gains that satisfy (12)'s conditions
    b12_ok = bounds.fixed_time_super_twisting_bound(9.456, 8.0, 6.0, 1.5, 0.0)
    runs = {"x0=1, zeta0=0": (1.0, 0.0), "x0=100, zeta0=0": (100.0, 0.0), "x0=0, zeta0=10": (0.0, 10.0), "x0=100, zeta0=-10": (100.0, -10.0)}
    t_sig, t_zeta = {}, {}
    for lab, (x0, D0) in runs.items():
        r = lemma3_run(9.456, 8.0, 6.0, 1.5, x0, D0, t1=4.0 if fast else 6.0, dt=1e-3 if fast else 1e-4)
        t_sig[lab] = metrics.settling_time(r.time, r["sigma"], 1e-3)
        t_zeta[lab] = metrics.settling_time(r.time, r["observer_y"] + D0, 1e-3)  # zeta = y + D, D = D0
    uniform = [v for k, v in t_sig.items() if k.endswith("zeta0=0")]
    shifted = [v for k, v in t_sig.items() if not k.endswith("zeta0=0")]
    nonuni = min(shifted) > b12_ok.value and max(uniform) <= b12_ok.value
    out.append(check(claims["F2"], "(12) = %.3f s; T(|sigma|<1e-3): " % b12_ok.value + ", ".join(f"{k}: {v:.3f} s" for k, v in t_sig.items())
                     + "; T(|zeta|<1e-3): " + ", ".join(f"{v:.3f}" for v in t_zeta.values())
                     + f" s (zeta cannot reach 0 before |zeta0|/(eta+L) = {10 / 6:.3f} s)", None, verdict="finding" if nonuni else "fail"))

    # F3 residual
    if "B_eta10_x001" in A.index:
        r6, r10, Dm = A.loc["B_x001", "resid_15_20"], A.loc["B_eta10_x001", "resid_15_20"], A.loc["B_x001", "max_D"]
        ok = r6 > 1e-2 and r10 < 1e-3 * Dm
        out.append(check(claims["F3"], f"max|D - D_hat| over 15-20 s: eta = 6: {r6:.3g}; eta = 10: {r10:.3g} (sup|D'| = {L_B:.3f})",
                         None, verdict="finding" if ok else "fail"))
    # F4 bound (18)
    out.append(check(claims["F4"], f"(18) = {b18.value:.1f} s (gamma_n = 19/20), {b18_printed.value:.1f} s (gamma_n = 19/22); "
                     f"measured T(|e1|<1e-3) = {T3[0]:.2f}, {T3[1]:.2f} s", None, verdict="finding"))
    # F5 reading A
    if "A_literal_x001" in A.index:
        a = A.loc["A_literal_x001"]
        out.append(check(claims["F5"], f"A: max|delta_s| over 15-20 s = {a['max_abs_delta_15_20']:.0f} rad, max|e1| over 15-20 s = "
                         f"{a['max_e1_15_20']:.3g} m, T(|e1|<1e-2) = {_fmt(a['T_e1_1e-2'])}; B: {A.loc['B_x001', 'max_abs_delta_15_20']:.2f} rad",
                         None, verdict="finding"))
    if "B_far_xm100" in A.index:
        out.append(check(claims["F6"], f"T(|e1|<1e-2) = {A.loc['B_far_xm100', 'T_e1_1e-2']:.2f} s from (-100, 0, 0) vs {T[0]:.2f} s from (0, 0, 1)",
                         None, verdict="finding"))

    # F9: the seed's "optimal" eps of (12) is not the minimiser of its first factor (spec-002 §0.3)
    eps_star = (4.0 / 8.0) ** (1 / (1.5 - 0.5))
    eps_seed = (4.0 / 8.0) ** (1 / (1.5 + 0.5))
    opt = scipy.optimize.minimize_scalar(lambda le: _first_factor_12(4.0, 8.0, 1.5, math.exp(le)), bounds=(-10, 10), method="bounded",
                                         options={"xatol": 1e-10})
    f_star, f_seed = _first_factor_12(4.0, 8.0, 1.5, eps_star), _first_factor_12(4.0, 8.0, 1.5, eps_seed)
    b_star = bounds.fixed_time_super_twisting_bound(9.456, 8.0, 6.0, 1.5, 0.0)
    b_seed = bounds.fixed_time_super_twisting_bound(9.456, 8.0, 6.0, 1.5, 0.0, eps="seed")
    ok9 = abs(math.exp(opt.x) - eps_star) < 1e-6 and f_seed > f_star
    out.append(check(claims["F9"], f"phi1 = 4, phi2 = 8, p = 1.5: first factor {f_star:.4f} at eps* = (phi1/phi2)^(1/(p-1/2)) = {eps_star:.4f}, "
                     f"{f_seed:.4f} at the seed's (phi1/phi2)^(1/(p+1/2)) = {eps_seed:.4f}; numerical minimiser {math.exp(opt.x):.6f}; "
                     f"(12) for phi1 = 9.456, eta = 6, L = 0: {b_star.value:.4f} s (eps*), {b_seed.value:.4f} s (seed's eps)",
                     None, verdict="finding" if ok9 else "fail"))

    # F10: the printed gamma list breaks Lemma 4's recurrence (spec-002 §0.4); settling with either order
    g_rec, _ = fixed_time_smc_exponents(3, 19 / 20, 21 / 20)
    g_pr, _ = fixed_time_smc_exponents(3, 19 / 20, 21 / 20, "printed_reverse")

    def rec_residual(g):  # gamma_{i-1} (2 gamma_{i+1} - gamma_i) - gamma_i gamma_{i+1}, gamma_{n+1} = 1
        ge = np.append(np.asarray(g, dtype=float), 1.0)
        return max(abs(ge[i - 1] * (2 * ge[i + 1] - ge[i]) - ge[i] * ge[i + 1]) for i in range(1, 3))

    if all(c in A.index for c in ("B_printed_gamma_x001", "B_printed_gamma_x111")):
        tp2 = [A.loc[c, "T_e1_1e-2"] for c in ("B_printed_gamma_x001", "B_printed_gamma_x111")]
        tp3 = [A.loc[c, "T_e1_1e-3"] for c in ("B_printed_gamma_x001", "B_printed_gamma_x111")]
        T3r = [A.loc[c, "T_e1_1e-3"] for c in ("B_x001", "B_x111")]
        out.append(check(claims["F10"], f"recurrence residual: printed (19/20, 19/21, 19/22) {rec_residual(g_pr):.2e}, generated "
                         f"({', '.join(str(Fraction(x).limit_denominator(100)) for x in g_rec)}) {rec_residual(g_rec):.1e}; "
                         f"T(|e1|<1e-2) printed {tp2[0]:.2f}, {tp2[1]:.2f} s vs generated {T[0]:.2f}, {T[1]:.2f} s; "
                         f"T(|e1|<1e-3) printed {tp3[0]:.2f}, {tp3[1]:.2f} s vs generated {T3r[0]:.2f}, {T3r[1]:.2f} s",
                         None, verdict="finding" if rec_residual(g_pr) > 1e-3 > rec_residual(g_rec) else "fail"))

    # F11: (31) T_z <= T1 + T2 leaves out the reaching phase of s = u_n + (D - D_hat) (spec-002 §0.7, §6)
    if "B_bound12_valid_x001" in A.index:
        v = A.loc["B_bound12_valid_x001"]
        b12v = bounds.fixed_time_super_twisting_bound(21.01, 8.0, 10.0, 1.5, L_B)
        un0, eta_s = v["u_n_at_T_sigma"], 6.0
        out.append(check(claims["F11"], f"phi1 = 21.01, eta = 10 ((12) = {b12v.value:.3f} s): the observer converges (|sigma| < 1e-3) at "
                         f"{v['T_sigma_1e-3']:.3f} s, where s = u_n = {un0:.3f} (not 0): a further reaching phase of up to |u_n|/eta_s = "
                         f"{abs(un0) / eta_s:.3f} s follows; measured last exit of |u_n| > 0.1 at {_fmt(v['T_u_n_0.1'])}",
                         None, verdict="finding" if abs(un0) > 1e-2 else "fail",
                         note="|s| itself stays above 1e-2 in this case (T(|s|<1e-2) = " + _fmt(v["T_s_1e-2"]) + "): s = u_n + (D - D_hat) "
                         "carries the step-size-limited observer residual of the large phi1"))

    if "B_bound12_valid_x001" in A.index:
        b12v = bounds.fixed_time_super_twisting_bound(21.01, 8.0, 10.0, 1.5, L_B)
        ts = A.loc["B_bound12_valid_x001", "T_sigma_1e-3"]
        out.append(check(claims["C10"], f"(12) = {b12v.value:.3f} s; T(|sigma|<1e-3) = {ts:.3f} s; D_hat within 1% at "
                         f"{A.loc['B_bound12_valid_x001', 'T_obs_1pct']:.3f} s", bool(b12v.applicable and ts <= b12v.value)))
    if "B_ref_differentiator_x001" in A.index:
        rd = A.loc["B_ref_differentiator_x001"]
        out.append(check(claims["F12"], f"T(|e1|<1e-2) = {_fmt(rd['T_e1_1e-2'])}, T(|e1|<1e-3) = {_fmt(rd['T_e1_1e-3'])}, max|e1| over 15-20 s = "
                         f"{rd['max_e1_15_20']:.2g} m (analytic derivatives: {T[0]:.2f} s, {T3[0]:.2f} s, {A.loc['B_x001', 'max_e1_15_20']:.1g} m)",
                         None, verdict="finding"))
    if "B_differentiator_x001" in A.index:
        dd = A.loc["B_differentiator_x001"]
        out.append(check(claims["F8"], f"T(|e1|<1e-2) = {_fmt(dd['T_e1_1e-2'])}, T(|e1|<1e-3) = {_fmt(dd['T_e1_1e-3'])}, max|e1| over "
                         f"15-20 s = {dd['max_e1_15_20']:.2g} m, HF ratio {dd['hf_ratio_v']:.2g} (oracle: {T[0]:.2f} s, "
                         f"{A.loc['B_x001', 'max_e1_15_20']:.1g} m, {hf[0]:.1g})", None, verdict="finding"))

    # dead-zone claims: the paper's printed model (41) for C6/C7, the derived sign reported alongside
    def pair(col, prefix):
        return [Bt.loc[f"{prefix}_{x}", col] for x in ("x001", "x111")]

    printed = all(f"proposed_printed_sign_{x}" in Bt.index for x in ("x001", "x111"))
    mx = pair("max_e1_15_20", "proposed")
    if printed:
        mxp = pair("max_e1_15_20", "proposed_printed_sign")
        out.append(check(claims["C6"], f"max|e1| over 15-20 s, d = +h d0: {mxp[0]:.2e}, {mxp[1]:.2e} m (d = -h d0: {mx[0]:.2e}, {mx[1]:.2e} m)",
                         bool(max(mxp) < 1e-2)))
        dl = [Bt.loc[f"proposed_{x}", "max_abs_delta_15_20"] for x in ("x001", "x111")]
        out.append(check(claims["F7"], f"d = -h d0: max|e1| over 15-20 s = {mx[0]:.3g}, {mx[1]:.3g} m, max|delta_s| = {dl[0]:.2f} rad; "
                         f"d = +h d0: {mxp[0]:.3g}, {mxp[1]:.3g} m", None, verdict="finding"))
    else:
        out.append(check(claims["C6"], f"max|e1| over 15-20 s, d = -h d0: {mx[0]:.2e}, {mx[1]:.2e} m (printed-sign cases not run)", None,
                         verdict="not_reproducible"))
    tp, to, rs = pair("T_e1_1e-2", "proposed"), pair("T_obs_1pct", "proposed"), pair("resid_15_20", "proposed")
    urd = ""
    if all(f"compared_{x}" in Bt.index for x in ("x001", "x111")):
        tc, rsc = pair("T_e1_1e-2", "compared"), pair("resid_15_20", "compared")
        urd = f"; URED {rsc[0]:.3g}, {rsc[1]:.3g}"
        txt = f"d = -h d0: proposed {_fmt(tp[0])}, {_fmt(tp[1])}; compared {_fmt(tc[0])}, {_fmt(tc[1])}"
        if printed and all(f"compared_printed_sign_{x}" in Bt.index for x in ("x001", "x111")):
            tpp, tcp = pair("T_e1_1e-2", "proposed_printed_sign"), pair("T_e1_1e-2", "compared_printed_sign")
            out.append(check(claims["C7"], f"T(|e1|<1e-2), d = +h d0: proposed {_fmt(tpp[0])}, {_fmt(tpp[1])}; compared {_fmt(tcp[0])}, "
                             f"{_fmt(tcp[1])}. " + txt, bool(tpp[0] < tcp[0] and tpp[1] < tcp[1])))
    out.append(check(claims["C8"], f"last exit from 1% of max|D| = {0.01 * Bt.loc['proposed_x001', 'max_D']:.3g}: {_fmt(to[0])}, "
                     f"{_fmt(to[1])}; max|D - D_hat| over 15-20 s: FTSMDO {rs[0]:.3g}, {rs[1]:.3g}" + urd, bool(max(to) <= 2.0)))
    hfb = [Bt.loc[c, "hf_ratio_v"] for c in ("proposed_x001", "proposed_x111")]
    out.append(check(claims["C9"], f"HF RMS / RMS(v) = {hfb[0]:.2e}, {hfb[1]:.2e}", bool(max(hfb) < 0.01)))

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
    return PaperReport(paper_id=PAPER_ID, title=scen_a.title, citation=scen_a.citation, claims=out, metrics=table,
                       figures=figs, results=files_a + files_b, notes=notes)
