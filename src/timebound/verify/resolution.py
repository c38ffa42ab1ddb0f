"""A settling band below what the step resolves: the runs whose check cannot be decided at
this step (the ``unresolved`` row verdict; the result's verdict is then ``inconclusive``,
:mod:`timebound.verify.verdict`).

**Why a band can be unresolved.** A settling-time theorem is a statement about the
continuous-time loop. The simulator runs the sampled-data loop (zero-order hold over a tick
``Ts``), which for a discontinuous or non-Lipschitz law does not reach the set-point: it
chatters in a residual set whose size vanishes with the step. For a sliding mode of order
``r`` sampled with period ``tau``, Levant (Int. J. Control 76(9/10), 2003, Theorem 2; and
"Homogeneity approach to high-order sliding mode design", Automatica 41(5), 2005, Theorem 4)
gives the accuracy ``|s^(i)| <= mu_i tau^(r-i)``: a first-order sliding mode (``sign``) keeps
``|s| = O(tau)``, a second-order one ``|s| = O(tau^2)``. For ``x' = -K sign(x) + d`` the
residual is ``|x| <= (K + sup|d|) Ts``. In a band ``eps`` below that residual the sampled
loop never settles, whatever the law's settling time -- "settled" cannot be decided at this
step, so counting the run as a violation (or as held) would report the step, not the law.

**The criterion (evidence, not a guess).** A run is ``unresolved`` when all of these hold:

1. its bound applies, its status is ``ok`` and it does not settle in the band by the horizon,
   i.e. it is outside the band within the last ``10`` ticks (a run that settles shows that the
   step resolves the band: it stays a violation);
2. its residual ``R(Ts) = max |signal|`` over the ticks after the bound (``t - t0 > bound + Ts``)
   exceeds the band -- the run is inside the residual set ``R`` by its bound;
3. the same run re-simulated with ``dt`` and ``Ts`` divided by ``refine`` has status ``ok``
   and a residual that shrinks like a sampling residual, ``R(Ts/refine) <= R(Ts) refine^-p_min``
   with ``p_min = 1/2`` (Levant's order is ``p >= 1``; half of it leaves room for the phase of
   the chattering). The measured order ``p = log(R(Ts)/R(Ts/refine)) / log(refine)`` and the
   step that would resolve the band, ``Ts (eps / R(Ts))^(1/p)``, are reported.

A loop that does not converge (a planted defect, a disturbance beyond the gain) keeps a
residual of the size of the initial error at every step (``p`` near 0) and stays a
violation; so does a slow smooth law (its error at the bound does not depend on the step).
Only the runs shown unresolved change: a run the criterion cannot examine (past
``max_runs``) stays a violation.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

__all__ = ["mark_unresolved", "residual_after", "P_MIN"]

P_MIN = 0.5  # the smallest order of a sampling residual (Levant: p >= 1 for a sliding mode)
_MIN_TICKS = 10  # ticks after the bound needed to measure a residual
_BATCH = 32  # runs re-simulated per batch (every tick is saved)


def residual_after(time: np.ndarray, values: np.ndarray, t_from: np.ndarray) -> np.ndarray:
    """``R = max |values|`` over the saved samples with ``time > t_from`` (per run; max over
    components), ``nan`` where fewer than ``_MIN_TICKS`` samples lie there; NaN samples count
    as ``inf``.

    Arguments: ``time`` ``(T,)``; ``values`` ``(n, T)`` or ``(n, T, k)``; ``t_from`` ``(n,)``.
    Returns: ``(n,)`` residuals."""
    v = np.abs(np.asarray(values, float))
    if v.ndim == 2:
        v = v[..., None]
    m = np.max(np.where(np.isnan(v), np.inf, v), axis=2)  # (n, T)
    after = np.asarray(time)[None, :] > np.asarray(t_from, float)[:, None]
    r = np.max(np.where(after, m, -np.inf), axis=1)
    return np.where(after.sum(axis=1) >= _MIN_TICKS, r, np.nan)


def _residuals(campaign, runs: np.ndarray, bounds: np.ndarray, factor: int):
    """Residuals after the bound of ``runs`` at the campaign's step divided by ``factor``
    (every tick saved), and their statuses."""
    cfg = campaign.config
    Ts = None if cfg.Ts is None else cfg.Ts / factor
    run_cfg = dataclasses.replace(cfg, dt=cfg.dt / factor, Ts=Ts, save_every=1)
    t_from = cfg.t0 + bounds + cfg.tick  # the coarse tick: the same window at every step
    R, status = np.empty(runs.size), np.empty(runs.size, dtype=np.int64)
    for a in range(0, runs.size, _BATCH):
        sl = slice(a, a + _BATCH)
        _, _, res = campaign.simulate_runs(runs[sl], config=run_cfg)
        n = runs[sl].size
        R[sl] = residual_after(np.asarray(res.time), np.asarray(res.signals[campaign.spec.signal])[:n], t_from[sl])
        status[sl] = np.asarray(res.status)[:n]
    return R, status


def mark_unresolved(campaign, df: pd.DataFrame, *, run_column: str = "run", max_runs: int = 256) -> pd.DataFrame:
    """``df`` (a verify or falsify table of ``campaign``) with the violating runs that the
    criterion of this module shows unresolved turned into ``verdict = "unresolved"``, and the
    columns ``residual``, ``residual_fine``, ``residual_order`` (nan where not measured) and
    ``resolution`` (the reason, empty elsewhere) added.

    Arguments: ``campaign`` -- a :class:`~timebound.verify.Campaign` (or falsify's candidate
    view of one) whose runs are named by ``df[run_column]``; ``max_runs`` -- at most this many
    runs are re-simulated (the rest keep their verdict).
    Returns: a new table."""
    out = df.copy()
    out["residual"] = np.nan
    out["residual_fine"] = np.nan
    out["residual_order"] = np.nan
    out["resolution"] = ""
    cfg, band, r = campaign.config, campaign.spec.band, campaign.spec.refine
    ok = (out["status"] == "ok").to_numpy()
    horizon = cfg.t1 - cfg.t0
    not_settled = ~(out["settling"].to_numpy(float) <= horizon - _MIN_TICKS * cfg.tick)
    cand = (out["verdict"] == "violation").to_numpy() & ok & not_settled
    cand &= out["bound"].to_numpy(float) + cfg.tick * (1 + _MIN_TICKS) < horizon
    idx = out.index[cand][:max_runs]
    if len(idx) == 0:
        return out
    runs = out.loc[idx, run_column].to_numpy(np.int64)
    bounds = out.loc[idx, "bound"].to_numpy(float)
    R, _ = _residuals(campaign, runs, bounds, 1)
    R_f, status_f = _residuals(campaign, runs, bounds, r)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.log(R / R_f) / math.log(r)
    shown = (status_f == 0) & np.isfinite(R) & np.isfinite(R_f) & (R > band) & (p >= P_MIN)
    out.loc[idx, "residual"] = R
    out.loc[idx, "residual_fine"] = R_f
    out.loc[idx, "residual_order"] = p
    for j, i in enumerate(idx):
        if not shown[j]:
            continue
        needed = cfg.tick * (band / R[j]) ** (1.0 / p[j]) if np.isfinite(p[j]) and p[j] > 0 else 0.0
        out.loc[i, "verdict"] = "unresolved"
        out.loc[i, "resolution"] = (
            f"band {band:g} is below what the step resolves: after the bound {bounds[j]:.4g} s the sampled loop stays in "
            f"|{campaign.spec.signal}| <= {R[j]:.3g} at Ts = {cfg.tick:g} s and {R_f[j]:.3g} at Ts/{r} (a sampling residual "
            f"of order {p[j]:.2f}); deciding this band needs Ts <= {needed:.2g} s"
        )
    return out
