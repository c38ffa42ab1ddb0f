"""Replay one run of a campaign alone, with full trajectories (``timebound verify ... --replay K``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..sim import simulate
from ..sim.result import Result
from .campaign import Campaign
from ..guarantee import Guarantee

__all__ = ["replay_run", "Replay"]


@dataclass(frozen=True)
class Replay:
    run: int
    seed: int
    x0: np.ndarray
    result: Result
    bound: Guarantee
    settling: float  # in the verified band, max over outputs, from t0

    def describe(self) -> str:
        b = self.bound
        btxt = f"{b.bound[0]:.6g} s" if b.applicable[0] else b.reasons[0]
        return (
            f"run {self.run} (seed {self.seed}): status {self.result.status}, settling {self.settling:.6g} s, bound {btxt}, "
            f"peak |u| {np.max(self.result.u_peak):.6g}"
        )


def replay_run(campaign: Campaign, run: int, out_dir=None, *, plot: bool = True) -> Replay:
    """Re-simulate run ``run`` from its seed (same initial state, disturbance and gains as
    in the campaign) with every tick saved; write ``replay_<run>.nc`` (and a PNG/PDF plot of
    the error and input) under ``out_dir`` when given."""
    sample = campaign.sample(run)
    system = campaign.system_for(sample)
    cfg = campaign.replay_config
    res = simulate(system, sample.x0, cfg, seed=sample.seed, name=f"{campaign.spec.name}[{run}]")
    res.attrs["verify_campaign"] = campaign.spec.name
    res.attrs["verify_run"] = int(run)
    bound = campaign.guarantee(system, sample.x0[None, :])
    if campaign.spec.signal == "e":
        settling = float(np.max(res.settling_online[0]) - cfg.t0)
    else:
        from .campaign import settling_from_signal

        values = np.asarray(res.signals[campaign.spec.signal])[None]
        settling = float(settling_from_signal(np.asarray(res.time), values, np.asarray(campaign.spec.bands[:1]), cfg)[0, 0])
    rep = Replay(run, sample.seed, sample.x0, res, bound, settling)
    if out_dir is not None:
        out = Path(out_dir)
        res.save(out / f"replay_{run}.nc")
        if plot:
            from ..report.paper_report import save_figure

            shown = ("e", "u") if campaign.spec.signal == "e" else ("e", campaign.spec.signal, "u")
            fig = res.plot(shown, title=rep.describe())
            ax = fig.axes[0]
            ax.axhline(campaign.spec.band, color="k", lw=0.6, ls=":")
            ax.axhline(-campaign.spec.band, color="k", lw=0.6, ls=":")
            if bound.applicable[0]:
                for a in fig.axes:
                    a.axvline(cfg.t0 + bound.bound[0], color="r", lw=0.8, ls="--")
            save_figure(fig, out / f"replay_{run}")
    return rep
