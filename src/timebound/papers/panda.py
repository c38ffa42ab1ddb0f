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

Real limits (claims L1–L3): every file has the case ``torque_limits``, the case ``full`` within
the Panda's documented joint torque limits ``tau_max = (87, 87, 87, 87, 12, 12, 12)`` N m (Franka's
FCI documentation, "Robot and interface specifications"; also the effort limits of
example-robot-data's ``panda.urdf``; see docs/papers/panda.md), applied as
:class:`~timebound.actuators.Saturation` ``clip(u, -tau_max, tau_max)``. The case ``full`` has the
same block with ``+inf`` limits (``clip`` is then the identity, bit for bit), so the ideal and the
limited run of one law are one compiled program run twice: the limits are a run-time array input,
and the reproduction gains no compile.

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

__all__ = ["FILES", "CASES", "LIMITED", "PandaRun", "panda_scenario", "documented_limits", "run_designs", "metrics_row", "limit_metrics", "figure_limits",
           "claim_values", "verify_spec", "reproduce"]

PAPER_ID = "panda"
FILES = ("rftsc", "ftsm_ftdo", "fxtidtc_fxtesdo")
CLAIM_OF = {"rftsc": "P1", "ftsm_ftdo": "P2", "fxtidtc_fxtesdo": "P3"}
#: the ideal-actuator case (claims P1-P3) and the case within the documented torque limits (L1-L3)
LIMITED = "torque_limits"
CASES = ("full", LIMITED)
BAND = 1e-3
#: (settle_after, t_switch, t_on, t_off, t1, RFTSC move duration) of the full and the fast timeline
TIMELINE = {False: (2.0, 4.0, 6.0, 7.0, 10.0, 2.0), True: (1.5, 2.0, 2.5, 3.0, 3.5, 1.5)}


# ----------------------------------------------------------------------------- running
def panda_scenario(file: str, *, fast: bool = False, case: str = "full") -> Scenario:
    """Scenario ``panda/<file>``, case ``case`` (``full``: ideal actuator; ``torque_limits``: within
    the documented torque limits); ``fast`` moves the events to the reduced timeline."""
    if file not in FILES:
        raise ValueError(f"file={file!r}: must be one of {FILES}")
    if case not in CASES:
        raise ValueError(f"case={case!r}: must be one of {CASES}")
    scen = load_scenario(f"{PAPER_ID}/{file}").case(case)
    if not fast:
        return scen
    _, t_switch, t_on, t_off, t1, move = TIMELINE[True]
    data = scen.model_dump()
    data["plant"]["params"]["t_switch"] = t_switch
    data["disturbance"]["params"].update(t_on=t_on, t_off=t_off)
    data["simulation"]["t1"] = t1
    if data["reference"]["type"] == "quintic":
        data["reference"]["params"]["duration"] = move
    return parse_scenario(data, source=f"{PAPER_ID}/{file} case {case} (fast timeline)")


def documented_limits(file: str) -> np.ndarray:
    """``tau_max`` [N m] per joint: the saturation limits of the case ``torque_limits`` of
    ``panda/<file>`` (the scenario file holds the one copy of the documented values)."""
    spec = load_scenario(f"{PAPER_ID}/{file}").case(LIMITED).actuator
    if spec is None or spec.type != "saturation":
        raise ValueError(f"panda/{file} case {LIMITED}: actuator={spec!r}: must be a saturation block")
    return np.asarray(spec.params["limit"], dtype=float)


@dataclasses.dataclass(frozen=True)
class PandaRun:
    file: str
    result: Result
    system: ClosedLoop
    config: SimConfig
    fast: bool
    case: str = "full"

    @property
    def timeline(self) -> tuple[float, ...]:
        return TIMELINE[self.fast]

    @property
    def name(self) -> str:
        """``<file>`` for the ideal case (the runs of claims P1-P3), ``<file>.<case>`` otherwise."""
        return self.file if self.case == "full" else f"{self.file}.{self.case}"


def run_designs(files=FILES, *, fast: bool = False, cases=("full",)) -> dict[str, PandaRun]:
    """Simulate the Panda scenarios ``files``, each in its ``cases``; keyed by :attr:`PandaRun.name`.
    Every file is its own compiled loop (the blocks differ); its cases differ only in the array
    values of the torque limits, so the second case runs the program of the first."""
    for case in cases:
        if case not in CASES:
            raise ValueError(f"cases: {case!r}: must be one of {CASES}")
    runs = {}
    for file in files:
        for case in cases:
            system, x0, cfg = panda_scenario(file, fast=fast, case=case).build()
            run = PandaRun(file, None, system, cfg, fast, case)  # type: ignore[arg-type]
            res = simulate(system, x0, cfg, name=f"{PAPER_ID}.{run.name}")
            res.attrs.update({"paper": PAPER_ID, "scenario": f"{PAPER_ID}/{file}", "case": case, "fast": int(fast)})
            runs[run.name] = dataclasses.replace(run, result=res)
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
    row = {"design": run.name, "dt": cfg.dt, "mode": cfg.mode, "status": res.status, "fast": run.fast}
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


def limit_metrics(run: PandaRun, tau_max) -> dict[str, np.ndarray]:
    """The run against the documented limits ``tau_max`` (per joint):

    * ``tau_max``;
    * ``commanded_peak``: ``max |u_i|`` of the commanded torque over every tick (online);
    * ``applied_peak_grid``: ``max |u_applied,i|`` on the saved grid;
    * ``saturated_fraction_after_settle``: the fraction of the saved samples from the settling
      check time on with ``|u_i| >= tau_max_i`` (commanded ``u``: the applied torque is at the
      limit; for an ideal actuator, the command a real Panda could not give);
    * ``time_at_limit``: the saved samples with ``|u_i| >= tau_max_i`` times the save interval
      (``save_every`` ticks), over the whole run;
    * ``applied_rate_lower_bound``: ``max |u_applied(t_k+1) - u_applied(t_k)| / (t_k+1 - t_k)``
      over consecutive saved samples from the settling check time on [N m/s]: a lower bound on the
      peak rate of the held torque (Franka's torque-rate limit is 1000 N m/s).

    The last four are grid-sampled: one tick in ``save_every``."""
    res, cfg = run.result, run.config
    tau_max = np.asarray(tau_max, dtype=float)
    at = np.abs(res["u"]) >= tau_max
    after = res.time >= run.timeline[0]
    return {
        "tau_max": tau_max,
        "commanded_peak": np.asarray(res.u_peak, dtype=float),
        "applied_peak_grid": np.max(np.abs(res["u_applied"]), axis=0),
        "saturated_fraction_after_settle": np.mean(at[after], axis=0),
        "time_at_limit": np.sum(at, axis=0) * cfg.tick * cfg.save_every,
        "applied_rate_lower_bound": np.max(np.abs(np.diff(res["u_applied"][after], axis=0)), axis=0) / (cfg.tick * cfg.save_every),
    }


def claim_values(runs: dict[str, PandaRun]) -> MetricTable:
    """Per run: the largest joint error after settling (every joint), the last exit from the
    1e-3 rad band, whether the run finished (``run_ok`` = 1), and :func:`limit_metrics` against
    the documented torque limits of its file."""
    table = MetricTable()
    limits = {}
    for name, run in runs.items():
        table.add(name, "max_err_after_settle", max_error_after_settling(run))
        table.add(name, "settle_1e-3_max", np.max(run.result.settling_online[list(run.config.bands).index(BAND)]))
        table.add(name, "run_ok", float(run.result.status == "ok"))
        if run.file not in limits:
            limits[run.file] = documented_limits(run.file)
        for metric, value in limit_metrics(run, limits[run.file]).items():
            table.add(name, metric, value)
        ideal = runs.get(run.file)
        if run.case != "full" and ideal is not None:
            # the same saved grid (one program, one config): max |e_limited - e_ideal| per joint
            table.add(name, "diff_from_ideal", np.max(np.abs(run.result["e"] - ideal.result["e"]), axis=0))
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


def figure_limits(runs: dict[str, PandaRun]):
    """Per law (columns): the largest joint error, ideal vs within the limits (top row), and the
    torque of every joint (one row each): the ideal actuator's torque, the applied torque within
    the limits, and the limits +-tau_max. Torques are the saved samples (one tick in save_every):
    a law that switches at the tick rate (RFTSC's unit-vector term) is aliased, not resolved."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    files = [f for f in FILES if f in runs and f"{f}.{LIMITED}" in runs]
    n = runs[files[0]].result["u"].shape[1]
    fig, axes = plt.subplots(n + 1, len(files), figsize=(5.5 * len(files), 1.9 * (n + 1) + 1.0), sharex="col", squeeze=False)
    for col, file in enumerate(files):
        ideal, lim = runs[file], runs[f"{file}.{LIMITED}"]
        tau_max = documented_limits(file)
        settle = ideal.timeline[0]
        ax = axes[0, col]
        for run, style, label in ((ideal, dict(color="0.45", lw=1.0), "ideal actuator"), (lim, dict(color="C3", lw=0.8, ls="--"), "within tau_max")):
            ax.semilogy(run.result.time, np.maximum(np.max(np.abs(run.result["e"]), axis=1), 1e-9), label=label, **style)
        ax.axhline(BAND, color="k", ls=":", lw=1.0, label="1e-3 rad")
        ax.axvline(settle, color="r", ls=":", lw=0.8, label="settling checked from here")
        ax.set_ylim(1e-8, 1.0)
        ax.set_title(f"panda/{file}")
        ax.set_ylabel("max_i |e_i| [rad]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="x-small")
        for j in range(n):
            ax = axes[j + 1, col]
            ax.plot(ideal.result.time, ideal.result["u"][:, j], color="0.6", lw=0.5, label="ideal actuator")
            ax.plot(lim.result.time, lim.result["u_applied"][:, j], color="C0", lw=0.5, label="applied, within tau_max")
            for sgn in (1.0, -1.0):
                ax.axhline(sgn * tau_max[j], color="C3", ls="--", lw=0.8, label="+-tau_max" if sgn > 0 else None)
            ax.set_ylabel(f"tau_{j + 1} [N m]")
            ax.grid(True, alpha=0.3)
            if j == 0 and col == 0:
                ax.legend(fontsize="x-small", ncol=3)
        axes[-1, col].set_xlabel("time [s]")
    fig.suptitle("Franka Panda: ideal actuator vs the documented joint torque limits (saved samples)")
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- reproduce
def reproduce(out_dir: Path, *, fast: bool = False) -> PaperOutput:
    out_dir = Path(out_dir)
    scenarios = {f: load_scenario(f"{PAPER_ID}/{f}") for f in FILES}
    runs = run_designs(fast=fast, cases=CASES)
    files = [run.result.save(out_dir / f"{name}.nc") for name, run in runs.items()]
    ideal = {f: runs[f] for f in FILES}
    figures = save_figure(_figure_errors(ideal), out_dir / "panda_errors")
    figures += save_figure(figure_limits(runs), out_dir / "panda_limits")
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
        f"Torque limits (claims L1-L3, case {LIMITED}): tau_max = ({', '.join(f'{v:g}' for v in documented_limits(FILES[0]))}) N m "
        "(Franka's FCI documentation, also the effort limits of example-robot-data's panda.urdf; docs/papers/panda.md), "
        "applied as clip(u, -tau_max, tau_max). The ideal case has the same block with +inf limits: the two runs of a law are one "
        "compiled program (the second run's program is 'reused' in the timing table). Saturated fractions and times at the limit are "
        "read on the saved grid; the commanded peak is every tick.",
    ]
    for f in FILES:
        notes += [f"{f}: flag [{fl.tag}] {fl.item}: {fl.note}" for fl in scenarios[f].flags]
    return PaperOutput(values=claim_values(runs), metrics=table, figures=figures, results=files, notes=notes)


PAPER = Paper(PAPER_ID, reproduce, FILES)
