"""Why a run violates its bound: discretisation, saturation, regularisation, numerical
failure, or a real counterexample.

The classification is empirical and uses two facts recorded for every run: the settling
times in the band *ladder* (``band * 10^j``) and the peak ``|u|``. Each violating run
(up to ``spec.explain_max`` of them, in run order) is re-simulated with ``dt`` and ``Ts``
divided by ``spec.refine``:

1. **saturation** -- the actuator is a saturation and the commanded peak ``|u|`` reaches
   its limit (the theorems assume the commanded input is applied);
2. **discretisation** -- the refined run settles within the bound, or the error floor it
   reaches by the bound (the smallest ladder band) shrinks under refinement: the band is
   below what the step allows for this (sign- or fractional-power-based) law; a run that
   looks like 4. or 5. after one refinement is refined once more (``dt / refine^2``), since
   the ladder resolves the floor only to a decade;
3. **numerical failure** -- the run diverged or went non-finite and refinement does not
   rescue it (recorded with the failure time and peak ``|u|``);
4. **regularisation** -- the floor does not shrink with the step and the verified block's
   guarantee reports a regularisation (``Guarantee.regularisation``: boundary layer
   ``eps``, delta floor, tanh ...): the law only guarantees practical convergence to a
   neighbourhood;
5. **counterexample** -- none of the above: the floor does not move with the step and the
   law is exact, so the run contradicts the claimed bound (replay it with ``--replay K``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from ..sim import Status

__all__ = ["explain_violations", "CAUSES"]

CAUSES = ("saturation", "discretisation", "numerical_failure", "regularisation", "counterexample", "unexplained")


def _saturation_limit(actuator) -> np.ndarray | None:
    from ..actuators import Chain, Saturation

    if isinstance(actuator, Saturation):
        return np.asarray(actuator.limit)
    if isinstance(actuator, Chain):
        lims = [_saturation_limit(a) for a in actuator.stages]
        lims = [x for x in lims if x is not None]
        return np.min(np.stack(lims), axis=0) if lims else None
    return None


def explain_violations(campaign, df: pd.DataFrame) -> tuple[pd.Series, pd.Series]:
    """``(cause, explanation)`` for every row of the summary (empty for non-violations)."""
    spec = campaign.spec
    cause = pd.Series([""] * len(df), index=df.index, dtype=object)
    text = pd.Series([""] * len(df), index=df.index, dtype=object)
    viol = df.index[df["verdict"] == "violation"]
    if len(viol) == 0:
        return cause, text
    todo = viol[: spec.explain_max]
    for i in viol[spec.explain_max :]:
        cause[i] = "unexplained"
        text[i] = f"unexplained: only the first {spec.explain_max} violations are analysed (explain_max)"
    if len(todo) == 0:  # explain_max = 0: nothing is re-simulated
        return cause, text
    r = spec.refine
    runs = df.loc[todo, "run"].to_numpy()
    fine, settle_f, status_f = _refined(campaign, runs, r)
    bands = np.asarray(spec.bands)
    limit = _saturation_limit(campaign.base_system.actuator)
    for j, i in enumerate(todo):
        row = df.loc[i]
        bound, tick_f = row["bound"], fine.tick
        floor, floor_f = row["floor"], np.where(settle_f[j] <= bound + tick_f, bands, np.inf).min()
        sf = settle_f[j, 0]
        upeaks = np.asarray([row[c] for c in df.columns if c.startswith("u_peak_")])
        if limit is not None and np.any(upeaks >= np.broadcast_to(limit, upeaks.shape) * (1 - 1e-12)):
            cause[i] = "saturation"
            text[i] = f"saturation: peak |u| = {upeaks.max():.4g} reaches the actuator limit {np.max(limit):.4g}"
        elif status_f[j] == 0 and sf <= bound + tick_f:
            coarse = f"{row['settling']:.4g} s" if np.isfinite(row["settling"]) else "not settled"
            cause[i] = "discretisation"
            text[i] = (
                f"discretisation: with dt/{r} the run settles in band {spec.band:g} at {sf:.4g} s <= bound {bound:.4g} s "
                f"(with dt: {coarse}, status {row['status']})"
            )
        elif row["status"] != "ok":
            cause[i] = "numerical_failure"
            text[i] = (
                f"numerical failure: {row['status']} at t = {row['t_fail']:.4g} s (peak |u| = {row['u_peak']:.3g}); "
                f"with dt/{r}: {Status(int(status_f[j])).label}"
            )
        elif status_f[j] == 0 and floor_f < floor:
            cause[i] = "discretisation"
            text[i] = (
                f"discretisation: band {spec.band:g} is below what dt allows; the band reached by the bound shrinks "
                f"from {floor:g} to {floor_f:g} when dt is divided by {r}"
            )
        elif campaign.regularisation:
            cause[i] = "regularisation"
            text[i] = (
                f"regularisation ({campaign.regularisation}): the error floor {floor:g} by the bound does not shrink "
                f"with dt/{r} ({floor_f:g}); the law converges only to a neighbourhood"
            )
        else:
            cause[i] = "counterexample"
            text[i] = (
                f"counterexample: settles in band {spec.band:g} at {row['settling']:.4g} s > bound {bound:.4g} s, "
                f"floor by the bound {floor:g} (dt) vs {floor_f:g} (dt/{r}); exact law, no saturation"
            )
    # a floor that does not shrink by a decade with dt/r may still shrink with dt/r^2 (the
    # ladder is in decades): refine once more before calling a run a counterexample
    again = [i for i in todo if cause[i] in ("regularisation", "counterexample")]
    if again:
        r2 = r * r
        fine2, settle_2, status_2 = _refined(campaign, df.loc[again, "run"].to_numpy(), r2)
        for j, i in enumerate(again):
            row = df.loc[i]
            bound, tick2 = row["bound"], fine2.tick
            floor2 = np.where(settle_2[j] <= bound + tick2, bands, np.inf).min()
            s2 = settle_2[j, 0]
            if status_2[j] == 0 and (s2 <= bound + tick2 or floor2 < row["floor"]):
                cause[i] = "discretisation"
                what = f"settles in band {spec.band:g} at {s2:.4g} s <= bound {bound:.4g} s" if s2 <= bound + tick2 else (
                    f"the band reached by the bound shrinks from {row['floor']:g} to {floor2:g}")
                text[i] = f"discretisation: with dt/{r} no change, but with dt/{r2} the run {what}"
            else:
                text[i] += f"; nor with dt/{r2} (floor {floor2:g}, status {Status(int(status_2[j])).label})"
    return cause, text


def _refined(campaign, runs, factor: int):
    """Re-simulate ``runs`` with ``dt`` and ``Ts`` divided by ``factor``: ``(config,
    settling (n, bands) from t0, status)``."""
    cfg = campaign.config
    Ts = None if cfg.Ts is None else cfg.Ts / factor
    every = cfg.n_ticks * factor if campaign.spec.signal == "e" else 1
    fine = dataclasses.replace(cfg, dt=cfg.dt / factor, Ts=Ts, save_every=every)
    _, _, res = campaign.simulate_runs(runs, config=fine)
    return fine, campaign.settling_times(res, len(runs), fine), np.asarray(res.status)
