"""Demo reproduction: computed-torque PD on the two-link arm (scenario ``demo/computed_torque``).

Claim D1 is checked against the closed form of a critically damped second-order error
``e(t) = e0 (1 + w t) exp(-w t)``, solved here by root finding (independent of the
simulator); D2 checks the gravity-mismatch offset of the mass-error case.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import scipy.optimize

from .. import metrics
from ..report import MetricTable, PaperOutput, save_figure
from ..scenarios import load_scenario
from ..sim import simulate
from .registry import Paper


def critically_damped_settling(omega: float, band: float) -> float:
    """Last exit of ``(1 + w t) e^{-w t}`` from ``[0, band]`` (unit initial error)."""
    return scipy.optimize.brentq(lambda t: (1 + omega * t) * np.exp(-omega * t) - band, 1e-9, 100.0 / omega)


def reproduce(out_dir: Path, *, fast: bool = False) -> PaperOutput:
    scen = load_scenario("demo/computed_torque")
    rows, figures, files, results = [], [], [], {}
    for case in scen.case_names():
        system, x0, cfg = scen.case(case).build()
        res = simulate(system, x0, cfg, name=case)
        results[case] = res
        files.append(res.save(out_dir / f"{case}.nc"))
        t, e, u = res.time, res["e"], res["u"]
        rows.append(
            {
                "case": case,
                "settle_2pct_j1": metrics.settling_time(t, e[:, 0], 0.02),
                "settle_2pct_j2": metrics.settling_time(t, e[:, 1], 0.02),
                "final_err_j1": metrics.final_abs(t, e)[0],
                "final_err_j2": metrics.final_abs(t, e)[1],
                "peak_u_j1": res.u_peak[0],
                "peak_u_j2": res.u_peak[1],
                "energy": float(np.sum(metrics.control_energy(t, u))),
            }
        )
        figures += save_figure(res.plot(("q", "u"), title=f"demo: {case}"), out_dir / f"{case}")
    table = pd.DataFrame(rows).set_index("case", drop=False)
    values = MetricTable()
    ts = critically_damped_settling(5.0, 0.02)  # omega = sqrt(kp) = 5 rad/s
    exact = table.loc["exact_model"]
    measured = np.array([exact["settle_2pct_j1"], exact["settle_2pct_j2"] - 0.2])  # joint 2 steps at 0.2 s
    values.add("exact_model", "settle_2pct_after_step", measured)
    values.add("exact_model", "closed_form_settling", ts)
    values.add("exact_model", "settle_2pct_abs_error_to_closed_form", np.abs(measured - ts))
    values.add("mass_error", "final_abs_err", table.loc["mass_error"][["final_err_j1", "final_err_j2"]].to_numpy(dtype=float))
    return PaperOutput(values=values, metrics=table.reset_index(drop=True), figures=figures, results=files,
                       notes=[f"flag: {f.item} [{f.tag}] {f.note}" for f in scen.flags])


PAPER = Paper("demo", reproduce)
