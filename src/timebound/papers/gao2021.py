"""Reproduction of gao2021: H. Gao et al., *Fixed-time extended-state disturbance observer
(FxTESDO) based fixed-time inverse-dynamics tracking control (FxTIDTC) of a two-link
manipulator*, Trans. Inst. Meas. Control (2021), doi 10.1177/0142331220983637 (docs/papers/gao2021.md).

The paper's text lost every equation and every number of Section 5 except Table 1, so the plant,
reference, disturbance and gains are the GUESSES of docs/papers/gao2021.md §6 (flagged in the scenario
files) and Table 1 can only be compared through relations (Case 2 / Case 1, joint order).

Scenario files ``gao2021/s1_no_disturbance`` (Figs. 4-5, Table 1 Case 1),
``s2_disturbance_no_observer`` (Figs. 6-7), ``s3_large_gains`` (Figs. 8-9) and
``s4_fxtesdo`` (Figs. 10-13, Table 1 Case 2; plus a sampled-data variant and the linear-ESO
baseline). Claims A1-A11 of docs/papers/gao2021.md §10.

The scenario files use the built-in blocks observers ``fxtesdo`` (eq. (6)) and
``linear_eso`` (Han), controller ``fxtidtc`` (eq. (19)) of :mod:`timebound.scenarios.builtin`.

Numerics: continuous mode (every block at every RK4 stage), ``dt = 2e-4`` s, 10 s, saved
every 1 ms; ``fast=True`` uses ``dt = 2e-3`` s and fewer points in the fixed-time studies.
All continuous runs with the S4 loop structure (the paper's four runs, the observer's
fixed-time spread and its disturbance-amplitude scan) are simulated as one vmapped batch:
runs without an observer carry the S4 observer as a *passive monitor* (the controller's
compensation is off, so the loop is unchanged; checked in the tests), and runs without a
disturbance carry a zero one.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from .. import metrics
from ..bounds import bi_limit_chain_bound
from ..controllers.inverse_dynamics import FxTIDTC
from ..observers.eso import eso_error_matrix
from ..observers.fxtesdo import FxTESDO
from ..plants import AbstractManipulator
from ..report import MetricTable, PaperOutput, save_figure
from ..scenarios import Scenario, load_scenario, parse_scenario
from ..signals import SinusoidalDisturbance
from ..sim import ClosedLoop, Result, RunItem, SimConfig, simulate_many
from .registry import Paper

__all__ = [
    "FILES",
    "RUNS",
    "TABLE1",
    "run_scenario",
    "table1_metrics",
    "observer_error_settling",
    "controller_error_settling",
    "reproduce",
]

PAPER_ID = "gao2021"
FILES = ("s1_no_disturbance", "s2_disturbance_no_observer", "s3_large_gains", "s4_fxtesdo")
#: (key, file, case) of every scenario run; ``case=None`` for files without cases
RUNS: tuple[tuple[str, str, str | None], ...] = (
    ("S1", "s1_no_disturbance", None),
    ("S2", "s2_disturbance_no_observer", None),
    ("S3", "s3_large_gains", "large"),
    ("S3_80_20", "s3_large_gains", "large_80_20"),
    ("S4", "s4_fxtesdo", "fxtesdo"),
    ("S4_sampled", "s4_fxtesdo", "sampled"),
    ("S4_linear_eso", "s4_fxtesdo", "linear_eso"),
)
FAST_RUNS = ("S1", "S2", "S3", "S4")
FAST_DT = 2e-3
BAND = 0.01  # settling band of Table 1 [GUESS, docs/papers/gao2021.md §7]

#: Table 1 of the paper [TEXT values; column mapping RECONSTRUCTED, docs/papers/gao2021.md §7]
TABLE1: dict[str, dict[str, float]] = {
    "Case 1": {"e_bar_1": 0.024, "e_bar_2": 0.087, "ts_1": 0.100, "ts_2": 0.300, "J_1": 0.835, "J_2": 1.736},
    "Case 2": {"e_bar_1": 0.026, "e_bar_2": 0.095, "ts_1": 0.100, "ts_2": 0.300, "J_1": 0.875, "J_2": 1.728},
}
TABLE1_COLS = ("e_bar_1", "e_bar_2", "ts_1", "ts_2", "J_1", "J_2")
#: docs/papers/gao2021.md R4: observer fixed-time study, error system (8) along q_d(t) (reference values)
A1_SPREAD = (1e-2, 1e-1, 1.0, 1e1, 1e2, 1e3, 1e4, 1e6, 1e8, 1e10)
A1_SPREAD_FAST = (1e-2, 1.0, 1e2, 1e4, 1e6, 1e8)
A1B_SPREAD = (1e-2, 1e-1, 1.0, 1e1, 1e2, 1e3)
A1B_SPREAD_FAST = (1e-2, 1.0, 1e2, 1e3)
A2_SCALES = (0.5, 1.0, 2.0)
A3_SPREAD = (1.0, 10.0, 100.0, 1000.0, 1e4, 1e6, 1e8)



# ----------------------------------------------------------------------------- running
def run_scenario(key: str, *, fast: bool = False) -> Scenario:
    """The scenario of run ``key`` of :data:`RUNS`; ``fast``: ``dt = 2e-3`` s, saved every 2 ms."""
    file, case = next((f, c) for k, f, c in RUNS if k == key)
    scen = load_scenario(f"{PAPER_ID}/{file}")
    if case is not None:
        scen = scen.case(case)
    if fast:
        data = scen.model_dump()
        data["simulation"]["dt"] = FAST_DT
        data["simulation"]["save_every"] = 1
        scen = parse_scenario(data, source=f"{PAPER_ID}/{file} ({case}, fast)")
    return scen


@dataclasses.dataclass(frozen=True)
class Run:
    key: str
    result: Result
    system: ClosedLoop
    config: SimConfig


def _with_monitor(system: ClosedLoop, monitor: FxTESDO) -> ClosedLoop:
    """``system`` with the S4 observer as a passive monitor (no compensation) and a zero
    disturbance where it has none, so that it shares S4's structure."""
    ctrl = system.controller
    if system.observer is None:
        if not isinstance(ctrl, FxTIDTC) or ctrl.compensate:
            raise ValueError("a passive monitor needs an FxTIDTC with compensate=False")
        system = dataclasses.replace(system, observer=monitor)
    if system.disturbance is None:
        n = system.plant.n_inputs
        system = dataclasses.replace(system, disturbance=SinusoidalDisturbance(np.zeros(n), 1.0, np.zeros(n), np.zeros(n)))
    return system


def _simulate_groups(items: list[RunItem]) -> dict[str, Run]:
    by_key = {it.key: it for it in items}
    out: dict[str, Run] = {}
    for key, res in simulate_many(items).items():  # batch by batch, as computed
        res.attrs.update({"paper": PAPER_ID, "run": key})
        out[key] = Run(key, res, by_key[key].system, by_key[key].config)
    return out


def simulate_runs(*, fast: bool = False, keys=None, a1b=None, a2=None) -> dict[str, Run]:
    """Simulate the scenario runs ``keys`` plus the closed-loop observer studies:
    ``A1b@s`` (S4 with a constant ``d = (1, 2)`` N m and ``x3_hat(0) = d + s (1, -0.5)``,
    docs/papers/gao2021.md A1(b)) for ``s`` in ``a1b``
    and ``A2@k`` (S4 with the disturbance scaled by ``k``, A2) for ``k`` in ``a2``."""
    keys = (FAST_RUNS if fast else tuple(k for k, _, _ in RUNS)) if keys is None else tuple(keys)
    a1b = (A1B_SPREAD_FAST if fast else A1B_SPREAD) if a1b is None else tuple(a1b)
    a2 = A2_SCALES if a2 is None else tuple(a2)
    s4_system, x0_s4, cfg_s4 = run_scenario("S4", fast=fast).build()
    monitor = s4_system.observer
    items = []
    for key in keys:
        system, x0, cfg = run_scenario(key, fast=fast).build()
        if cfg.mode == "continuous" and isinstance(system.observer, (FxTESDO, type(None))):
            system = _with_monitor(system, monitor)
        items.append(RunItem(key, system, x0, cfg))
    n = s4_system.plant.n_inputs
    direction = np.array([1.0, -0.5])[:n] if n == 2 else np.ones(n)
    d0 = s4_system.disturbance
    d_const = np.array([1.0, 2.0])[:n] if n == 2 else np.ones(n)
    const = eqx.tree_at(lambda w: (w.amplitude, w.offset), d0, (d0.amplitude * 0.0, jnp.asarray(d_const)))
    for s in a1b:
        off = np.zeros((3, n))
        off[2] = d_const + s * direction
        obs = eqx.tree_at(lambda o: o.init_offset, monitor, jnp.asarray(off))
        items.append(RunItem(f"A1b@{s:g}", dataclasses.replace(s4_system, observer=obs, disturbance=const), x0_s4, cfg_s4))
    for k in a2:
        if k == 1.0 and "S4" in keys:
            continue
        dist = eqx.tree_at(lambda w: (w.amplitude, w.offset), d0, (d0.amplitude * k, d0.offset * k))
        items.append(RunItem(f"A2@{k:g}", dataclasses.replace(s4_system, disturbance=dist), x0_s4, cfg_s4))
    return _simulate_groups(items)


# ----------------------------------------------------------------------------- metrics
def table1_metrics(res: Result, band: float = BAND) -> dict[str, float]:
    """Table 1 metrics of docs/papers/gao2021.md §7 on the saved grid: ``e_bar_i = (1/T) int |e1_i|``,
    ``ts_i`` = last exit from ``|e1_i| <= band`` (interpolated), ``J_i = int_0^ts_i tau_i^2``;
    and the alternatives ``J_T = int_0^T ||tau||^2``, ``int |tau_i|``, RMS error, residual."""
    t, e, u = res.time, res["e"], res["u"]
    n = e.shape[1]
    e_bar = metrics.mean_abs(t, e)
    ts = metrics.settling_time(t, e, band)
    row: dict[str, float] = {}
    for j in range(n):
        row[f"e_bar_{j + 1}"] = float(e_bar[j])
    for j in range(n):
        row[f"ts_{j + 1}"] = float(ts[j])
    for j in range(n):
        row[f"J_{j + 1}"] = float(metrics.control_energy(t, u[:, j], 0.0, ts[j])) if np.isfinite(ts[j]) else float("nan")
    resid = metrics.max_abs(t, e, 3.0)
    rms = metrics.rms(t, e)
    absu = metrics.iae(t, u)
    for j in range(n):
        row[f"resid_{j + 1}"] = float(resid[j])
        row[f"rms_{j + 1}"] = float(rms[j])
        row[f"int_abs_tau_{j + 1}"] = float(absu[j])
    row["J_T"] = float(np.sum(metrics.control_energy(t, u)))
    row["peak_tau"] = float(np.max(res.u_peak))
    if "q_hat" in res.signals:
        err = metrics.max_abs(t, res["d_hat"] - res["d"], 1.0)
        late = metrics.max_abs(t, res["d_hat"] - res["d"], 5.0)
        for j in range(n):
            row[f"dhat_err_{j + 1}"] = float(err[j])
        for j in range(n):
            row[f"dhat_err_late_{j + 1}"] = float(late[j])
    return row


def _last_exit(t: np.ndarray, x: np.ndarray, band) -> np.ndarray:
    """Last time each column of ``x`` is outside ``|x| <= band`` (``t[0]`` if never; ``inf`` if at the end)."""
    return np.atleast_1d(metrics.settling_time(t, x, band, interpolate=True))


def _stop_event(level: float):
    """Terminal event ``max|z| = level``: the error has reached ``level`` (far below the band);
    for ``h = 0`` the origin is then reached in finite time and the field is no longer worth
    integrating (the fractional powers make adaptive steps collapse at the origin)."""

    def event(t, z):
        return float(np.max(np.abs(z))) - level

    event.terminal = True
    event.direction = -1
    return event


def observer_error_settling(observer: FxTESDO, model: AbstractManipulator, reference, s_values, *, band: float = 1e-3,
                            direction=(1.0, -0.5), t_end: float = 20.0, rtol: float = 1e-9, atol: float = 1e-12,
                            limit: str = "full", stop: float = 1e-7) -> np.ndarray:
    """docs/papers/gao2021.md A1(a): the error system (8) (``observer.error_field``, ``h = 0``) along
    ``M^{-1}(q_d(t))`` from ``e = (0, 0, s * direction)``; returns, per ``s``, the last time
    with ``||e||_inf > band`` (adaptive Dormand-Prince 8(5,3), scipy ``DOP853``), integrating
    until ``||e||_inf`` first falls to ``stop`` (far below ``band``) or ``t_end``."""
    import scipy.integrate

    n = model.n_joints
    direction = np.asarray(direction, dtype=float)[:n]

    @jax.jit
    def rhs(t, z):
        q = reference(t)
        Minv = jnp.linalg.inv(model.mass_matrix(q))
        return observer.error_field(z.reshape(3, n), Minv, jnp.zeros(n), limit=limit).reshape(-1)

    out = []
    for s in s_values:
        z0 = np.zeros(3 * n)
        z0[2 * n :] = s * direction
        sol = scipy.integrate.solve_ivp(lambda t, z: np.asarray(rhs(t, z)), (0.0, t_end), z0, method="DOP853",
                                        rtol=rtol, atol=atol, events=_stop_event(stop))
        if not sol.success:
            out.append(np.nan)
            continue
        out.append(float(_last_exit(sol.t, np.max(np.abs(sol.y), axis=0), band)[0]))
    return np.asarray(out)


def controller_error_settling(ctrl: FxTIDTC, s_values, *, band: float = 1e-3, t_end: float = 12.0, rtol: float = 1e-10,
                              atol: float = 1e-13, stop: float = 1e-7) -> np.ndarray:
    """docs/papers/gao2021.md A3: the controller error system (20) with ``d_tilde = 0``
    (``ctrl.closed_loop_field``), joint 1 from ``e1(0) = s``, ``e2(0) = 0``; returns, per ``s``,
    the last time with ``max(|e1|, |e2|) > band`` for joint 1 (the error-system state, as in
    docs/papers/gao2021.md §9; scipy ``DOP853``)."""
    import scipy.integrate

    n = ctrl.model.n_joints

    @jax.jit
    def rhs(t, z):
        de1, de2 = ctrl.closed_loop_field(z[:n], z[n:])
        return jnp.concatenate([de1, de2])

    out = []
    for s in s_values:
        z0 = np.zeros(2 * n)
        z0[:n] = s
        sol = scipy.integrate.solve_ivp(lambda t, z: np.asarray(rhs(t, z)), (0.0, t_end), z0, method="DOP853", rtol=rtol, atol=atol,
                                        events=_stop_event(stop))
        out.append(float(_last_exit(sol.t, np.max(np.abs(sol.y[[0, n]]), axis=0), band)[0]) if sol.success else np.nan)
    return np.asarray(out)


def _fmt(v, digits=4, unit="") -> str:
    return "/".join(f"{x:.{digits}g}" for x in np.atleast_1d(v)) + (f" {unit}" if unit else "")


# ----------------------------------------------------------------------------- claims
def claim_values(runs: dict[str, Run], *, fast: bool = False) -> tuple[MetricTable, dict]:
    """The metrics that claims A1-A11 (reconstruction §10) are checked on; also returns the
    Table 1 metrics of every run and the fixed-time studies (for the tables and figures)."""
    table, info = MetricTable(), {}
    m = {k: table1_metrics(r.result) for k, r in runs.items() if not k.startswith(("A1b", "A2"))}
    info["metrics"] = m
    for key, row in m.items():
        table.add(key, "resid", [row["resid_1"], row["resid_2"]])
        table.add(key, "ts", [row["ts_1"], row["ts_2"]])
        for c in TABLE1_COLS:
            table.add(key, c, row[c])
    s4_system = runs["S4"].system
    obs: FxTESDO = s4_system.observer
    ctrl: FxTIDTC = runs["S1"].system.controller
    model = obs.model

    # A1: (a) error system (8) along M^-1(q_d(t)); (b) closed loop
    spread = np.asarray(A1_SPREAD_FAST if fast else A1_SPREAD)
    Ta = observer_error_settling(obs, model, s4_system.reference, tuple(spread), rtol=1e-6 if fast else 1e-9, atol=1e-10 if fast else 1e-12)
    a1b_keys = sorted((k for k in runs if k.startswith("A1b@")), key=lambda k: float(k.split("@")[1]))
    s_b = np.array([float(k.split("@")[1]) for k in a1b_keys])
    Tb = np.asarray([float(np.max(_last_exit(runs[k].result.time, runs[k].result["d_hat"] - runs[k].result["d"], 1e-3))) for k in a1b_keys])
    big = spread >= 1e4
    incr = np.diff(Ta[big])
    table.add("A1", "observer_spread", spread)
    table.add("A1", "observer_settling", Ta)
    table.add("A1", "observer_settling_increments", np.diff(Ta))
    table.add("A1", "spread_steps_above_1e4_decades", np.diff(np.log10(spread[big])))
    table.add("A1", "increment_ratio_above_1e4", incr[1:] / incr[:-1] if incr.size >= 2 else np.array([]))
    table.add("A1", "zero_limit_increment_ratio", 10 ** (-2 * (obs.beta - 1) / (2 * obs.beta - 1)))
    table.add("A1b", "closed_loop_spread", s_b)
    table.add("A1b", "closed_loop_observer_settling", Tb)
    info["A1"] = {"s_a": spread, "T_a": Ta, "s_b": s_b, "T_b": Tb}

    # A2: neighbourhood vs disturbance amplitude
    scales, errs = [], []
    for k in A2_SCALES:
        key = "S4" if k == 1.0 and "S4" in runs and f"A2@{k:g}" not in runs else f"A2@{k:g}"
        if key in runs:
            res = runs[key].result
            scales.append(k)
            errs.append(float(np.max(metrics.max_abs(res.time, res["d_hat"] - res["d"], 4.0))))
    scales, errs = np.asarray(scales), np.asarray(errs)
    table.add("A2", "disturbance_scale", scales)
    table.add("A2", "dhat_err_steady", errs)
    table.add("A2", "dhat_err_increments", np.diff(errs))
    table.add("A2", "dhat_err_ratio_per_doubling", errs[1:] / errs[:-1])
    table.add("A2", "fitted_exponent", np.polyfit(np.log(scales), np.log(errs), 1)[0] if len(errs) >= 2 else np.nan)
    info["A2"] = {"scales": scales, "errors": errs}

    # A3: controller error system, fixed time, entry-13 bound
    Tc = controller_error_settling(ctrl, A3_SPREAD[:5] if fast else A3_SPREAD)
    sc = np.asarray(A3_SPREAD[: Tc.size])
    bound = bi_limit_chain_bound(np.asarray(ctrl.c1[:1].tolist() + ctrl.c2[:1].tolist()), np.asarray(ctrl.c3[:1].tolist() + ctrl.c4[:1].tolist()),
                                 ctrl.alpha_c, ctrl.beta_c)
    inc = np.diff(Tc)
    table.add("A3", "initial_error", sc)
    table.add("A3", "controller_settling", Tc)
    table.add("A3", "T1000_over_T1", Tc[sc == 1000.0][0] / Tc[sc == 1.0][0])
    table.add("A3", "T1000", Tc[sc == 1000.0][0])
    table.add("A3", "T1", Tc[sc == 1.0][0])
    table.add("A3", "settling_increment_change", inc[1:] - inc[:-1])
    table.add("A3", "entry13_bound", bound.value)
    table.add("A3", "entry13_bound_applicable", float(bound.applicable))
    info["A3"] = {"s": sc, "T": Tc, "bound": bound.value}

    # A4: C2 on a grid of q2
    q2 = np.linspace(-np.pi, np.pi, 2001)
    Q = jnp.stack([jnp.zeros_like(jnp.asarray(q2)), jnp.asarray(q2)], axis=1)
    Minvs = np.asarray(jax.vmap(lambda q: jnp.linalg.inv(model.mass_matrix(q)))(Q))
    lam_M_grid = float(np.linalg.eigvalsh(Minvs)[:, -1].max())
    hurwitz = bool(all(np.all(np.linalg.eigvals(eso_error_matrix(float(obs.k1), float(obs.k2), float(obs.k3), Mi)).real < 0)
                       for Mi in Minvs[::20]))
    table.add("A4", "k1_k2", float(obs.k1 * obs.k2))
    table.add("A4", "k3_lambda_M", float(obs.k3) * lam_M_grid)
    table.add("A4", "lambda_M_grid", lam_M_grid)
    table.add("A4", "lambda_M_observer", obs.lambda_M)
    table.add("A4", "A_hurwitz_on_grid", float(hurwitz))

    # A8: S4 against S1, Table 1 columns
    table.add("S4", "table1_rel_change_vs_S1", [m["S4"][c] / m["S1"][c] - 1 for c in TABLE1_COLS])

    # A9: estimation time
    res4 = runs["S4"].result
    d = res4["d"]
    table.add("S4", "dhat_lock_time", _last_exit(res4.time, res4["d_hat"] - d, 0.05 * np.max(np.abs(d), axis=0)))
    table.add("S4", "dhat_err", [m["S4"]["dhat_err_1"], m["S4"]["dhat_err_2"]])

    # A10: Table 1 relations (Case 2 = S4 over Case 1 = S1)
    table.add("S4", "table1_ratio_vs_S1", [m["S4"][c] / m["S1"][c] for c in ("e_bar_1", "e_bar_2", "ts_1", "ts_2")])
    for k in ("S1", "S4"):
        table.add(k, "J_1_over_J_2", m[k]["J_1"] / m[k]["J_2"])
    return table, info


def table1_frame(m: dict[str, dict[str, float]]) -> pd.DataFrame:
    """Table 1 side by side (paper / measured, and the Case 2 / Case 1 ratios), then the other runs."""
    cols = list(TABLE1_COLS)
    extra = ["resid_1", "resid_2", "J_T", "peak_tau", "dhat_err_1", "dhat_err_2", "dhat_err_late_1", "dhat_err_late_2"]
    rows = []
    rows.append({"row": "Case 1, paper (Table 1)", **TABLE1["Case 1"]})
    rows.append({"row": "Case 1 = S1, measured", **{c: m["S1"].get(c, np.nan) for c in cols + extra}})
    rows.append({"row": "Case 2, paper (Table 1)", **TABLE1["Case 2"]})
    rows.append({"row": "Case 2 = S4, measured", **{c: m["S4"].get(c, np.nan) for c in cols + extra}})
    rows.append({"row": "Case 2 / Case 1, paper", **{c: TABLE1["Case 2"][c] / TABLE1["Case 1"][c] for c in cols}})
    rows.append({"row": "Case 2 / Case 1, measured", **{c: m["S4"][c] / m["S1"][c] for c in cols}})
    for key in m:
        if key not in ("S1", "S4"):
            rows.append({"row": f"{key}, measured", **{c: m[key].get(c, np.nan) for c in cols + extra}})
    return pd.DataFrame(rows, columns=["row"] + cols + extra)


# ----------------------------------------------------------------------------- figures
def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _fig_errors(res: Result, signal: str, title: str, ylabel: str):
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(res.time, res[signal][:, j], "b-", lw=1.0)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"{ylabel}{j + 1}")
        ax.grid(True, alpha=0.3)
        inset = ax.inset_axes([0.55, 0.45, 0.4, 0.45])
        late = res.time >= 3.0
        inset.plot(res.time[late], res[signal][late, j], "r-", lw=0.8)
        inset.set_title("t >= 3 s", fontsize="x-small")
        inset.tick_params(labelsize="x-small")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _fig_dhat(res: Result, diff: bool, title: str):
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for j, ax in enumerate(axes):
        if diff:
            ax.plot(res.time, res["d_hat"][:, j] - res["d"][:, j], "b-", lw=1.0)
            ax.set_ylabel(f"d_hat{j + 1} - d{j + 1} [N m]")
        else:
            ax.plot(res.time, res["d"][:, j], "k-", lw=1.2, label="d")
            ax.plot(res.time, res["d_hat"][:, j], "r--", lw=1.0, label="d_hat")
            ax.set_ylabel(f"d{j + 1} [N m]")
            ax.legend(loc="upper right", fontsize="small")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _fig_powers():
    plt = _plt()
    x = np.linspace(0, 2, 401)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for p in (0.5, 0.8, 1.0, 1.2, 1.5):
        ax.plot(x, x**p, lw=1.2, label=f"|x|^{p:g}")
    ax.plot(x, x**0.8 + x**1.2, "k--", lw=1.2, label="|x|^0.8 + |x|^1.2")
    ax.set_xlabel("|x|")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title("Fig. 3: power functions (Remark 1; exponents GUESS)")
    fig.tight_layout()
    return fig


def _fig_fixed_time(info: dict):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    a1 = info["A1"]
    axes[0].semilogx(a1["s_a"], a1["T_a"], "bo-", label="error system (8) along q_d(t)")
    axes[0].semilogx(a1["s_b"], a1["T_b"], "rs-", label="closed loop S4 loop, constant d = (1, 2) N m")
    axes[0].set_xlabel("initial disturbance-estimate error scale s [N m]")
    axes[0].set_ylabel("last time with ||e||_inf (closed loop: ||d_hat - d||_inf) > 1e-3 [s]", fontsize="small")
    axes[0].set_title("FxTESDO: settling time vs initial error (A1)")
    axes[0].grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize="small")
    a3 = info["A3"]
    axes[1].semilogx(a3["s"], a3["T"], "go-", label="error system (20)")
    axes[1].axhline(a3["bound"], color="k", ls="--", label=f"entry-13 bound {a3['bound']:.1f} s")
    axes[1].set_xlabel("initial position error e1(0) [rad]")
    axes[1].set_ylabel("last time with max(|e1|, |e2|) > 1e-3 [s]")
    axes[1].set_title("FxTIDTC: settling time vs initial error (A3)")
    axes[1].grid(True, which="both", alpha=0.3)
    axes[1].legend(fontsize="small")
    fig.tight_layout()
    return fig


def _fig_eso(runs: dict[str, Run]):
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for key, style in (("S4", "b-"), ("S4_linear_eso", "r--"), ("S4_sampled", "g:")):
        if key not in runs:
            continue
        res = runs[key].result
        for j, ax in enumerate(axes):
            ax.semilogy(res.time, np.maximum(np.abs(res["d_hat"][:, j] - res["d"][:, j]), 1e-8), style, lw=0.9, label=key)
    for j, ax in enumerate(axes):
        ax.set_ylabel(f"|d_hat{j + 1} - d{j + 1}| [N m]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("FxTESDO vs linear ESO (same linear gains) and the sampled-data variant")
    fig.tight_layout()
    return fig


FIGURES = {
    "fig4": ("S1", "e", "Fig. 4: S1 (d = 0), position errors", "e"),
    "fig5": ("S1", "e_vel", "Fig. 5: S1 (d = 0), velocity errors", "de"),
    "fig6": ("S2", "e", "Fig. 6: S2 (d != 0, no observer), position errors", "e"),
    "fig7": ("S2", "e_vel", "Fig. 7: S2 (d != 0, no observer), velocity errors", "de"),
    "fig8": ("S3", "e", "Fig. 8: S3 (large gains, no observer), position errors", "e"),
    "fig9": ("S3", "e_vel", "Fig. 9: S3 (large gains, no observer), velocity errors", "de"),
    "fig10": ("S4", "e", "Fig. 10: S4 (FxTESDO + small gains), position errors", "e"),
    "fig11": ("S4", "e_vel", "Fig. 11: S4 (FxTESDO + small gains), velocity errors", "de"),
}


# ----------------------------------------------------------------------------- reproduce
def reproduce(out_dir: Path, *, fast: bool = False) -> PaperOutput:
    out_dir = Path(out_dir)
    scenarios = {f: load_scenario(f"{PAPER_ID}/{f}") for f in FILES}
    runs = simulate_runs(fast=fast)
    values, info = claim_values(runs, fast=fast)

    files = [run.result.save(out_dir / f"{key.replace('@', '_at_')}.nc") for key, run in runs.items()
             if not key.startswith(("A1b", "A2"))]
    figures = save_figure(_fig_powers(), out_dir / "fig3")
    for name, (key, signal, title, ylabel) in FIGURES.items():
        figures += save_figure(_fig_errors(runs[key].result, signal, title, ylabel), out_dir / name)
    figures += save_figure(_fig_dhat(runs["S4"].result, False, "Fig. 12: S4, disturbance and FxTESDO estimate"), out_dir / "fig12")
    figures += save_figure(_fig_dhat(runs["S4"].result, True, "Fig. 13: S4, estimation error d_hat - d"), out_dir / "fig13")
    figures += save_figure(_fig_fixed_time(info), out_dir / "fig_fixed_time")
    figures += save_figure(_fig_eso(runs), out_dir / "fig_eso_comparison")

    table = table1_frame(info["metrics"])
    table.to_csv(out_dir / "table1.csv", index=False)
    dt = runs["S4"].config.dt
    m = info["metrics"]
    notes = [
        "Every number of Section 5 except Table 1 was lost: plant, reference, disturbance, gains and initial state are the "
        "GUESSES of docs/papers/gao2021.md §6 (flags below), so Table 1's absolute values are not reproducible (A11); the relations are checked (A10).",
        "Table 1 columns read as [e_bar_1, e_bar_2, ts_1, ts_2, J_1, J_2]; e_bar = time mean of |e1| over [0, 10 s]; ts = last exit "
        f"from |e1| <= {BAND} rad (GUESS band); J_i = int_0^ts_i tau_i^2 dt. Also listed: residual max_(t>3 s) |e|, J_T = int ||tau||^2 "
        "over [0, T], peak |tau|, max_(t>1 s) |d_hat - d|.",
        f"Numerics: continuous mode (every block at every RK4 stage), dt = {dt:g} s{' (fast mode)' if fast else ''}, 1 ms saved grid "
        "for the metrics; observer/controller error-system studies (A1(a), A3) use scipy DOP853 (rtol 1e-9).",
        "Runs without an observer carry the S4 FxTESDO as a passive monitor (FxTIDTC compensation off) so that all continuous runs "
        "share one compiled batch; the tests check that this leaves the loop unchanged.",
    ]
    if "S4_sampled" in m:
        notes.append(f"Sampled-data finding: holding measurement, estimate and torque over each {dt:g} s step (ZOH) raises the steady "
                     f"estimation error max_(t>1 s)|d_hat - d| from {_fmt([m['S4']['dhat_err_1'], m['S4']['dhat_err_2']], 3)} N m "
                     f"(continuous) to {_fmt([m['S4_sampled']['dhat_err_1'], m['S4_sampled']['dhat_err_2']], 3)} N m and the residual from "
                     f"{_fmt([m['S4']['resid_1'], m['S4']['resid_2']], 3)} to {_fmt([m['S4_sampled']['resid_1'], m['S4_sampled']['resid_2']], 3)} rad: "
                     "the fractional injection powers make the observer sensitive to the sample-and-hold of q.")
    if "S4_linear_eso" in m:
        notes.append(f"Linear-ESO baseline (Han; same linear gains 30/300/1000): max_(t>1 s)|d_hat - d| = "
                     f"{_fmt([m['S4_linear_eso']['dhat_err_1'], m['S4_linear_eso']['dhat_err_2']], 3)} N m (t > 5 s: "
                     f"{_fmt([m['S4_linear_eso']['dhat_err_late_1'], m['S4_linear_eso']['dhat_err_late_2']], 3)} N m; FxTESDO "
                     f"{_fmt([m['S4']['dhat_err_late_1'], m['S4']['dhat_err_late_2']], 3)} N m), residual "
                     f"{_fmt([m['S4_linear_eso']['resid_1'], m['S4_linear_eso']['resid_2']], 3)} rad, against the FxTESDO's "
                     f"{_fmt([m['S4']['dhat_err_1'], m['S4']['dhat_err_2']], 3)} N m and {_fmt([m['S4']['resid_1'], m['S4']['resid_2']], 3)} rad.")
    if "S3_80_20" in m:
        notes.append(f"Large gains alternative (80, 20) of docs/papers/gao2021.md R7.3: residual {_fmt([m['S3_80_20']['resid_1'], m['S3_80_20']['resid_2']], 3)} rad, "
                     f"ts {_fmt([m['S3_80_20']['ts_1'], m['S3_80_20']['ts_2']], 3)} s (A7 uses (80, 40)).")
    notes.append("Proof gaps inherited from the paper (docs/papers/gao2021.md R3, R7): C2 makes A(q) Hurwitz only for each frozen q (no common "
                 "quadratic Lyapunov function exists for these gains), and GAS of the full bi-limit field is supported numerically only.")
    notes += [f"flag [{f.tag}] {f.item}: {f.note}" for f in scenarios["s4_fxtesdo"].flags]
    notes.append(f"flag [GUESS] controller large gains: {next(f.note for f in scenarios['s3_large_gains'].flags if 'large gains' in f.item)}")
    return PaperOutput(values=values, metrics=table, figures=figures, results=files, notes=notes)


PAPER = Paper(PAPER_ID, reproduce, FILES)
