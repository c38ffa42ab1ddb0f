"""Why a run violates its bound: saturation, discretisation, numerical failure,
regularisation, a counterexample -- or a violation whose cause is not established.

A cause is a diagnosis shown beside a violation, never a pass: a violating run is a violation
whatever its cause (:mod:`timebound.verify.verdict`). A cause is named only when the
diagnostic run shows it. Each violating run (up to ``spec.explain_max`` of them, in run
order) is re-simulated with ``dt`` and ``Ts`` divided by ``spec.refine`` (and, when that does
not settle it, by ``spec.refine^2``):

1. **saturation** -- the actuator is a saturation and the commanded peak ``|u|`` reaches
   its limit (the theorems assume the commanded input is applied);
2. **discretisation** -- the refined run (``dt / refine`` or ``dt / refine^2``) settles in the
   band within the bound: the band is below what the step allows for this law;
3. **numerical failure** -- the run diverged or went non-finite and refinement does not
   rescue it (recorded with the failure time and peak ``|u|``);
4. **not_established** -- "violation (cause not established)": the refined runs do not
   settle within the bound, but the error floor they reach by the bound shrinks with the
   step, so neither discretisation nor a counterexample is shown;
5. **regularisation** -- the floor does not shrink with the step and the verified block's
   guarantee reports a regularisation (``Guarantee.regularisation``: boundary layer
   ``eps``, delta floor, tanh ...): the law only guarantees practical convergence to a
   neighbourhood;
6. **counterexample** -- none of the above: the floor does not move with the step and the
   law is exact, so the run contradicts the claimed bound (replay it with ``--replay K``);
7. **not_diagnosed** -- past ``explain_max``: not re-simulated.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from ..sim import Status

__all__ = ["explain_violations", "CAUSES", "CAUSE_LABELS"]

CAUSES = ("saturation", "discretisation", "numerical_failure", "not_established", "regularisation", "counterexample", "not_diagnosed")

# what each cause is called in reports
CAUSE_LABELS = {
    "saturation": "saturation",
    "discretisation": "discretisation",
    "numerical_failure": "numerical failure",
    "not_established": "violation (cause not established)",
    "regularisation": "regularisation",
    "counterexample": "counterexample",
    "not_diagnosed": "not diagnosed (past explain_max)",
}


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
        cause[i] = "not_diagnosed"
        text[i] = f"not diagnosed (past explain_max): only the first {spec.explain_max} violations are re-simulated"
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
            cause[i] = "not_established"
            text[i] = (
                f"violation (cause not established): with dt/{r} the band reached by the bound shrinks from {floor:g} to "
                f"{floor_f:g}, but the run still does not settle in band {spec.band:g} within the bound {bound:.4g} s"
            )
        elif campaign.regularisation:
            cause[i] = "regularisation"
            text[i] = (
                f"regularisation ({campaign.regularisation}): the error floor {floor:g} by the bound does not shrink "
                f"with dt/{r} ({floor_f:g}); the law converges only to a neighbourhood"
            )
        else:
            cause[i] = "counterexample"
            when = (f"settles in band {spec.band:g} at {row['settling']:.4g} s" if np.isfinite(row["settling"])
                    else f"does not settle in band {spec.band:g} by the horizon")
            text[i] = (
                f"counterexample: {when} > bound {bound:.4g} s, "
                f"floor by the bound {floor:g} (dt) vs {floor_f:g} (dt/{r}); exact law, no saturation"
            )
    # a floor that does not shrink by a decade with dt/r may still shrink with dt/r^2 (the
    # ladder is in decades): refine once more before calling a run a counterexample
    again = [i for i in todo if cause[i] in ("not_established", "regularisation", "counterexample")]
    if again:
        r2 = r * r
        fine2, settle_2, status_2 = _refined(campaign, df.loc[again, "run"].to_numpy(), r2)
        for j, i in enumerate(again):
            row = df.loc[i]
            bound, tick2 = row["bound"], fine2.tick
            floor2 = np.where(settle_2[j] <= bound + tick2, bands, np.inf).min()
            s2 = settle_2[j, 0]
            if status_2[j] == 0 and s2 <= bound + tick2:
                cause[i] = "discretisation"
                text[i] = f"discretisation: with dt/{r2} the run settles in band {spec.band:g} at {s2:.4g} s <= bound {bound:.4g} s"
            elif status_2[j] == 0 and floor2 < row["floor"] and cause[i] != "not_established":
                cause[i] = "not_established"
                text[i] = (f"violation (cause not established): with dt/{r2} the band reached by the bound shrinks from "
                           f"{row['floor']:g} to {floor2:g}, but the run still does not settle in band {spec.band:g} within "
                           f"the bound {bound:.4g} s")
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
