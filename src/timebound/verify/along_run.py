"""Hypotheses on the state along the trajectory, decided on the recorded run.

Some hypotheses of a theorem are conditions on the whole trajectory, not on the initial state:
(A3) of Zhao et al. (zhao2010, Theorem 2) bounds the lumped uncertainty
``||rho(q, q', q'')|| <= b0 + b1 ||q|| + b2 ||q'||^2`` along the motion. Before a run such a
hypothesis can only be checked where it is implied by what is known (the exact model and
``sup ||w|| <= b0``); elsewhere the block marks it ``along_run``
(:class:`~timebound.guarantee.Hypothesis`) and it fails a priori. A run whose only failing
hypotheses are of that kind (:attr:`~timebound.guarantee.Guarantee.pending_along_run`) is
simulated with its trajectory saved, the block decides them on it
(``hypotheses_along_run``), and the bound applies to the run exactly when they hold at every
saved sample (:meth:`~timebound.guarantee.Guarantee.with_run_checks`). So verify checks the
bound on the runs that satisfy the theorem's hypotheses, falsify searches among them for a
run whose bound still fails, and a run where a hypothesis fails reports the time it first
fails.

The trajectory is saved every ``save_every`` ticks, with ``save_every`` the smallest divisor
of the number of ticks that keeps at most :data:`MAX_SAMPLES` samples per run (every tick
for horizons up to that many ticks); the hypothesis is checked at those samples.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import walltime
from ..guarantee import Guarantee, Hypothesis
from .providers import context_for, guarantee_block

__all__ = ["MAX_SAMPLES", "along_run_config", "simulate_and_bound"]

MAX_SAMPLES = 4000


def along_run_config(cfg):
    """``cfg`` saving every ``k``-th tick, ``k`` the smallest divisor of ``n_ticks`` with
    ``n_ticks / k <= MAX_SAMPLES`` (or ``cfg`` itself when it already saves more often)."""
    n = cfg.n_ticks
    every = next(k for k in range(1, n + 1) if n % k == 0 and n // k <= MAX_SAMPLES)
    return cfg if cfg.save_every <= every else dataclasses.replace(cfg, save_every=every)


def _merge(parts: list[tuple[Hypothesis, ...]]) -> tuple[Hypothesis, ...]:
    names = [h.name for h in parts[0]]
    out = []
    for name in names:
        hs = [next(h for h in p if h.name == name) for p in parts]
        out.append(Hypothesis(name, np.concatenate([h.holds for h in hs]), tuple(d for h in hs for d in h.detail), True))
    return tuple(out)


def _decided(campaign, samples, res, n: int) -> tuple[Hypothesis, ...]:
    """The verified block's ``hypotheses_along_run`` on the first ``n`` runs of ``res``."""
    spec, cfg = campaign.spec, campaign.config
    time = np.asarray(res.time)
    signals = {k: np.asarray(v)[:n] for k, v in res.signals.items()}

    def of(system, sl):
        block = guarantee_block(system, spec.bound.block)
        method = getattr(block, "hypotheses_along_run", None)
        if method is None:
            return ()
        ctx = context_for(system, cfg.t0, cfg.t1, spec.band, spec.signal, declared=spec.context)
        return tuple(method(time, {k: v[sl] for k, v in signals.items()}, ctx))

    if not campaign.vary:
        return of(campaign.template, slice(0, n))
    parts = [of(campaign.system_for(samples[i]), slice(i, i + 1)) for i in range(n)]
    return _merge(parts) if parts and parts[0] else ()


def simulate_and_bound(view, runs, pad_to: int | None = None):
    """Simulate ``runs`` of ``view`` (a campaign, or falsify's view of given candidates with
    its ``assume``) and bound them: ``(samples, x0s, result, Guarantee)``. Runs whose bound
    waits on ``along_run`` hypotheses are simulated with their trajectory saved
    (:func:`along_run_config`) and those hypotheses decided on it."""
    campaign = getattr(view, "campaign", view)
    assume = tuple(getattr(view, "assume", ()))
    samples = [view.sample(int(k)) for k in runs]
    x0s = np.stack([s.x0 for s in samples])
    with walltime.timed("bounds"):
        raw: Guarantee = campaign.bounds_for(samples, x0s)
    if campaign.spec.bound.kind != "auto" or not raw.pending_along_run.any():
        x0s, res = view.simulate_samples(samples, pad_to=pad_to)
        return samples, x0s, res, raw.assuming(assume)
    x0s, res = view.simulate_samples(samples, config=along_run_config(view.config), pad_to=pad_to)
    with walltime.timed("bounds"):
        decided = raw.with_run_checks(_decided(campaign, samples, res, len(samples)))
    return samples, x0s, res, decided.assuming(assume)
