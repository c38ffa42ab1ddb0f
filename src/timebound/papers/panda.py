"""The paper designs on a 7-joint arm: Franka Panda scenarios.

Not a paper: the five seeds stop at two joints. This module runs three of their designs on
the Franka Emika Panda (URDF of ``example-robot-data``, dynamics by
:class:`timebound.plants.urdf.UrdfManipulator`: CRBA, RNEA, RBDA §6.2 and Table 5.1):

* ``panda/rftsc`` — RFTSC (17) of Zhao et al. (zhao2010, docs/papers/zhao2010.md), a set-point law: a
  quintic move (0–2 s) then a hold;
* ``panda/ftsm_ftdo`` — integral FTSM (26) + reaching law (28) with the FTDO (21) of Wang
  et al. (wang2024, docs/papers/wang2024.md);
* ``panda/fxtidtc_fxtesdo`` — FxTIDTC (19) with the FxTESDO (6) of Gao et al. (gao2021,
  docs/papers/gao2021.md).

Common to the three: a 2 kg payload picked up at the flange (``panda_link8``) at 4 s
(:class:`~timebound.plants.ParameterSwitch` of two Panda models whose only difference is
the last body's inertia), a nominal model (controller and observer) with every link mass
and inertia at 80 % (``with_mass_scale(0.8)``), a windowed ``2 sin(10 t)`` N m disturbance
on every joint on 6–7 s, 0.1 kg m² armature per joint (flagged), a 10 s horizon. Claims P1–P3
are the acceptance criterion: every joint error below 1e-3 rad after settling (``t >= 2 s``),
through the payload and the window. ``fast=True`` runs a reduced timeline (payload at 2 s,
window 2.5–3 s, 3.5 s horizon, the RFTSC move 1.5 s long, settling checked from 1.5 s).

The scenario files use the built-in blocks plant ``panda``, controller
``fxtidtc_manipulator`` and observer ``fxtesdo_manipulator`` (the n-joint constructors of
gao2021) of :mod:`timebound.scenarios.builtin`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd

from .. import metrics
from ..controllers.inverse_dynamics import FxTIDTC
from ..observers.fxtesdo import FxTESDO
from ..report import MetricTable, PaperOutput, save_figure
from ..scenarios import Scenario, load_scenario, parse_scenario
from ..sim import ClosedLoop, Result, SimConfig, simulate
from ..verify.packaged import panda_fxtidtc_fxtesdo as verify_spec
from .registry import Paper

__all__ = ["FILES", "PandaRun", "panda_scenario", "run_designs", "metrics_row", "claim_values", "verify_spec", "reproduce"]

PAPER_ID = "panda"
FILES = ("rftsc", "ftsm_ftdo", "fxtidtc_fxtesdo")
CLAIM_OF = {"rftsc": "P1", "ftsm_ftdo": "P2", "fxtidtc_fxtesdo": "P3"}
BAND = 1e-3
#: (settle_after, t_switch, t_on, t_off, t1, RFTSC move duration) of the full and the fast timeline
TIMELINE = {False: (2.0, 4.0, 6.0, 7.0, 10.0, 2.0), True: (1.5, 2.0, 2.5, 3.0, 3.5, 1.5)}


# ----------------------------------------------------------------------------- running
def panda_scenario(file: str, *, fast: bool = False) -> Scenario:
    """Scenario ``panda/<file>`` (case ``full``); ``fast`` moves the events to the reduced timeline."""
    if file not in FILES:
        raise ValueError(f"file={file!r}: must be one of {FILES}")
    scen = load_scenario(f"{PAPER_ID}/{file}").case("full")
    if not fast:
        return scen
    _, t_switch, t_on, t_off, t1, move = TIMELINE[True]
    data = scen.model_dump()
    data["plant"]["params"]["t_switch"] = t_switch
    data["disturbance"]["params"].update(t_on=t_on, t_off=t_off)
    data["simulation"]["t1"] = t1
    if data["reference"]["type"] == "quintic":
        data["reference"]["params"]["duration"] = move
    return parse_scenario(data, source=f"{PAPER_ID}/{file} (fast timeline)")


@dataclasses.dataclass(frozen=True)
class PandaRun:
    file: str
    result: Result
    system: ClosedLoop
    config: SimConfig
    fast: bool

    @property
    def timeline(self) -> tuple[float, ...]:
        return TIMELINE[self.fast]


def run_designs(files=FILES, *, fast: bool = False) -> dict[str, PandaRun]:
    """Simulate the Panda scenarios ``files`` (each its own compiled loop: the blocks differ)."""
    runs = {}
    for file in files:
        system, x0, cfg = panda_scenario(file, fast=fast).build()
        res = simulate(system, x0, cfg, name=f"panda.{file}")
        res.attrs.update({"paper": PAPER_ID, "scenario": f"{PAPER_ID}/{file}", "fast": int(fast)})
        runs[file] = PandaRun(file, res, system, cfg, fast)
    return runs


def _window(res: Result, name: str, t0: float, t1: float) -> np.ndarray:
    m = (res.time >= t0) & (res.time < t1 + 1e-12)
    return np.max(np.abs(res[name][m]), axis=0)


def max_error_after_settling(run: PandaRun) -> np.ndarray:
    """``max_{t >= settle_after} |q_i - q_i^d|`` per joint, grid-sampled: on the saved grid
    (one tick in ``save_every``), not at every tick (the report's notes say so)."""
    return _window(run.result, "e", run.timeline[0], np.inf)


def metrics_row(run: PandaRun) -> dict:
    """Settling times (online last exits) in every band, windowed errors, RMS, peaks, energy, chattering."""
    res, cfg = run.result, run.config
    settle, t_switch, t_on, t_off, t1, _ = run.timeline
    t, e, u = res.time, res["e"], res["u"]
    row = {"design": run.file, "dt": cfg.dt, "mode": cfg.mode, "status": res.status, "fast": run.fast}
    for b, band in enumerate(cfg.bands):
        row[f"settle_{band:g}_max"] = float(np.max(res.settling_online[b]))
    after = t >= settle
    windows = {
        "hold": _window(res, "e", settle, t_switch - 1e-9),
        "payload": _window(res, "e", t_switch, t_on - 1e-9),
        "window": _window(res, "e", t_on, t_off),
        "after": _window(res, "e", t_off + 1e-9, t1),
    }
    energy = metrics.control_energy(t, u)
    chat = metrics.chattering_index(t, u)
    for j in range(e.shape[1]):
        row[f"settle_1e-3_j{j + 1}"] = float(res.settling_online[list(cfg.bands).index(BAND), j])
        for name, w in windows.items():
            row[f"max_err_{name}_j{j + 1}"] = float(w[j])
        row[f"rms_err_after_settle_j{j + 1}"] = float(np.sqrt(np.mean(e[after, j] ** 2)))
        row[f"iae_j{j + 1}"] = float(metrics.iae(t, e)[j])
        row[f"peak_u_j{j + 1}"] = float(res.u_peak[j])
        row[f"energy_j{j + 1}"] = float(energy[j])
        row[f"chattering_j{j + 1}"] = float(np.atleast_1d(chat)[j])
    return row


def claim_values(runs: dict[str, PandaRun]) -> MetricTable:
    """Per design: the largest joint error after settling (every joint), the last exit from the
    1e-3 rad band, and whether the run finished (``run_ok`` = 1)."""
    table = MetricTable()
    for file, run in runs.items():
        table.add(file, "max_err_after_settle", max_error_after_settling(run))
        table.add(file, "settle_1e-3_max", np.max(run.result.settling_online[list(run.config.bands).index(BAND)]))
        table.add(file, "run_ok", float(run.result.status == "ok"))
    return table


# ----------------------------------------------------------------------------- verify
def run_verify_campaign(out_dir: Path, *, fast: bool = False) -> pd.DataFrame:
    from ..verify import Campaign, run_verify

    camp = Campaign.from_spec(verify_spec(fast=fast))
    return run_verify(camp, Path(out_dir), progress=False).summary


# ----------------------------------------------------------------------------- figures
def _figure_errors(runs: dict[str, PandaRun]):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(runs), figsize=(6.0 * len(runs), 7.0), sharex=True, squeeze=False)
    for col, (file, run) in enumerate(runs.items()):
        res = run.result
        settle, t_switch, t_on, t_off, _, _ = run.timeline
        ax = axes[0, col]
        for j in range(res["e"].shape[1]):
            ax.semilogy(res.time, np.maximum(np.abs(res["e"][:, j]), 1e-9), lw=0.8, label=f"joint {j + 1}")
        ax.axhline(BAND, color="k", ls="--", lw=1.0, label="1e-3 rad")
        for k, tt in enumerate((t_switch, t_on, t_off)):
            ax.axvline(tt, color="grey", ls=":", lw=0.8, label="payload switch, disturbance window" if k == 0 else None)
        ax.axvline(settle, color="r", ls=":", lw=1.0, label="settling checked from here")
        ax.set_ylim(1e-8, 1.0)
        ax.set_title(f"panda/{file}")
        ax.set_ylabel("|q - q_d| [rad]")
        ax.grid(True, which="both", alpha=0.3)
        if col == 0:
            ax.legend(fontsize="x-small", ncol=2)
        ax = axes[1, col]
        for j in range(res["u"].shape[1]):
            ax.plot(res.time, res["u"][:, j], lw=0.6)
        ax.set_ylabel("torque [N m]")
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
    fig.suptitle("Franka Panda: tracking errors and torques")
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- reproduce
def reproduce(out_dir: Path, *, fast: bool = False) -> PaperOutput:
    out_dir = Path(out_dir)
    scenarios = {f: load_scenario(f"{PAPER_ID}/{f}") for f in FILES}
    runs = run_designs(fast=fast)
    files = [run.result.save(out_dir / f"{file}.nc") for file, run in runs.items()]
    figures = save_figure(_figure_errors(runs), out_dir / "panda_errors")
    table = pd.DataFrame([metrics_row(run) for run in runs.values()])
    summary = run_verify_campaign(out_dir / "verify", fast=fast)
    ts = summary["settling"].to_numpy(dtype=float)
    settle, t_switch, t_on, t_off, t1, move = TIMELINE[fast]
    notes = [
        f"Timeline{' (fast)' if fast else ''}: payload 2 kg at panda_link8 from {t_switch:g} s, 2 sin(10 t) N m on every joint "
        f"on {t_on:g}-{t_off:g} s, horizon {t1:g} s; claims check max |e| from {settle:g} s on; RFTSC move {move:g} s.",
        "Nominal model (controllers and observers): every link mass and rotational inertia at 80 % (with_mass_scale(0.8)), "
        "armature kept; the plant has 0.1 kg m^2 armature per joint (flagged GUESS).",
        f"verify campaign {verify_spec(fast=fast).name}: {len(summary)} runs, settling time (1e-3 rad) "
        f"from {np.nanmin(ts):.3f} to {np.nanmax(ts):.3f} s over ||e(0)|| from 1e-2 to 10 times the nominal error.",
        "Window maxima of |e| (the claims' max |e| from the settle time on, and the hold / payload / window / after columns) are "
        "grid-sampled: read on the saved grid ("
        + ", ".join(f"{r.file}: every {r.config.save_every} ticks of {r.config.tick:g} s" for r in runs.values())
        + "), not at every tick; settling times and peak torques are every tick.",
    ]
    for f in FILES:
        notes += [f"{f}: flag [{fl.tag}] {fl.item}: {fl.note}" for fl in scenarios[f].flags]
    return PaperOutput(values=claim_values(runs), metrics=table, figures=figures, results=files, notes=notes)


PAPER = Paper(PAPER_ID, reproduce, FILES)
