"""Reproduction of ptsmc2025: predefined-time tracking control of nonlinear mechanical servo
systems with a predefined-time nonlinear disturbance observer (PTNDO), Int. J. Adv.
Robotic Systems (SAGE), 2025, doi:10.1177/17298806251414751 (docs/papers/ptsmc2025.md).

Almost everything of the paper was lost; docs/papers/ptsmc2025.md rebuilds a complete, checked design,
and every equation and value used here is RECONSTRUCTED (see the scenario files'
``[[flags]]``). Scenarios ``ptsmc2025/example_a`` (linear motor, cases 1–3) and
``ptsmc2025/example_b`` (two-link arm, cases 1–2). Claims P1–P10 of docs/papers/ptsmc2025.md §9.

The scenario files use the built-in blocks plant ``linear_motor``, observer ``ptndo``,
controller ``predefined_blf_smc``, and disturbances ``held_gaussian_noise``
(:class:`~timebound.signals.HeldGaussianNoise`: Gaussian, zero-order hold, from a PRNG
seed) and ``viscous_load`` (:class:`~timebound.disturbances.ViscousLoad`, ``w = -c q'``).

Every supremum of the estimation error is taken over every integration step (the runs
save every step), as docs/papers/ptsmc2025.md §5 and §7 require; NetCDF files are decimated to 1 ms.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from ..controllers.predefined import PredefinedTimeBLFController, phi_eps, phi_eps_prime, surface_coefficients
from ..observers.ptndo import PTNDO, lumped_disturbance
from ..plants.linear_motor import LinearMotor
from ..report import MetricTable, PaperOutput, save_figure
from ..scenarios import load_scenario
from ..sim import BatchResult, ClosedLoop, Result, SimConfig, simulate_batch, stack_systems
from .registry import Paper

__all__ = [
    "CaseRun",
    "run_cases",
    "observer_settling",
    "sweep_initial_positions",
    "sample_admissible_states",
    "barrier_edge_runs",
    "large_initial_conditions",
    "phi_checks",
    "u_high_frequency_fraction",
    "reproduce",
]

PAPER_ID = "ptsmc2025"


# ------------------------------------------------------------------------ simulation
@dataclasses.dataclass
class CaseRun:
    """One case: its closed loop, its result at every integration step, and the true
    lumped disturbance ``D`` (eq. (4)) and estimation error ``D - D_hat`` at every step."""

    name: str
    system: ClosedLoop
    result: Result
    D: np.ndarray
    D_tilde: np.ndarray

    @property
    def controller(self) -> PredefinedTimeBLFController:
        return self.system.controller

    @property
    def observer(self) -> PTNDO:
        return self.system.observer


def _with_dt(cfg: SimConfig, dt: float | None, t1: float | None = None, save_every: int | None = None) -> SimConfig:
    kw = {}
    if dt is not None:
        kw.update(dt=dt, Ts=None)
    if t1 is not None:
        kw["t1"] = t1
    if save_every is not None:
        kw["save_every"] = save_every
    return dataclasses.replace(cfg, **kw) if kw else cfg


def _finish(name, system, res: Result) -> CaseRun:
    x = np.concatenate([res["q"], res["qd"]], axis=1)
    D = lumped_disturbance(system, res.time, x, res["u"])
    return CaseRun(name, system, res, D, D - res["d_hat"])


def run_cases(scenario: str, cases: list[str] | None = None, *, dt: float | None = None, t1: float | None = None,
              overrides: dict | None = None) -> dict[str, CaseRun]:
    """Simulate the cases of ``scenario`` as one vmapped batch (same structure, one compile),
    saving every step. ``dt``/``t1`` replace the scenario's step and horizon; ``overrides``
    (dotted paths) apply to every case."""
    scen = load_scenario(scenario)
    names = scen.case_names() if cases is None else list(cases)
    systems, x0s, cfg = [], [], None
    for name in names:
        sc = scen.case(name)
        if overrides:
            sc = sc.with_overrides(overrides)
        system, x0, c = sc.build()
        systems.append(system)
        x0s.append(x0)
        cfg = c
    cfg = _with_dt(cfg, dt, t1, save_every=1)
    batch = simulate_batch(stack_systems(systems), np.stack(x0s), cfg, vary_system=True, name=scen.id)
    return {name: _finish(name, systems[i], _named(batch, i, name)) for i, name in enumerate(names)}


def _named(batch: BatchResult, i: int, name: str) -> Result:
    res = batch[i]
    res.name = name
    return res


# --------------------------------------------------------------------------- metrics
def last_exit(t: np.ndarray, x: np.ndarray, level: float, t_end: float | None = None) -> float:
    """Last time ``max_i |x_i| > level`` on ``t <= t_end``, at sample resolution (the next
    sample after the last one outside); ``t[0]`` if never outside."""
    a = np.abs(np.asarray(x)).reshape(len(t), -1).max(axis=1)
    m = np.ones_like(t, dtype=bool) if t_end is None else t <= t_end
    out = np.flatnonzero((a > level) & m)
    if out.size == 0:
        return float(t[0])
    k = out[-1]
    return float(t[min(k + 1, len(t) - 1)]) if k + 1 < len(t) else math.inf


def u_high_frequency_fraction(t: np.ndarray, u: np.ndarray, f_cut: float = 100.0, t_start: float = 1.0, t_end: float = 2.9) -> float:
    """Fraction of the power of ``u`` above ``f_cut`` Hz on ``[t_start, t_end]`` (P6,
    docs/papers/ptsmc2025.md §9): the linear trend between the end points is removed and a Hann window
    applied before the FFT, so the window edges do not leak into high frequencies."""
    m = (t >= t_start) & (t <= t_end)
    tt, uu = t[m], np.asarray(u)[m].reshape(m.sum(), -1)
    fs = 1.0 / np.median(np.diff(tt))
    worst = 0.0
    for j in range(uu.shape[1]):
        v = uu[:, j]
        v = v - (v[0] + (v[-1] - v[0]) * (tt - tt[0]) / (tt[-1] - tt[0]))
        P = np.abs(np.fft.rfft(v * np.hanning(v.size))) ** 2
        f = np.fft.rfftfreq(v.size, 1.0 / fs)
        total = P[1:].sum()
        worst = max(worst, float(P[f > f_cut].sum() / total) if total > 0 else 0.0)
    return worst


def case_metrics(run: CaseRun, *, theta: float = 0.5) -> dict:
    """The numbers of docs/papers/ptsmc2025.md §7/§8 and §9 for one case (every step); a window the run
    does not reach (e.g. ``t > 2`` s in a short run) gives ``nan``."""
    res, ctrl, obs = run.result, run.controller, run.observer
    t, e, u = res.time, res["e"], res["u"]
    T_o = float(obs.T_o)
    after = t >= T_o
    if after.sum() < 2:
        raise ValueError(f"case_metrics: the run of {run.name!r} ends at t = {t[-1]:g} s, before the observer time T_o = {T_o:g} s")
    Dt = np.abs(run.D_tilde)
    sup_dt = float(Dt[after].max())
    bnd = ctrl.bounds(sup_dt, T_o, theta)
    s = res["s"]
    s_ratio = np.abs(s) / np.asarray(ctrl.k_b)
    eps = ctrl.surface.eps

    def _max(a, m):
        return float(np.abs(a[m]).max()) if np.any(m) else math.nan

    win = (t >= 1) & (t <= 2.9)
    row = {
        "case": run.name,
        "settle_0.02": last_exit(t, e, 0.02),
        "settle_eps": last_exit(t, e, eps),
        "settle_1e-3": last_exit(t, e, 1e-3),
        "max_e_after_2s": _max(e, t > 2.0),
        "u_peak": float(np.abs(u).max()),
        "u_peak_after_1s": _max(u, t > 1.0),
        "D_bar": float(np.abs(run.D[after]).max()),
        "D_tilde_median": float(np.median(Dt[t > T_o])),
        "D_tilde_p99": float(np.percentile(Dt[t > T_o], 99)),
        "D_tilde_sup_step": sup_dt,
        "max_s_over_kb": float(s_ratio.max()),
        "barrier_guard_hits": int(np.sum(res["barrier_guard"] > 0)),
        "Delta": bnd["Delta"],
        "settle_s_Delta": last_exit(t, s, bnd["Delta"]),
        "e_inf": bnd["e_inf"],
        "limsup_e_bound": bnd["limsup_e"],
        "limsup_e_sharp": bnd["limsup_e_sharp"],
        "t_surface_bound": bnd["t_surface"],
        "t_error_bound": bnd["t_error"],
        "u_hf_fraction": u_high_frequency_fraction(t, u) if win.sum() > 8 else math.nan,
        "max_abs_du_dt_1_2.9": float(np.abs(np.diff(u[win], axis=0)).max() / np.median(np.diff(t))) if win.sum() > 1 else math.nan,
        "status": res.status,
    }
    return row


def observer_settling(sigma0s=(2.0, 20.0), *, k_b: float = 50.0, dt: float = 5e-5, t_end: float = 3.0, level: float = 0.05) -> list[dict]:
    """P1 (docs/papers/ptsmc2025.md §9): Example A case 2 with ``sigma(0)`` in ``sigma0s``, noise-free, on
    ``t < 3`` s (before the load step); last time ``|D - D_hat| > level`` at every step,
    and ``max |s| / k_b`` of the same run (unclipped law; ``k_b = 50`` as the spec allows)."""
    scen = load_scenario(f"{PAPER_ID}/example_a").case("case2")
    systems, x0s, cfg = [], [], None
    for s0 in sigma0s:
        sc = scen.with_overrides({"observer.params.sigma0": float(s0), "controller.params.k_b": float(k_b)})
        system, x0, cfg = sc.build()
        systems.append(system)
        x0s.append(x0)
    cfg = _with_dt(cfg, dt, t_end, save_every=1)
    batch = simulate_batch(stack_systems(systems), np.stack(x0s), cfg, vary_system=True)
    out = []
    for i, s0 in enumerate(sigma0s):
        run = _finish(f"sigma0={s0:g}", systems[i], batch[i])
        t = run.result.time
        m = t < t_end
        out.append(
            {
                "sigma0": float(s0),
                "k_b": float(k_b),
                "t_obs": last_exit(t[m], run.D_tilde[m], level),
                "max_s_over_kb": float(np.max(run.result["s_over_kb"])),
                "u_peak": float(np.abs(run.result["u"]).max()),
                "status": run.result.status,
                "bound_T_o": float(run.observer.T_o),
                "bound_T_o_over_b": float(run.observer.guaranteed_time(2.0 / 2.6)),
            }
        )
    return out


def _row_nanmax(a: np.ndarray) -> np.ndarray:
    """Per row, the largest non-NaN entry; NaN for a row with none (a run that went
    non-finite from its first saved sample), without numpy's all-NaN warning."""
    a = np.asarray(a, dtype=float)
    nan = np.isnan(a)
    return np.where(nan.all(axis=1), np.nan, np.max(np.where(nan, -np.inf, a), axis=1))


def sweep_initial_positions(x0_values, *, case: str = "case2", k_b: float = 20.0, v0_values=None, dt: float = 5e-5,
                            t1: float = 3.0, save_dt: float = 1e-3, chunk_size: int | None = None) -> pd.DataFrame:
    """P7 (docs/papers/ptsmc2025.md §9): Example A from ``x(0)`` (and ``x'(0)``, default 0) with barrier ``k_b``.

    Returns one row per run: ``s(0)``, whether it is admissible (``|s(0)| < k_b``), the
    settling time in the ``eps`` band at tick resolution (online, exact), ``max_{t>2}|e|``,
    ``max |s| / k_b`` (at ``save_dt``) and round-off guard hits, peak ``|u|`` and the status.
    """
    scen = load_scenario(f"{PAPER_ID}/example_a").case(case).with_overrides({"controller.params.k_b": float(k_b)})
    system, _, cfg = scen.build()
    x0v = np.asarray(x0_values, dtype=float)
    v0v = np.zeros_like(x0v) if v0_values is None else np.asarray(v0_values, dtype=float)
    x0s = np.stack([x0v, v0v], axis=1)
    eps = system.controller.surface.eps
    every = max(1, int(round(save_dt / dt)))
    cfg = dataclasses.replace(cfg, dt=dt, Ts=None, t1=t1, save_every=every, bands=(eps,))
    batch = simulate_batch(system, x0s, cfg, chunk_size=chunk_size)
    ref0 = system.reference.derivatives(jnp.asarray(0.0), 2)
    s0 = np.asarray(jax.vmap(lambda x: system.controller.sliding_variable(x, ref0))(jnp.asarray(x0s)))[:, 0]
    t = batch.time
    e = batch.signals["e"][..., 0]
    return pd.DataFrame(
        {
            "x0": x0v,
            "v0": v0v,
            "s0": s0,
            "admissible": np.abs(s0) < k_b,
            "settle_eps": batch.settling_online[:, 0, 0],
            "max_e_after_2s": _row_nanmax(np.abs(e[:, t > 2.0])) if t1 > 2.0 else np.nan,
            "max_s_over_kb": _row_nanmax(batch.signals["s_over_kb"][..., 0]),
            "barrier_guard_hits": np.nansum(batch.signals["barrier_guard"][..., 0], axis=1),
            "u_peak": batch.u_peak[:, 0],
            "status": batch.status_names,
        }
    )


def sample_admissible_states(n: int, *, k_b: float = 20.0, x_range=(-2.0, 2.0), r_max: float = 0.999, seed: int = 7,
                             case: str = "case2") -> np.ndarray:
    """``n`` initial states ``(x(0), x'(0))`` of Example A drawn uniformly in the BLF's
    admissible set (P7 acceptance, docs/papers/ptsmc2025.md §9): ``x(0)`` uniform in ``x_range`` and the
    sliding variable ``s(0)`` uniform in ``(-r_max k_b, r_max k_b)``; ``x'(0)`` is solved
    from the surface (24): ``x'(0) = x_d'(0) + s(0) - kappa_s Phi_eps(e0) - gamma e0``.
    ``r_max < 1`` keeps explicit RK4 stable near the barrier at ``dt = 1e-4`` (docs/papers/ptsmc2025.md §5:
    ``dt <~ 2.8 k_b^2 (1 - r^2)^2 / eta``). Seeded PRNG (``jax.random.PRNGKey(seed)``)."""
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"n={n!r}: must be an integer >= 1")
    if not (0 < r_max < 1):
        raise ValueError(f"r_max={r_max!r}: must satisfy 0 < r_max < 1")
    system, _, _ = load_scenario(f"{PAPER_ID}/example_a").case(case).build()
    surf = system.controller.surface
    ref0 = np.asarray(system.reference.derivatives(jnp.asarray(0.0), 2))
    k1, k2 = jax.random.split(jax.random.PRNGKey(seed))
    x0 = np.asarray(jax.random.uniform(k1, (n,), minval=x_range[0], maxval=x_range[1]))
    s0 = np.asarray(jax.random.uniform(k2, (n,), minval=-r_max * k_b, maxval=r_max * k_b))
    e0 = x0 - ref0[0, 0]
    v0 = ref0[1, 0] + s0 - np.asarray(surf.kappa_s * surf.phi(jnp.asarray(e0))) - surf.gamma * e0
    return np.stack([x0, v0], axis=1)


def barrier_edge_runs(r_values=(0.5, 0.9, 0.99, 0.999, 0.9995, 0.9999, 0.99999), *, k_b: float = 5.0, dt: float = 5e-5,
                      t1: float = 1.0, case: str = "case2") -> pd.DataFrame:
    """Runs that start at the barrier's edge (docs/papers/ptsmc2025.md §5, "Behaviour near the barrier"):
    Example A ``case``, ``sigma(0) = 0``, ``x(0) = 0.5`` and ``x'(0)`` chosen so that
    ``s(0) = r k_b``. Per run: ``max |s| / |s(0)|`` (every step), ``max |s| / k_b``, the
    settling time in ``|e| <= 0.02`` (last exit, every step), peak ``|u|`` and the status."""
    scen = load_scenario(f"{PAPER_ID}/example_a").case(case).with_overrides({"controller.params.k_b": float(k_b)})
    system, x0, cfg = scen.build()
    surf = system.controller.surface
    ref0 = np.asarray(system.reference.derivatives(jnp.asarray(0.0), 2))
    r = np.asarray(r_values, dtype=float)
    e0 = float(x0[0] - ref0[0, 0])
    base = float(surf.kappa_s * surf.phi(jnp.asarray(e0)) + surf.gamma * e0)
    v0 = ref0[1, 0] + r * k_b - base
    x0s = np.stack([np.full_like(r, x0[0]), v0], axis=1)
    cfg = dataclasses.replace(cfg, dt=dt, Ts=None, t1=t1, save_every=1, bands=(0.02,))
    batch = simulate_batch(system, x0s, cfg)
    t = batch.time
    s = batch.signals["s"][..., 0]
    return pd.DataFrame(
        {
            "r": r,
            "s0": s[:, 0],
            "max_s_over_s0": np.max(np.abs(s), axis=1) / np.abs(s[:, 0]),
            "max_s_over_kb": np.max(np.abs(s), axis=1) / k_b,
            "barrier_guard_hits": np.sum(batch.signals["barrier_guard"][..., 0], axis=1),
            "settle_0.02": [last_exit(t, batch.signals["e"][i, :, 0], 0.02) for i in range(len(r))],
            "u_peak": batch.u_peak[:, 0],
            "status": batch.status_names,
        }
    )


def large_initial_conditions(x0_values=(10.0, -100.0, 1000.0), *, case: str = "case1", kb_factor: float = 2.0, dt: float = 1e-4,
                             t1: float = 2.2) -> pd.DataFrame:
    """Very large initial errors with the barrier chosen from the initial state,
    ``k_b = kb_factor |s(0)|`` (the only sense in which the BLF design is 'global',
    docs/papers/ptsmc2025.md §10 item 9). Example A ``case`` from ``(x(0), 0)``; per run ``s(0)``, ``k_b``,
    the settling time in the ``eps`` band (online, tick resolution), ``max |s| / k_b``, the
    ideal bound ``reaching_time_bound(s(0)) + T_s`` and the predefined ``T_o + T_c + T_s``."""
    base = load_scenario(f"{PAPER_ID}/example_a").case(case)
    system0, _, cfg = base.build()
    ref0 = system0.reference.derivatives(jnp.asarray(0.0), 2)
    systems, rows = [], []
    for x0 in x0_values:
        s0 = float(system0.controller.sliding_variable(jnp.array([x0, 0.0]), ref0)[0])
        kb = kb_factor * abs(s0)
        system, _, _ = base.with_overrides({"controller.params.k_b": kb}).build()
        systems.append(system)
        ctrl = system.controller
        rows.append({"x0": float(x0), "s0": s0, "k_b": kb,
                     "bound_ideal": float(ctrl.run_settling_time_bound(np.array([[x0, 0.0]]), np.asarray(ref0), ctrl.surface.eps)[0]),
                     "bound_predefined": ctrl.settling_time_bound(float(system.observer.T_o))})
    eps = systems[0].controller.surface.eps
    cfg = dataclasses.replace(cfg, dt=dt, Ts=None, t1=t1, save_every=10, bands=(eps,))
    batch = simulate_batch(stack_systems(systems), np.array([[x, 0.0] for x in x0_values]), cfg, vary_system=True)
    df = pd.DataFrame(rows)
    df["settle_eps"] = batch.settling_online[:, 0, 0]
    df["max_s_over_kb"] = np.nanmax(batch.signals["s_over_kb"][..., 0], axis=1)
    df["u_peak"] = batch.u_peak[:, 0]
    df["status"] = batch.status_names
    return df


def phi_checks(p: float = 0.5, eps_values=(0.02, 0.01)) -> dict:
    """P10 (Appendix A; docs/papers/ptsmc2025.md §9): relative jumps of ``Phi_eps`` and ``Phi_eps'`` across
    ``|e| = eps`` at offsets ``1e-12 eps``; ``Phi_eps' <= l1`` on ``|e| <= eps``; global
    bounds ``2 sqrt(1-p^2) <= Phi_eps' <= l1 + (1+p)|e|^p``; ``Phi_eps(e) e >= 2 e^2``."""
    worst = {"jump_phi": 0.0, "jump_dphi": 0.0, "inner_excess": -np.inf, "lower_margin": np.inf, "upper_margin": np.inf, "odd_margin": np.inf}
    for eps in eps_values:
        l1, _ = surface_coefficients(p, eps)
        for sgn in (1.0, -1.0):
            a, b = sgn * eps * (1 - 1e-12), sgn * eps * (1 + 1e-12)
            f = np.asarray(phi_eps(np.array([a, b]), p, eps))
            d = np.asarray(phi_eps_prime(np.array([a, b]), p, eps))
            worst["jump_phi"] = max(worst["jump_phi"], abs(f[1] - f[0]) / abs(f[1]) - 2e-12 * 0)
            worst["jump_dphi"] = max(worst["jump_dphi"], abs(d[1] - d[0]) / abs(d[1]))
        inner = np.linspace(-eps, eps, 20001)
        worst["inner_excess"] = max(worst["inner_excess"], float(np.max(np.asarray(phi_eps_prime(inner, p, eps))) - l1))
        e = np.concatenate([-np.geomspace(1e-9, 100, 20000), np.geomspace(1e-9, 100, 20000)])
        d = np.asarray(phi_eps_prime(e, p, eps))
        worst["lower_margin"] = min(worst["lower_margin"], float(np.min(d - 2 * np.sqrt(1 - p * p))))
        worst["upper_margin"] = min(worst["upper_margin"], float(np.min(l1 + (1 + p) * np.abs(e) ** p - d)))
        worst["odd_margin"] = min(worst["odd_margin"], float(np.min(np.asarray(phi_eps(e, p, eps)) * e - 2 * e * e)))
    return worst


# ---------------------------------------------------------------------------- figures
def _fig_lines(series, title, ylabel, *, logy=False):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.0))
    for t, y, label, style in series:
        ax.plot(t, y, style, label=label, lw=1.0)
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    fig.tight_layout()
    return fig


def _dec(run: CaseRun, every: int):
    return slice(None, None, every)


def _figures(A: dict[str, CaseRun], B: dict[str, CaseRun], sweep: pd.DataFrame, out_dir: Path, every: int,
             mc: pd.DataFrame | None = None, k_b_mc: float = 20.0) -> list[Path]:
    figs: list[Path] = []
    k = 2
    for name, run in A.items():  # Figs 2–4: tracking
        r, sl = run.result, _dec(run, every)
        figs += save_figure(
            _fig_lines([(r.time[sl], r["ref"][sl, 0], "x_d", "k--"), (r.time[sl], r["q"][sl, 0], "x", "C0-")],
                       f"Fig. {k}: Example A {name}, tracking", "position [m]"), out_dir / f"fig{k:02d}_A_{name}_tracking")
        k += 1
    figs += save_figure(_fig_lines([(r.result.time[::every], np.abs(r.result["e"][::every, 0]) + 1e-16, n, "-") for n, r in A.items()]
                                   + [(A["case1"].result.time[[0, -1]], [0.02, 0.02], "band |e| = 0.02", "k:")],
                                   "Fig. 5: Example A tracking errors |e|", "|e| [m]", logy=True), out_dir / "fig05_A_errors")
    ser = []
    for n, r in A.items():
        ser += [(r.result.time[::every], r.D[::every, 0], f"D {n}", "-"), (r.result.time[::every], r.result["d_hat"][::every, 0], f"D_hat {n}", "--")]
    figs += save_figure(_fig_lines(ser, "Fig. 6: Example A lumped disturbance and PTNDO estimate", "D [m/s^2]"), out_dir / "fig06_A_disturbance")
    figs += save_figure(_fig_lines([(r.result.time[::every], r.result["u"][::every, 0], n, "-") for n, r in A.items()],
                                   "Fig. 7: Example A control force", "u [N]"), out_dir / "fig07_A_control")
    k = 8
    for name, run in B.items():  # Figs 8–11: tracking, 2 joints x 2 cases
        r = run.result
        for j in range(2):
            figs += save_figure(
                _fig_lines([(r.time[::every], r["ref"][::every, j], f"q{j + 1}_d", "k--"), (r.time[::every], r["q"][::every, j], f"q{j + 1}", "C0-")],
                           f"Fig. {k}: Example B {name}, joint {j + 1}", "angle [rad]"), out_dir / f"fig{k:02d}_B_{name}_joint{j + 1}")
            k += 1
    for kind, label, ylab in (("e", "tracking errors |e|", "|e| [rad]"), ("D", "disturbance and estimate", "D [rad/s^2]"), ("u", "control torques", "u [N m]")):
        for name, run in B.items():
            r = run.result
            t = r.time[::every]
            if kind == "e":
                ser = [(t, np.abs(r["e"][::every, j]) + 1e-16, f"joint {j + 1}", "-") for j in range(2)] + [(t[[0, -1]], [0.02, 0.02], "band |e| = 0.02", "k:")]
            elif kind == "D":
                ser = []
                for j in range(2):
                    ser += [(t, run.D[::every, j], f"D{j + 1}", "-"), (t, r["d_hat"][::every, j], f"D{j + 1}_hat", "--")]
            else:
                ser = [(t, r["u"][::every, j], f"u{j + 1}", "-") for j in range(2)]
            figs += save_figure(_fig_lines(ser, f"Fig. {k}: Example B {name}, {label}", ylab, logy=kind == "e"), out_dir / f"fig{k:02d}_B_{name}_{kind}")
            k += 1
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.0))
    for case, g in sweep.groupby("case"):
        ax.plot(g["x0"], g["settle_eps"], "o-", ms=3, label=case)
    ax.axhline(2.0, color="k", ls=":", label="bound T_o + T_c + T_s = 2 s")
    ax.set_xlabel("x(0) [m]")
    ax.set_ylabel("settling time in |e| <= 0.02 [s]")
    ax.set_title("P7: settling time against the initial position (k_b = 20)", fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    figs += save_figure(fig, out_dir / "p7_sweep")
    if mc is not None:
        fig, ax = plt.subplots(figsize=(6.4, 3.2))
        sc = ax.scatter(mc["x0"], mc["s0"] / k_b_mc, c=mc["settle_eps"], s=6, cmap="viridis")
        fig.colorbar(sc, ax=ax, label="settling time in |e| <= 0.02 [s]")
        ax.set_xlabel("x(0) [m]")
        ax.set_ylabel("s(0) / k_b")
        ax.set_title(f"P7: {len(mc)} admissible initial states (case 3, k_b = {k_b_mc:g}); bound 2 s", fontsize="medium")
        fig.tight_layout()
        figs += save_figure(fig, out_dir / "p7_admissible_batch")
    return figs


def _save_decimated(run: CaseRun, path: Path, every: int) -> Path:
    r = run.result
    sig = {k: v[::every] for k, v in r.signals.items()}
    sig["D"] = run.D[::every]
    sig["D_tilde"] = run.D_tilde[::every]
    units = dict(r.units)
    units["D"] = units["D_tilde"] = "m/s^2" if isinstance(run.system.plant, LinearMotor) else "rad/s^2"
    units["d_hat"] = units["D"]
    dec = Result(r.time[::every], sig, units, r.status, t_fail=r.t_fail, u_peak=r.u_peak, settling_online=r.settling_online,
                 attrs=dict(r.attrs, decimation=every, note="saved every `decimation` steps; claims use every step"), name=r.name)
    return dec.save(path)


# -------------------------------------------------------------------------- reproduce
def reproduce(out_dir: Path, *, fast: bool = False) -> PaperOutput:
    out_dir = Path(out_dir)
    scen_a = load_scenario(f"{PAPER_ID}/example_a")
    scen_b = load_scenario(f"{PAPER_ID}/example_b")
    dt = 1e-4 if fast else None
    A = run_cases(f"{PAPER_ID}/example_a", dt=dt)
    B = run_cases(f"{PAPER_ID}/example_b", dt=dt)
    step = A["case1"].result.time[1] - A["case1"].result.time[0]
    every = max(1, int(round(1e-3 / step)))
    rows_a = [dict(case_metrics(r), example="A") for r in A.values()]
    rows_b = [dict(case_metrics(r), example="B") for r in B.values()]
    table = pd.DataFrame(rows_a + rows_b)
    ta, tb_ = table[table.example == "A"].set_index("case"), table[table.example == "B"].set_index("case")
    ctrl_a, obs_a = A["case1"].controller, A["case1"].observer
    T_o, T_c, T_s = float(obs_a.T_o), ctrl_a.T_c, ctrl_a.surface.T_s
    theta = 0.5
    v = MetricTable()
    v.add("design", "T_o", T_o)
    v.add("design", "T_o_plus_T_c_over_1_minus_theta", T_o + T_c / (1 - theta))
    v.add("design", "T_o_plus_T_c_plus_T_s", T_o + T_c + T_s)
    v.add("design", "T_o_plus_T_c_plus_T_s_over_1_minus_theta", T_o + (T_c + T_s) / (1 - theta))
    for ex, t in (("A", ta), ("B", tb_)):
        v.add(ex, "D_tilde_median_over_D_bar", t["D_tilde_median"] / t["D_bar"])
        for col in ("max_s_over_kb", "barrier_guard_hits", "max_e_after_2s", "limsup_e_bound", "e_inf"):
            v.add(ex, col, t[col])
    for col in ("D_tilde_sup_step", "Delta", "settle_s_Delta", "settle_0.02"):
        v.add("A", col, ta[col])
    v.add("A", "u_hf_fraction_noise_free", ta.loc[["case1", "case2"], "u_hf_fraction"])
    v.add("A", "max_abs_du_dt_noise_free", ta.loc[["case1", "case2"], "max_abs_du_dt_1_2.9"])

    # P1: observer time
    p1 = observer_settling(dt=1e-4 if fast else 5e-5)
    for col in ("sigma0", "t_obs", "max_s_over_kb", "k_b", "bound_T_o_over_b"):
        v.add("P1", col, [r[col] for r in p1])

    # P7: sweep over initial positions, >= 1000 admissible initial states, the barrier's edge,
    # very large initial errors with k_b from s(0), and what happens outside |s(0)| < k_b
    nx = 9 if fast else 41
    sweeps = []
    for case in ("case1", "case2", "case3"):
        df = sweep_initial_positions(np.linspace(-2, 2, nx), case=case, k_b=20.0, dt=1e-4, t1=2.5)
        df["case"] = case
        sweeps.append(df)
    sweep = pd.concat(sweeps, ignore_index=True)
    n_mc = 200 if fast else 1000
    mc_x0 = sample_admissible_states(n_mc, k_b=20.0, case="case3")
    mc = sweep_initial_positions(mc_x0[:, 0], v0_values=mc_x0[:, 1], case="case3", k_b=20.0, dt=1e-4, t1=2.5, chunk_size=250)
    edge = barrier_edge_runs(dt=5e-5, t1=1.0)
    large = large_initial_conditions()
    outside = sweep_initial_positions(np.linspace(-2, 2, nx), case="case2", k_b=5.0, dt=1e-4, t1=2.5)
    for run, df in (("P7.grid", sweep), ("P7.admissible_batch", mc)):
        adm = df[df.admissible]
        v.add(run, "runs", len(df))
        v.add(run, "all_admissible", float(df.admissible.all()))
        v.add(run, "all_status_ok", float((adm.status == "ok").all()))
        for col in ("settle_eps", "max_s_over_kb", "max_e_after_2s", "u_peak"):
            v.add(run, col, adm[col])
    for col in ("r", "settle_0.02", "max_s_over_kb", "max_s_over_s0", "u_peak"):
        v.add("P7.barrier_edge", col, edge[col])
    for col in ("x0", "settle_eps", "max_s_over_kb", "bound_ideal"):
        v.add("P7.large_initial", col, large[col])
    inside5, bad5 = outside[outside.admissible], outside[~outside.admissible]
    v.add("P7.kb5", "admissible_fraction", len(inside5) / len(outside))
    v.add("P7.kb5", "admissible_settle_eps", inside5.settle_eps)
    v.add("P7.kb5", "outside_status_ok_fraction", float((bad5.status == "ok").mean()) if len(bad5) else np.nan)
    v.add("P7.kb5", "outside_guard_hit_runs", float((bad5.barrier_guard_hits > 0).sum()))
    v.add("P7.kb5", "outside_peak_u", bad5.u_peak.max() if len(bad5) else np.nan)

    # P10: Appendix A
    pc = phi_checks()
    for key in ("jump_phi", "jump_dphi", "inner_excess", "lower_margin", "upper_margin", "odd_margin"):
        v.add("P10", key, pc[key])

    files = [_save_decimated(r, out_dir / f"example_a_{n}.nc", every) for n, r in A.items()]
    files += [_save_decimated(r, out_dir / f"example_b_{n}.nc", every) for n, r in B.items()]
    sweep.to_csv(out_dir / "p7_sweep.csv", index=False)
    mc.to_csv(out_dir / "p7_admissible_batch.csv", index=False)
    edge.to_csv(out_dir / "p7_barrier_edge.csv", index=False)
    large.to_csv(out_dir / "p7_large_initial.csv", index=False)
    outside.to_csv(out_dir / "p7_kb5.csv", index=False)
    pd.DataFrame(p1).to_csv(out_dir / "p1_observer.csv", index=False)
    figures = _figures(A, B, sweep, out_dir, every, mc)
    notes = [f"flag: {f.item} [{f.tag}] {f.note}" for f in scen_a.flags + scen_b.flags]
    notes.insert(0, f"dt = {step:g} s ({'fast' if fast else 'full'} run); sup |D~| and max |s| over every step; NetCDF decimated to {every * step:g} s")
    notes.append("P7 outside the admissible set (k_b = 5): " + _outside_summary(bad5))
    return PaperOutput(values=v, metrics=table, figures=figures, results=files, notes=notes)


def _counts(col) -> str:
    return ", ".join(f"{k}: {int(v)}" for k, v in col.value_counts().items())


def _outside_summary(df: pd.DataFrame) -> str:
    if df.empty:
        return "no run outside"
    n = len(df)
    fin = np.isfinite(df.settle_eps)
    settled = df[(df.status == "ok") & fin & (df.settle_eps <= 2.0)]
    hits = int((df.barrier_guard_hits > 0).sum())
    worst = f"worst {df.settle_eps[fin].max():.3f} s" if fin.any() else "none settles within the horizon"
    return (f"{n} runs with |s(0)| >= k_b (x(0) in {[float(v) for v in sorted(set(np.round(df.x0, 2)))]}): the BLF is undefined there; "
            f"status {_counts(df.status)}, {hits} hit the round-off guard, {len(settled)} settle by 2 s ({worst}), "
            f"peak |u| up to {df.u_peak.max():.3g} N. The 'global' claim needs k_b > |s(0)|, i.e. k_b chosen from the initial state")


PAPER = Paper(PAPER_ID, reproduce)
