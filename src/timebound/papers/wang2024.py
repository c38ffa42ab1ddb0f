"""Reproduction of Wang et al. (2024), *Fixed-Time Sliding Mode Control for Robotic
Manipulators Based on Disturbance Observer* (Wiley/Hindawi, doi:10.1155/2024/1263459).

The paper's equations are lost; docs/papers/wang2024.md reconstructs them (every form RECONSTRUCTED):
integral fixed-time surface (11)/(26) and reaching law (13)/(28)
(:class:`~timebound.controllers.ftsm.IntegralFTSM`), the auxiliary-variable FTDO (21)–(22)
(:class:`~timebound.observers.ftdo.FTDO`), the vertical two-link arm with the tip force
``f(t)`` mapped by ``J^T`` plus the joint torque ``tau_e(t)``
(:class:`~timebound.disturbances.TipForceDisturbance`), and a **placeholder** for
the comparison FTSM of ref. [30] (:class:`~timebound.controllers.ftsm.ReferenceFTSM30`).

Scenarios: ``wang2024/tracking`` (Figs. 2–7, claims C1–C10), ``wang2024/ref30_placeholder``
and ``wang2024/reaching`` (Theorem 1, ``varpi = 0``). Runs:

* full: the three ICs of Fig. 7 with both controllers, 40 s at the spec's ``dt = 1e-4``
  (C2, C3, C9; one compiled program per controller, the initial state being a run-time
  input), IC 1 being the main run (Figs. 2–6, C1, C4–C8), and the reaching sweep (C10);
* ``fast=True``: every tracking run at ``dt = 1e-3`` over 10 s (windows [5, 10] s).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import scipy.integrate

from .. import metrics
from ..report import MetricTable, PaperOutput, save_figure
from ..scenarios import load_scenario
from ..sim import Result, simulate, simulate_batch, stack_systems
from .registry import Paper

PAPER_ID = "wang2024"
IC_CASES = ("ic1", "ic2", "ic3")
T_SS = 5.0  #: start of the steady-state window (reconstruction §11)
S_BAND = 1e-6  # |S_i| threshold of the reaching-time check (docs/papers/wang2024.md §11, C10)


# --- measurements ----------------------------------------------------------------------------
def lumped_disturbance(system, res: Result) -> np.ndarray:
    """``varpi = M^{-1}(q) w`` along a run, from the recorded ``q`` and disturbance torque ``d``
    (eq. (6); the plant's own mass matrix, independent of the observer)."""
    M = jax.vmap(system.plant.mass_matrix)(jnp.asarray(res["q"]))
    return np.asarray(jnp.linalg.solve(M, jnp.asarray(res["d"])[..., None])[..., 0])


def max_rate(t, u, t_start: float) -> np.ndarray:
    """``max |du/dt|`` on ``t > t_start`` by finite differences of the logged samples."""
    m = t > t_start
    return np.max(np.abs(np.diff(u[m], axis=0) / np.diff(t[m])[:, None]), axis=0)


def high_frequency_fraction(t, u, f_cut: float, t_start: float) -> np.ndarray:
    """Fraction of the (mean-removed) energy of ``u`` above ``f_cut`` Hz on ``t > t_start``."""
    m = t > t_start
    x = u[m] - u[m].mean(axis=0)
    dt = float(np.median(np.diff(t[m])))
    P = np.abs(np.fft.rfft(x, axis=0)) ** 2
    f = np.fft.rfftfreq(x.shape[0], dt)
    total = P.sum(axis=0)
    return np.where(total > 0, P[f > f_cut].sum(axis=0) / np.where(total > 0, total, 1.0), 0.0)


def total_variation(t, x, t_start: float) -> np.ndarray:
    m = t >= t_start
    return np.sum(np.abs(np.diff(x[m], axis=0)), axis=0)


def reaching_time_quadrature(ctrl, s0: float, band: float = S_BAND, *, joint: int = 0) -> float:
    """``int_band^|s0| ds / R(s)``: the exact reaching time of ``S' = -R(S)`` (varpi = 0) for
    one joint, by quadrature in ``log s`` (independent of the simulator)."""
    k = lambda a: float(np.broadcast_to(np.asarray(a), (ctrl.model.n_joints,))[joint])  # noqa: E731
    k1, k2, k3, k4 = k(ctrl.k1), k(ctrl.k2), k(ctrl.k3), k(ctrl.k4)
    ph, pl, l3 = float(ctrl.p_high), float(ctrl.p_low), float(ctrl.lambda3)

    def integrand(u):
        s = math.exp(u)
        return s / (k1 * s**ph + k2 * s**pl + k3 * s + k4 * math.tanh(l3 * s))

    if abs(s0) <= band:
        return 0.0
    val, _ = scipy.integrate.quad(integrand, math.log(band), math.log(abs(s0)), epsabs=1e-12, epsrel=1e-10, limit=200)
    return val


def sliding_phase_time(ctrl, e0: float, v0: float, band: float = 1e-2, *, joint: int = 0, t_max: float = 12.0,
                       n_eval: int = 24001) -> float:
    """Time for the sliding dynamics of surface (11)/(26), ``e'' = -Psi(e, e')`` (``S = 0``,
    ``varpi = 0``; docs/papers/wang2024.md §6.1), to enter ``max(|e|, |e'|^(1/w2)) <= band`` for good, with
    ``w2 = (1 + r_low)/2`` the homogeneity weight of ``e'`` (``|e'|^(9/8)`` for ``r_low = 7/9``).

    Integrated by scipy's LSODA (rtol 1e-9; independent of the simulator) on ``[0, t_max]``;
    the last exit is read on ``n_eval`` points of the dense output.
    """
    k = lambda a: float(np.broadcast_to(np.asarray(a), (ctrl.model.n_joints,))[joint])  # noqa: E731
    a1, a2, b1, b2 = k(ctrl.alpha1), k(ctrl.alpha2), k(ctrl.beta1), k(ctrl.beta2)
    r, R = float(ctrl.r_low), float(ctrl.r_high)
    rho1, rho2 = 2 * r / (1 + r), 2 * R / (1 + R)
    w2 = (1 + r) / 2

    def sgn(x, a):
        return math.copysign(abs(x) ** a, x)

    def rhs(t, z):
        e, v = z
        return [v, -(a1 * sgn(e, r) + a2 * sgn(v, rho1) + b1 * sgn(e, R) + b2 * sgn(v, rho2))]

    sol = scipy.integrate.solve_ivp(rhs, (0.0, t_max), [e0, v0], method="LSODA", rtol=1e-9, atol=1e-12, dense_output=True)
    ts = np.linspace(0.0, t_max, n_eval)
    Z = sol.sol(ts)
    out = np.maximum(np.abs(Z[0]), np.abs(Z[1]) ** (1 / w2)) > band
    if not out.any():
        return 0.0
    last = int(np.nonzero(out)[0][-1])
    return float("inf") if last == n_eval - 1 else float(ts[last + 1])


def sliding_phase_sweep(ctrl, radii, n_dir: int = 24, band: float = 1e-2) -> dict[float, float]:
    """Worst :func:`sliding_phase_time` over ``n_dir`` directions ``(r cos th, r sin th)`` per radius."""
    th = np.linspace(0.0, 2 * np.pi, n_dir, endpoint=False)
    return {float(r): max(sliding_phase_time(ctrl, r * math.cos(a), r * math.sin(a), band) for a in th) for r in radii}


def _run_metrics(label: str, controller: str, dt: float, res: Result, varpi: np.ndarray | None, t_ss: float) -> dict:
    t, e = res.time, res["e"]
    so = res.settling_online  # (bands, joints), tick resolution
    row = {"run": label, "controller": controller, "dt": dt, "status": res.status}
    for b, band in enumerate((1e-2, 1e-3, 2e-4)):
        row[f"t_c({band:g})"] = float(np.max(so[b]))
    mx, rm = metrics.max_abs(t, e, t_ss), metrics.rms(t, e, t_ss)
    for j in range(2):
        row[f"max|e1_{j + 1}| [{t_ss:g},end]"] = float(mx[j])
        row[f"rms e1_{j + 1} [{t_ss:g},end]"] = float(rm[j])
    for j in range(2):
        row[f"max|tau_{j + 1}|"] = float(res.u_peak[j])
    rate = max_rate(t, res["u"], 2.0)
    hf = high_frequency_fraction(t, res["u"], 50.0, 2.0)
    tv = total_variation(t, res["S"], 2.0)
    for j in range(2):
        row[f"max|tau'_{j + 1}| t>2"] = float(rate[j])
        row[f"HF>50Hz_{j + 1}"] = float(hf[j])
        row[f"TV(S_{j + 1}) [2,end]"] = float(tv[j])
    if varpi is not None and "varpi_hat" in res.signals:
        err = metrics.max_abs(t, res["varpi_hat"] - varpi, 2.0)
        peak = metrics.max_abs(t, varpi, 2.0)
        for j in range(2):
            row[f"FTDO err_{j + 1} t>2"] = float(err[j])
            row[f"FTDO rel err_{j + 1}"] = float(err[j] / peak[j])
    return row


def _with_cfg(scen_case, **changes):
    system, x0, cfg = scen_case.build()
    return system, x0, dataclasses.replace(cfg, **changes)


def _envelope(t, y, n_max: int = 2000):
    """Min/max envelope of ``y`` over ``n_max`` time buckets, for plotting only (keeps a
    chattering band visible while drawing at most ``2 n_max`` points)."""
    t, y = np.asarray(t), np.asarray(y)
    if t.size <= 2 * n_max:
        return t, y
    k = t.size // n_max
    m = (t.size // k) * k
    tb = t[:m].reshape(-1, k)
    yb = y[:m].reshape(-1, k)
    i_lo, i_hi = np.argmin(yb, axis=1), np.argmax(yb, axis=1)
    rows = np.arange(yb.shape[0])
    first = np.minimum(i_lo, i_hi)
    second = np.maximum(i_lo, i_hi)
    tt = np.stack([tb[rows, first], tb[rows, second]], axis=1).ravel()
    yy = np.stack([yb[rows, first], yb[rows, second]], axis=1).ravel()
    return tt, yy


# --- figures ---------------------------------------------------------------------------------
def _figures(out_dir: Path, prop: Result, ref30: Result, varpi: np.ndarray, ics: dict, reach: dict, T1: float) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    figs = []
    t = prop.time
    lab = ("proposed (integral FTSM + FTDO)", "[30] placeholder (RECONSTRUCTED)")

    def save_two_panels(fig, ax, title: str, name: str) -> list[Path]:
        """A figure of one panel per joint over time: legend and title on the top one, saved."""
        ax[0].legend(fontsize="small")
        ax[0].set_title(title)
        ax[1].set_xlabel("time [s]")
        fig.tight_layout()
        return save_figure(fig, out_dir / name)

    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(7, 4.6))
    for j in range(2):
        ax[j].plot(*_envelope(t, prop["ref"][:, j]), "k--", lw=1.2, label="desired $x_{d%d}$" % (j + 1))
        ax[j].plot(*_envelope(t, prop["q"][:, j]), lw=1.0, label=lab[0])
        ax[j].plot(*_envelope(ref30.time, ref30["q"][:, j]), lw=0.8, alpha=0.8, label=lab[1])
        ax[j].set_ylabel(f"$q_{j + 1}$ [rad]")
        ax[j].grid(alpha=0.3)
    figs += save_two_panels(fig, ax, "Fig. 2: trajectory tracking", "fig2_tracking")

    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(7, 4.6))
    for j in range(2):
        ax[j].plot(*_envelope(t, varpi[:, j]), "k", lw=1.2, label=r"$\varpi_%d$" % (j + 1))
        ax[j].plot(*_envelope(t, prop["varpi_hat"][:, j]), "r--", lw=1.0, label=r"$\hat\varpi_%d$ (FTDO)" % (j + 1))
        ax[j].set_ylabel(r"[rad/s$^2$]")
        ax[j].grid(alpha=0.3)
        ax[j].legend(fontsize="small", loc="upper right")
    ax[0].set_title("Fig. 3: lumped disturbance and FTDO estimate")
    ax[1].set_xlabel("time [s]")
    fig.tight_layout()
    figs += save_figure(fig, out_dir / "fig3_disturbance")

    fig, ax = plt.subplots(2, 2, figsize=(10, 4.8))
    for j in range(2):
        for col, (tmax, scale) in enumerate(((3.0, "linear"), (t[-1], "log"))):
            a = ax[j, col]
            for r, name in ((prop, lab[0]), (ref30, lab[1])):
                y = r["e"][:, j]
                if scale == "log":
                    a.semilogy(*_envelope(r.time, np.maximum(np.abs(y), 1e-12)), lw=0.8, label=name)
                else:
                    m = r.time <= tmax
                    a.plot(*_envelope(r.time[m], y[m]), lw=1.0, label=name)
            a.set_ylabel(f"$e_{{1,{j + 1}}}$ [rad]" if scale == "linear" else f"$|e_{{1,{j + 1}}}|$ [rad]")
            a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize="x-small")
    ax[0, 0].set_title("Fig. 4: tracking errors (first 3 s)")
    ax[0, 1].set_title("Fig. 4: |tracking errors| (log)")
    for a in ax[1]:
        a.set_xlabel("time [s]")
    fig.tight_layout()
    figs += save_figure(fig, out_dir / "fig4_errors")

    def proposed_over_reference(signal: str, ylabel: str, title: str, name: str) -> list[Path]:
        """Figs. 5 and 6: ``signal`` of [30] with the proposed law's drawn over it, one panel
        per joint (``ylabel`` with ``{j}`` for the joint number)."""
        fig, ax = plt.subplots(2, 1, sharex=True, figsize=(7, 4.6))
        for j in range(2):
            ax[j].plot(*_envelope(ref30.time, ref30[signal][:, j]), lw=0.5, alpha=0.7, label=lab[1])
            ax[j].plot(*_envelope(t, prop[signal][:, j]), lw=1.0, label=lab[0])
            ax[j].set_ylabel(ylabel.format(j=j + 1))
            ax[j].grid(alpha=0.3)
        return save_two_panels(fig, ax, title, name)

    figs += proposed_over_reference("u", r"$\tau_{j}$ [N m]", "Fig. 5: control torques", "fig5_torques")
    figs += proposed_over_reference("S", "$S_{j}$", "Fig. 6: sliding variables", "fig6_surface")

    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(7, 4.6))
    for name, r in ics.items():
        m = r.time <= 4.0
        for j in range(2):
            ax[j].plot(*_envelope(r.time[m], r["e"][m, j]), lw=1.0, label=name)
    for j in range(2):
        ax[j].set_ylabel(f"$e_{{1,{j + 1}}}$ [rad]")
        ax[j].grid(alpha=0.3)
    figs += save_two_panels(fig, ax, "Fig. 7: proposed law from the three initial states", "fig7_initial_states")

    fig, ax = plt.subplots(1, 1, figsize=(7, 3.4))
    for name, r in reach.items():
        ax.semilogy(*_envelope(r.time, np.maximum(np.max(np.abs(r["S"]), axis=1), 1e-14)), lw=1.0, label=name)
    ax.axvline(T1, color="k", ls="--", label=f"T1 bound {T1:.3f} s")
    ax.axhline(S_BAND, color="gray", ls=":", label=f"band |S| = {S_BAND:g}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"$\max_i |S_i|$")
    ax.set_title(r"Theorem 1: reaching phase, $\varpi = 0$")
    ax.legend(fontsize="x-small", ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    figs += save_figure(fig, out_dir / "fig_theorem1_reaching")
    return figs


# --- the claim metrics --------------------------------------------------------------------------
def claim_values(rows: list[dict], sweep_dt: float, reach_df: pd.DataFrame, sweep: dict, *, T1, T1_least, T_o, T_o_least) -> MetricTable:
    """The metrics that claims C1-C10 (reconstruction §11) read, from the metrics rows (main runs
    first: proposed, then the [30] placeholder), the Fig. 7 runs, the reaching runs, the bounds
    and the sliding-phase sweep."""
    values = MetricTable()
    t_ss = T_SS
    ss = f"[{t_ss:g},end]"
    for run, row in (("proposed", rows[0]), ("ref30", rows[1])):
        e_ss = [row[f"max|e1_{j}| {ss}"] for j in (1, 2)]
        values.add(run, "max_e1_steady", e_ss)
        values.add(run, "max_e1_steady_max", max(e_ss))
        values.add(run, "rms_e1_steady", [row[f"rms e1_{j} {ss}"] for j in (1, 2)])
        values.add(run, "max_torque_rate_after2", [row[f"max|tau'_{j}| t>2"] for j in (1, 2)])
        values.add(run, "hf_energy_above50Hz", [row[f"HF>50Hz_{j}"] for j in (1, 2)])
        values.add(run, "tv_S_after2", [row[f"TV(S_{j}) [2,end]"] for j in (1, 2)])
        for band in ("0.01", "0.001", "0.0002"):
            values.add(run, f"t_c_{band}", row[f"t_c({band})"])
    values.add("proposed", "ftdo_rel_err", [rows[0][f"FTDO rel err_{j}"] for j in (1, 2)])
    values.add("proposed", "ftdo_abs_err_after2", [rows[0][f"FTDO err_{j} t>2"] for j in (1, 2)])
    tc2, tc30 = rows[0]["t_c(0.01)"], rows[1]["t_c(0.01)"]
    values.add("proposed", "t_c_0.01_reduction_vs_ref30", 1 - tc2 / tc30)
    values.add("proposed", "t_c_0.01_increase_of_ref30", (tc30 - tc2) / tc2)
    for run, name in (("fig7.proposed", "proposed"), ("fig7.ref30", "ref30 placeholder")):
        tcs = [next(r for r in rows if r["run"] == f"{c} (dt={sweep_dt:g})" and r["controller"] == name)["t_c(0.01)"] for c in IC_CASES]
        values.add(run, "t_c_0.01", tcs)
        values.add(run, "t_c_0.01_spread", max(tcs) - min(tcs))
    values.add("reaching", "t_reach_sim", reach_df["t_reach_sim"].to_numpy())
    values.add("reaching", "t_reach_quadrature", reach_df["t_reach_quadrature"].to_numpy())
    values.add("reaching", "T1", T1.value)
    values.add("reaching", "T1_least", T1_least.value)
    values.add("reaching", "T1_applicable", float(T1.applicable))
    values.add("reaching", "T_o", T_o.value)
    values.add("reaching", "T_o_least", T_o_least.value)
    values.add("sliding", "initial_error_norm", list(sweep))
    values.add("sliding", "t_slide_0.01", list(sweep.values()))
    return values


# --- the reproduction --------------------------------------------------------------------------
def reproduce(out_dir: Path, *, fast: bool = False) -> PaperOutput:
    out_dir = Path(out_dir)
    scen = load_scenario(f"{PAPER_ID}/tracking")
    scen30 = load_scenario(f"{PAPER_ID}/ref30_placeholder")
    scen_r = load_scenario(f"{PAPER_ID}/reaching")
    t_end = 10.0 if fast else scen.simulation.t1
    t_ss = T_SS
    rows, files = [], []

    # the three initial states of Fig. 7, both controllers, at the spec's dt = 1e-4 over 40 s
    # (docs/papers/wang2024.md §9; fast: dt = 1e-3 over 10 s). The initial state is a run-time
    # input, so each controller's three runs share one compiled program; IC 1 is the main run.
    sweep_dt, sweep_every = (1e-3, 1) if fast else (scen.simulation.dt, scen.simulation.save_every)
    ics, ics30 = {}, {}
    for store, sc, tag in ((ics, scen, "proposed"), (ics30, scen30, "ref30")):
        for c in IC_CASES:
            system, x0, cfg = sc.case(c).build()
            cfg = dataclasses.replace(cfg, dt=sweep_dt, t1=t_end, save_every=sweep_every)
            store[c] = simulate(system, x0, cfg, name=f"{tag}_{c}")
    sys_prop = scen.case("ic1").build()[0]
    prop, ref30, main_dt = ics["ic1"], ics30["ic1"], sweep_dt
    varpi = lumped_disturbance(sys_prop, prop)
    varpi30 = lumped_disturbance(sys_prop, ref30)
    prop.signals["varpi"], prop.units["varpi"] = varpi, "rad/s^2"
    ref30.signals["varpi"], ref30.units["varpi"] = varpi30, "rad/s^2"
    prop.units["varpi_hat"] = ref30.units["varpi_hat"] = "rad/s^2"
    files.append(prop.save(out_dir / "proposed_ic1.nc"))
    files.append(ref30.save(out_dir / "ref30_placeholder_ic1.nc"))
    rows.append(_run_metrics("ic1 (main)", "proposed", main_dt, prop, varpi, t_ss))
    rows.append(_run_metrics("ic1 (main)", "ref30 placeholder", main_dt, ref30, varpi30, t_ss))
    for c in IC_CASES:
        for store, name in ((ics, "proposed"), (ics30, "ref30 placeholder")):
            r = store[c]
            rows.append(_run_metrics(f"{c} (dt={sweep_dt:g})", name, sweep_dt, r, None, t_ss))
            if c != "ic1":  # IC 1 is the main run, saved above
                files.append(r.save(out_dir / f"{'proposed' if name == 'proposed' else 'ref30_placeholder'}_{c}_fig7.nc"))

    # Theorem 1: reaching from prescribed S(0), varpi = 0 (one batch over all cases)
    built_r = [scen_r.case(c).build() for c in scen_r.case_names()]
    cfg_r = built_r[0][2]
    batch_r = simulate_batch(stack_systems([b[0] for b in built_r]), np.stack([b[1] for b in built_r]), cfg_r,
                             vary_system=True, name="reaching")
    reach, reach_rows = {}, []
    for i, c in enumerate(scen_r.case_names()):
        r = batch_r[i]
        reach[c] = r
        ctrl = built_r[i][0].controller
        t_sim = metrics.settling_time(r.time, r["S"], S_BAND)
        s0 = np.asarray(ctrl.initial_surface)
        t_quad = [reaching_time_quadrature(ctrl, float(s0[j]), joint=j) for j in range(2)]
        reach_rows.append({"case": c, "S0": float(abs(s0[0])), "t_reach_sim": float(np.max(t_sim)), "t_reach_quadrature": float(max(t_quad))})
    reach_df = pd.DataFrame(reach_rows)
    ctrl28 = built_r[0][0].controller
    T1 = ctrl28.reaching_time_bound()
    T1_least = ctrl28.reaching_time_bound(least=True)
    obs = sys_prop.observer
    varpi_bar = np.max(np.abs(varpi), axis=0)
    To_formula = obs.settling_time_bound()
    To_least = obs.settling_time_bound(least=True)
    gain = obs.check_gain_condition(varpi_bar)
    for rr in reach_rows:
        rows.append({"run": f"reaching {rr['case']}", "controller": "proposed", "dt": cfg_r.dt, "status": reach[rr["case"]].status,
                     "t_reach(|S|<1e-6)": rr["t_reach_sim"], "t_reach quadrature": rr["t_reach_quadrature"]})
    # sliding phase of Theorem 1 (docs/papers/wang2024.md §6.1, C10): the time to 1e-2 saturates as |e(0)| grows
    radii = (0.14, 1e2, 1e6) if fast else (0.14, 1.0, 10.0, 1e2, 1e4, 1e6)
    n_dir = 6 if fast else 24
    sweep = sliding_phase_sweep(sys_prop.controller, radii, n_dir)
    for r0, ts_ in sweep.items():
        rows.append({"run": f"sliding phase |e(0)|={r0:g}", "controller": "proposed", "dt": float("nan"), "status": "ok",
                     "t_slide(1e-2)": ts_})
    table = pd.DataFrame(rows)

    values = claim_values(rows, sweep_dt, reach_df, sweep, T1=T1, T1_least=T1_least, T_o=To_formula, T_o_least=To_least)
    figures = _figures(out_dir, prop, ref30, varpi, ics, reach, T1.value)
    notes = [f"flag: {f.item} [{f.tag}] {'' if f.value is None else f'= {f.value} '}{f.note}" for f in scen.flags]
    notes += [f"flag (ref30_placeholder): {f.item} [{f.tag}] {f.note}" for f in scen30.flags[:2]]
    notes += [
        f"main runs and the Fig. 7 runs: RK4, continuous mode, dt = {main_dt:g} s, {t_end:g} s; the main run is IC 1 of Fig. 7 "
        "(proposed_ic1.nc, ref30_placeholder_ic1.nc)",
        f"lumped disturbance along the run: max|varpi| = {varpi_bar[0]:.3g} / {varpi_bar[1]:.3g} rad/s^2 (joint 1 / 2); "
        f"FTDO gain condition mu4 >= varpi_bar: {gain.reason}",
        f"FTDO practical bound (tanh): kappa_min = {float(np.min(obs.min_injection_slope())):.4g} 1/s",
        "C3 and C5 compare against a RECONSTRUCTED placeholder of ref. [30]; they are reported, not claimed",
        "max|e1| and rms e1 over [t_ss, end] are grid-sampled (the saved grid of each run, not every tick); settling times and "
        "max|tau| are every tick",
    ]
    if fast:
        notes.append("fast mode: every tracking run at dt = 1e-3 over 10 s; steady-state windows are [5, 10] s")
    return PaperOutput(values=values, metrics=table, figures=figures, results=files, notes=notes)


PAPER = Paper(PAPER_ID, reproduce)
