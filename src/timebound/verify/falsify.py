"""``timebound falsify``: search for the worst case of a verify campaign instead of sampling it.

A verify campaign (:class:`~timebound.verify.Campaign`) samples initial states, disturbances
and gains from its spec's distribution. The falsifier searches the *same space* for the run
that is furthest from satisfying the campaign's property, with an optimiser:

* the **search space** (:class:`SearchSpace`) is the unit cube ``[0, 1]^d`` mapped onto what
  the spec samples: the initial-state box / ball / radius range (radius and direction), the
  bounded multisines' frequencies, phases and weights (scaled so that ``|w| <= amplitude``
  and ``|w'| <= rate`` hold exactly as in :func:`~timebound.verify.sampling.sample_run`), the
  constant bias, and the gain factors;
* the **robustness score** of a run is ``settling / bound`` (a violation iff verify's verdict
  is ``violation``, i.e. ``score > 1`` up to one tick, or the run failed); a run that has not
  settled by the horizon scores ``horizon / bound`` plus the decades between its final error
  and the band (divided by the ladder length), a failed run ``horizon / bound + 1``, and a run
  the bound does not cover ``-1`` (never a counterexample);
* the **searchers** (:mod:`timebound.verify.searchers`): ``"portfolio"`` (the default: a
  Sobol and boundary-point design, then IPOP-CMA-ES with half of every batch on exploration),
  ``"cmaes"`` (IPOP-CMA-ES: restarts with a doubled population), ``"sobol"``, ``"uniform"``
  (i.i.d. uniform draws on the cube, the baseline) and ``"gradient"`` (multi-start projected
  gradient ascent on a smooth surrogate, ``jax.grad`` through the XLA simulation: the soft time
  outside the band ``tick * sum_k sigmoid((log10 |e_k| - log10 band) / tau)`` over the bound,
  the bound's derivative by central differences of the guarantee); one batch of ``batch``
  candidates is one compiled simulation batch;
* with ``edge`` (default, not for ``uniform`` and ``sobol``), a candidate the bound does not cover is moved
  to the edge of the covered set by bisection on the guarantee alone (:func:`edge_project`; a
  barrier's admissible set, a gain condition): theorems are most fragile there;
* every evaluation batch is a table of verify's columns (:meth:`Campaign.table`: settling,
  bound, verdict, floor, peak ``|u|`` ...) computed by one of verify's executors (in-process or
  Ray; the gradient searcher runs in-process since it needs the gradients), plus the
  candidate's id, seed, generation, score and cube coordinates ``u_j`` -- so
  :func:`replay_candidate` (``timebound falsify ... --replay K``) re-simulates it exactly;
* the output folder holds one chunk per generation, with verify's fingerprint/checksum
  metadata and folder lock (:mod:`timebound.verify.runner`): an interrupted search resumes by
  re-running the deterministic searcher and checking each stored generation against what it
  asks (a mismatch is recomputed from there on), then ``results.parquet``, ``report.md``
  (:mod:`timebound.verify.falsify_report`: candidates with an applicable bound, best score,
  the verdict of :func:`~timebound.verify.verdict.judge` -- any violation found is
  ``violated``, whatever its diagnosed cause; no candidate with an applicable bound is
  ``vacuous``, with the hypotheses that failed for every candidate -- the counterexample with
  its diagnosed cause and replay command, the statistical statement of the uniform draws) and
  ``convergence.png``. The command line is :mod:`timebound.cli.falsify`.

``assume`` names hypotheses of the verified block's theorem that the claim under test skips
(:meth:`~timebound.guarantee.Guarantee.assuming`): a paper's bound used where one of its
conditions fails (zhao2010 (A3) at the set-point, auv2019 (12) with ``eta < sup |D'|``).
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from ..outputs import claim_manifest, remove_stale_tmp
from ..guarantee import Guarantee
from .campaign import Campaign, _get_path
from .executors import AbstractExecutor, InProcessExecutor
from .runner import VerifyError, _write_chunk, _write_parquet, _write_text, check_chunk, chunk_path, folder_lock
from .sampling import RunSample, run_seed
from .searchers import (
    SEARCHERS,
    CMAESSearcher,
    FalsifySettings,
    GradientSearcher,
    PortfolioSearcher,
    SobolSearcher,
    UniformSearcher,
    make_searcher,
)
from .falsify_report import convergence_figure, report_text
from .verdict import VerdictReport, hypotheses_failing_everywhere, judge

__all__ = [
    "FalsifySettings",
    "SearchSpace",
    "FalsifyOutcome",
    "run_falsify",
    "replay_candidate",
    "score_table",
    "SEARCHERS",
    "CMAESSearcher",
    "GradientSearcher",
    "PortfolioSearcher",
    "SobolSearcher",
    "UniformSearcher",
]

# ------------------------------------------------------------------ the search space


class SearchSpace:
    """The unit cube ``[0, 1]^d`` mapped onto what campaign ``campaign`` samples (see the
    module docstring); ``names`` says what each coordinate is."""

    def __init__(self, campaign: Campaign):
        self.campaign = campaign
        spec = campaign.spec
        ini, dist = spec.initial, spec.disturbance
        self.m = int(campaign.components.size)
        names: list[str] = []
        if ini.kind == "box":
            names += [f"x0[{int(c)}]" for c in campaign.components]
        elif ini.kind in ("ball", "log_radii"):
            names += ["radius"] + ([f"direction[{int(c)}]" for c in campaign.components] if self.m > 1 else ["sign"])
        self.n_init = len(names)
        self.n_inputs = campaign.n_inputs
        if dist.kind == "constant":
            names += [f"bias[{i}]" for i in range(self.n_inputs)]
        elif dist.kind == "multisine":
            k = dist.n_tones
            for what in ("omega", "phase", "weight"):
                names += [f"{what}[{i},{j}]" for i in range(self.n_inputs) for j in range(k)]
        self.n_dist = len(names) - self.n_init
        names += [f"gain:{g.path}" for g in spec.gains]
        self.names = tuple(names)
        if not names:
            raise VerifyError(
                f"campaign {spec.name!r} samples nothing (initial 'nominal', no sampled disturbance, no gains): nothing to search"
            )
        self.radii = None
        if ini.kind == "log_radii":
            self.radii = (float(campaign.radii.min()), float(campaign.radii.max()))
        self._amp = self._rate = None
        if dist.kind in ("constant", "multisine"):
            from .sampling import _channel_vec

            self._amp = _channel_vec("disturbance.amplitude", dist.amplitude, self.n_inputs)
            if dist.kind == "multisine":
                self._rate = _channel_vec("disturbance.rate", dist.rate, self.n_inputs)

    @property
    def dim(self) -> int:
        return len(self.names)

    def parts(self, u, xp=np):
        """``(x0, disturbance fields or None, gain factors)`` of cube point ``u`` (``xp`` is
        NumPy or ``jax.numpy``; the JAX form is differentiable in ``u``)."""
        c = self.campaign
        spec = c.spec
        ini, dist = spec.initial, spec.disturbance
        comps = np.asarray(c.components)
        x0 = xp.asarray(c.center, dtype=float) if ini.kind != "nominal" else xp.asarray(c.nominal_x0, dtype=float)
        ui = u[: self.n_init]
        if ini.kind == "box":
            from .sampling import _channel_vec

            hw = _channel_vec("initial.half_width", ini.half_width, self.m)
            dx = (2.0 * ui - 1.0) * hw
        elif ini.kind in ("ball", "log_radii"):
            if ini.kind == "ball":
                r = ini.radius * ui[0]
            else:
                lo, hi = np.log(self.radii[0]), np.log(self.radii[1])
                r = xp.exp(lo + ui[0] * (hi - lo))
            v = 2.0 * ui[1:] - 1.0
            if self.m == 1:
                direction = xp.where(v >= 0, 1.0, -1.0)
            else:
                direction = v / xp.sqrt(xp.sum(v * v) + 1e-300)
            dx = r * direction
        else:
            dx = None
        if dx is not None:
            if xp is np:
                x0 = np.array(x0)
                x0[comps] += dx
            else:
                x0 = x0.at[comps].add(dx)
        fields = None
        ud = u[self.n_init : self.n_init + self.n_dist]
        n = self.n_inputs
        if dist.kind == "constant":
            z = xp.zeros((n, dist.n_tones))
            fields = {"amplitudes": z, "omegas": z, "phases": z, "offset": (2.0 * ud - 1.0) * self._amp}
        elif dist.kind == "multisine":
            k = dist.n_tones
            lo, hi = np.log(dist.omega_min), np.log(dist.omega_max)
            omegas = xp.exp(lo + ud[: n * k].reshape(n, k) * (hi - lo))
            phases = 2 * np.pi * ud[n * k : 2 * n * k].reshape(n, k)
            weights = ud[2 * n * k :].reshape(n, k) + 1e-12
            wsum = weights.sum(axis=1)
            rsum = (weights * omegas).sum(axis=1)
            scale = xp.minimum(self._amp / wsum, self._rate / rsum)
            fields = {"amplitudes": weights * scale[:, None], "omegas": omegas, "phases": phases, "offset": xp.zeros(n)}
        ug = u[self.n_init + self.n_dist :]
        factors = []
        for j, g in enumerate(spec.gains):
            if g.log:
                factors.append(xp.exp(np.log(g.low) + ug[j] * (np.log(g.high) - np.log(g.low))))
            else:
                factors.append(g.low + ug[j] * (g.high - g.low))
        return x0, fields, factors

    def sample(self, u, candidate: int, seed: int) -> RunSample:
        """The :class:`RunSample` of cube point ``u`` as candidate ``candidate``."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        x0, fields, factors = self.parts(u)
        return RunSample(int(candidate), int(seed), np.asarray(x0, dtype=float), -1, fields, tuple(float(f) for f in factors))

    def system_jax(self, u):
        """``(closed loop, x0)`` of cube point ``u`` with JAX arrays (for ``jax.grad``)."""
        c = self.campaign
        x0, fields, factors = self.parts(u, jnp)
        gains = [jnp.asarray(_get_path(c.template, g.path)) * f for g, f in zip(c.spec.gains, factors)]
        return c._apply(c.template, fields, gains), x0


# ------------------------------------------------------------------ candidates as a campaign


class CandidateBatch:
    """A campaign whose runs are given candidates (not seeded draws): ``sample(run)`` returns
    the candidate, so verify's table, explanation (:func:`~timebound.verify.explain.explain_violations`)
    and replay (:func:`~timebound.verify.replay_run`) work on them unchanged. ``assume``
    applies :meth:`Guarantee.assuming` to every bound. Executors call :meth:`run_chunk`."""

    from_scenario = False  # Ray workers receive it pickled

    def __init__(self, campaign: Campaign, samples: list[RunSample], assume=(), chunk_size: int | None = None, generation: int = 0):
        self.campaign = campaign
        self.samples = {s.run: s for s in samples}
        self.order = [s.run for s in samples]
        self.assume = tuple(assume)
        self.chunk_size = chunk_size or max(1, len(samples))
        self.generation = generation

    def __getattr__(self, name):  # spec, config, replay_config, base_system, regularisation, settling_times ...
        if name in ("campaign", "samples", "order", "assume", "chunk_size", "generation"):
            raise AttributeError(name)
        return getattr(self.campaign, name)

    def sample(self, run: int) -> RunSample:
        if run not in self.samples:
            raise ValueError(f"candidate {run!r}: not in this batch (candidates {self.order[0]}..{self.order[-1]})")
        return self.samples[run]

    def guarantee(self, system, x0s) -> Guarantee:
        return self.campaign.guarantee(system, x0s).assuming(self.assume)

    def bounds_for(self, samples, x0s) -> Guarantee:
        return self.campaign.bounds_for(samples, x0s).assuming(self.assume)

    def simulate_runs(self, runs, config=None, pad_to=None):
        samples = [self.sample(int(k)) for k in runs]
        return (samples, *self.campaign.simulate_samples(samples, config, pad_to))

    def simulate_samples(self, samples, config=None, pad_to=None):
        return self.campaign.simulate_samples(samples, config, pad_to)

    @property
    def n_chunks(self) -> int:
        return -(-len(self.order) // self.chunk_size)

    def chunk_runs(self, chunk: int) -> np.ndarray:
        return np.asarray(self.order[chunk * self.chunk_size : (chunk + 1) * self.chunk_size])

    def run_chunk(self, chunk: int) -> pd.DataFrame:
        from .along_run import simulate_and_bound

        samples, x0s, res, bounds = simulate_and_bound(self, self.chunk_runs(chunk), pad_to=self.chunk_size)
        return self.campaign.table(samples, x0s, res, bounds, self.generation)


def score_table(campaign: Campaign, df: pd.DataFrame) -> np.ndarray:
    """The robustness score of every row of a verify table (see the module docstring)."""
    cfg = campaign.config
    horizon = cfg.t1 - cfg.t0
    bound = df["bound"].to_numpy(float)
    app = df["bound_applicable"].to_numpy(bool) & np.isfinite(bound) & (bound > 0)
    safe_b = np.where(app, bound, 1.0)
    settling = df["settling"].to_numpy(float)
    ok = (df["status"] == "ok").to_numpy()
    fin = np.isfinite(settling)
    final = np.maximum(df["final_err"].to_numpy(float), campaign.spec.band)
    decades = np.log10(np.where(np.isfinite(final), final, campaign.spec.band * 10.0**campaign.spec.ladder) / campaign.spec.band)
    unsettled = horizon / safe_b + decades / campaign.spec.ladder
    score = np.where(~ok, horizon / safe_b + 1.0, np.where(fin, settling / safe_b, unsettled))
    return np.where(app, score, -1.0)


def edge_project(space: SearchSpace, assume, U: np.ndarray, anchor: np.ndarray | None, steps: int = 48):
    """Move every cube point of ``U`` that the bound does not cover onto the edge of the set it
    covers: bisection on the segment from ``anchor`` (a covered point) by the guarantee alone
    (NumPy, no simulation), returning the last covered point (within ``2^-steps`` of the
    segment). Theorems are most fragile at the edge of their hypotheses (a barrier's admissible
    set, a gain condition), and a point the bound does not cover can never be a counterexample.
    Returns ``(U', moved indices)``; points that are covered, or all of ``U`` when there is no
    anchor, are unchanged."""
    c = space.campaign

    def covered(P):
        samples = [space.sample(p, 0, 0) for p in P]
        g = c.bounds_for(samples, np.stack([x.x0 for x in samples])).assuming(assume)
        return np.asarray(g.applicable, bool)

    U = np.array(U, dtype=float)
    out = ~covered(U)
    if anchor is None or not out.any():
        return U, np.zeros(0, int)
    idx = np.nonzero(out)[0]
    lo = np.zeros(idx.size)  # fraction along anchor -> U[i]: lo covered, hi not
    hi = np.ones(idx.size)
    A = np.asarray(anchor, dtype=float)[None, :]
    D = U[idx] - A
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        ok = covered(A + mid[:, None] * D)
        lo = np.where(ok, mid, lo)
        hi = np.where(ok, hi, mid)
    U[idx] = A + lo[:, None] * D
    return U, idx


# ------------------------------------------------------------------ the surrogate's gradient


def _surrogate_fn(space: SearchSpace, cfg, tau: float):
    """``u -> (soft time outside the band, raw run)`` for one candidate, differentiable."""
    from ..sim import run_raw

    band = space.campaign.spec.band
    lb = np.log10(band)

    def f(u):
        system, x0 = space.system_jax(u)
        raw = run_raw(system, x0, cfg)
        e = raw["signals"]["e"]  # (T, ny)
        a = jnp.max(jnp.abs(e), axis=-1)
        z = (jnp.log10(jnp.maximum(a, 1e-300)) - lb) / tau
        # exactly zero (no cotangent) far inside the band: the chattering tail stays out of the gradient
        s = jnp.where(z > -30.0, jax.nn.sigmoid(jnp.where(z > -30.0, z, 0.0)), 0.0)
        soft = cfg.tick * jnp.sum(s[:-1])
        return soft, raw

    return f


class _GradientEvaluator:
    """One compiled ``vmap(value_and_grad)`` batch: the runs (verify's table from the same
    simulation) and the gradient of ``soft time / bound`` (bound derivative by central
    differences of the guarantee)."""

    def __init__(self, space: SearchSpace, cand_assume, tau: float):
        import dataclasses

        self.space = space
        c = space.campaign
        self.cfg = dataclasses.replace(c.config, save_every=1)
        f = _surrogate_fn(space, self.cfg, tau)
        self._vg = jax.jit(jax.vmap(jax.value_and_grad(f, has_aux=True)))
        self.assume = cand_assume

    def bounds(self, U: np.ndarray) -> np.ndarray:
        c, sp = self.space.campaign, self.space
        samples = [sp.sample(u, 0, 0) for u in U]
        g = c.bounds_for(samples, np.stack([s.x0 for s in samples])).assuming(self.assume)
        return np.where(g.applicable, g.bound, np.nan)

    def __call__(self, batch: CandidateBatch, U: np.ndarray):
        from ..sim.result import BatchResult

        c = self.space.campaign
        (soft, raw), gsoft = self._vg(jnp.asarray(U))
        raw = jax.device_get(raw)
        samples = [batch.sample(int(k)) for k in batch.order]
        x0s = np.stack([s.x0 for s in samples])
        res = BatchResult.from_raw(raw, c.batch_system(samples), self.cfg, name=c.spec.name)
        bounds = batch.bounds_for(samples, x0s)
        table = c.table(samples, x0s, res, bounds, batch.generation)
        b = np.where(bounds.applicable, bounds.bound, np.nan)
        h = 1e-5
        db = np.zeros_like(U)
        for j in range(U.shape[1]):  # central differences of the (numpy) bound
            up, dn = np.clip(U.copy(), 0, 1), np.clip(U.copy(), 0, 1)
            up[:, j] = np.minimum(U[:, j] + h, 1.0)
            dn[:, j] = np.maximum(U[:, j] - h, 0.0)
            width = up[:, j] - dn[:, j]
            db[:, j] = (self.bounds(up) - self.bounds(dn)) / np.where(width > 0, width, 1.0)
        soft, gsoft = np.asarray(soft), np.asarray(gsoft)
        grad = (gsoft * b[:, None] - soft[:, None] * db) / (b[:, None] ** 2)
        return table, grad


# ------------------------------------------------------------------ the driver


@dataclass(frozen=True)
class FalsifyOutcome:
    """What a search found: every candidate's row (``results``), the best one, the
    counterexample (the violating candidate with the largest score, or None) and the verdict
    (:func:`~timebound.verify.verdict.judge`: a found violation is ``violated``, a search where
    no candidate had an applicable bound is ``vacuous``)."""

    out_dir: Path
    results: pd.DataFrame
    best: pd.Series
    sims_used: int
    sims_to_counterexample: int | None  # candidates evaluated up to the first violation (sequential order)
    counterexample: pd.Series | None
    generations_computed: int
    generations_reused: int
    wall_s: float
    verdict: VerdictReport | None = None
    replay_hint: str = ""

    @property
    def found(self) -> bool:
        return self.counterexample is not None

    @property
    def exit_code(self) -> int:
        return self.verdict.exit_code


def _manifest(campaign: Campaign, settings: FalsifySettings, space: SearchSpace) -> dict:
    import hashlib

    from .._version import __version__

    fp = hashlib.sha256((campaign.fingerprint() + settings.fingerprint()).encode()).hexdigest()
    return {
        "kind": "falsify",
        "name": campaign.spec.name,
        "fingerprint": fp,
        "campaign": campaign.spec.model_dump(mode="json"),
        "settings": settings.model_dump(mode="json"),
        "space": list(space.names),
        "timebound_version": __version__,
    }


def _candidate_seed(settings: FalsifySettings, cid: int) -> int:
    return run_seed(settings.seed, cid)


def run_falsify(
    campaign: Campaign,
    out_dir,
    settings: FalsifySettings | None = None,
    *,
    executor: AbstractExecutor | None = None,
    fresh: bool = False,
    max_generations: int | None = None,
    progress=None,
    replay_hint: str | None = None,
) -> FalsifyOutcome | None:
    """Search ``campaign``'s space for its worst case into ``out_dir`` (resuming what is there);
    returns the outcome, or ``None`` when ``max_generations`` stopped it early (for staged runs
    and tests). ``progress(generation, sims, best)`` is called after every batch;
    ``replay_hint`` (a command with ``{K}`` for the candidate) is what the report prints to
    replay the counterexample."""
    settings = settings or FalsifySettings()
    out = Path(out_dir)
    with folder_lock(out):
        return _falsify_locked(campaign, out, settings, executor, fresh, max_generations, progress, replay_hint)


def _prepare_folder(campaign, out: Path, settings, space, fresh: bool) -> str:
    """Clear (``fresh``) and claim the output folder; returns the search's fingerprint."""
    if fresh and out.exists():
        shutil.rmtree(out / "chunks", ignore_errors=True)
        for f in ("manifest.json", "results.parquet", "report.md", "timings.json", "convergence.png", "convergence.pdf"):
            (out / f).unlink(missing_ok=True)
    remove_stale_tmp(out)
    remove_stale_tmp(out / "chunks")
    manifest = _manifest(campaign, settings, space)
    claim_manifest(out / "manifest.json", manifest, VerifyError, fsync=True,
                   mismatch=lambda old: f"{out} holds a different campaign or search ({old.get('name')!r}); "
                                        f"use another --out, or --fresh to discard it")
    return manifest["fingerprint"]


class _Evaluator:
    """One batch of cube points -> verify's table plus score and cube columns, from the stored
    chunk when it is the one asked for (resume), else computed and stored."""

    def __init__(self, campaign, space, settings, executor, out: Path, fp: str):
        self.campaign, self.space, self.s, self.out, self.fp = campaign, space, settings, out, fp
        self.executor = executor or InProcessExecutor()
        self.grad_eval = _GradientEvaluator(space, settings.assume, settings.tau) if settings.searcher == "gradient" else None
        self.ucols = [f"u_{j}" for j in range(space.dim)]
        self.stale = False  # once a stored generation does not match, every later one is recomputed
        self.computed = self.reused = 0

    def __call__(self, U: np.ndarray, used: int, gen: int) -> pd.DataFrame:
        s, space = self.s, self.space
        cids = list(range(used, used + s.batch))
        samples = [space.sample(U[i], cids[i], _candidate_seed(s, cids[i])) for i in range(s.batch)]
        batch = CandidateBatch(self.campaign, samples, s.assume, generation=gen)
        expected = {"campaign": self.fp, "chunk": gen, "runs": cids, "seeds": [x.seed for x in samples]}
        path = chunk_path(self.out, gen)
        if path.exists() and not self.stale:
            df, reason = check_chunk(path, expected)
            if reason is None and np.array_equal(df[self.ucols].to_numpy(), U):
                self.reused += 1
                return df
            self.stale = True
        path.unlink(missing_ok=True)
        if self.grad_eval is not None:
            table, grads = self.grad_eval(batch, U)
            for j in range(space.dim):
                table[f"grad_{j}"] = grads[:, j]
        else:
            parts = dict(self.executor.map_chunks(batch, range(batch.n_chunks)))
            table = pd.concat([parts[c] for c in sorted(parts)], ignore_index=True)
        table = table.rename(columns={"chunk": "generation"})
        table.insert(2, "searcher", s.searcher)
        table["score"] = score_table(self.campaign, table)
        for j, c in enumerate(self.ucols):
            table[c] = U[:, j]
        _write_chunk(table, path, expected)
        self.computed += 1
        return table


def _search(campaign, space, settings, evaluate: _Evaluator, max_generations, progress):
    """The ask/evaluate/tell loop; returns the evaluated tables, or None when stopped by
    ``max_generations``."""
    searcher = make_searcher(space.dim, settings)
    tables, used, gen, found = [], 0, 0, False
    anchor, best_score = None, -np.inf  # the best covered candidate so far (edge projection)
    while used < settings.budget and not (found and settings.stop_on_violation):
        if max_generations is not None and evaluate.computed >= max_generations:
            return None
        U = np.clip(searcher.ask(), 0.0, 1.0)
        if settings.edge and settings.searcher not in ("uniform", "sobol"):
            U, moved = edge_project(space, settings.assume, U, anchor)
            for i in moved:
                searcher.moved(int(i), U[i])
        table = evaluate(U, used, gen)
        n = min(settings.batch, settings.budget - used)
        scores = table["score"].to_numpy(float)
        top = int(np.argmax(scores))
        if scores[top] > best_score and np.isfinite(scores[top]) and table["bound_applicable"].to_numpy(bool)[top]:
            best_score, anchor = float(scores[top]), U[top]
        grads = table[[f"grad_{j}" for j in range(space.dim)]].to_numpy() if evaluate.grad_eval is not None else None
        searcher.tell(U, scores, grads)
        tables.append(table.iloc[:n])
        used += n
        found = found or bool((table.iloc[:n]["verdict"] == "violation").any())
        if progress is not None:
            progress(gen, used, float(max(t["score"].max() for t in tables)))
        gen += 1
    return tables


def _failing_everywhere(campaign, space, settings, results: pd.DataFrame) -> list[str]:
    """The hypotheses (not assumed) that fail for every candidate, with the first one's detail."""
    ucols = [f"u_{j}" for j in range(space.dim)]
    samples = [space.sample(r, 0, 0) for r in results[ucols].to_numpy(float)]
    g = campaign.bounds_for(samples, np.stack([x.x0 for x in samples]))
    # decided per run where pending: their outcome is in the table's reasons
    along = [h.name for h in g.hypotheses if h.along_run] if g.pending_along_run.any() else []
    names = [h for h in hypotheses_failing_everywhere(g) if not any(a in h for a in settings.assume) and not any(h.startswith(a) for a in along)]
    return names


def _mark_unresolved(campaign, space, settings, results: pd.DataFrame) -> pd.DataFrame:
    """Verify's band-resolution check (:func:`~timebound.verify.resolution.mark_unresolved`) on
    the violating candidates."""
    from .resolution import mark_unresolved

    viol = results[results["verdict"] == "violation"]
    ucols = [f"u_{j}" for j in range(space.dim)]
    samples = [space.sample(r[ucols].to_numpy(float), int(r["candidate"]), int(r["seed"])) for _, r in viol.iterrows()]
    view = CandidateBatch(campaign, samples, settings.assume) if samples else campaign
    return mark_unresolved(view, results, run_column="candidate")


def _falsify_locked(campaign, out: Path, settings, executor, fresh, max_generations, progress, replay_hint):
    start = time.perf_counter()
    space = SearchSpace(campaign)
    fp = _prepare_folder(campaign, out, settings, space, fresh)
    evaluate = _Evaluator(campaign, space, settings, executor, out, fp)
    tables = _search(campaign, space, settings, evaluate, max_generations, progress)
    if tables is None:
        return None
    wall = time.perf_counter() - start
    results = pd.concat(tables, ignore_index=True).rename(columns={"run": "candidate"})
    results["best_so_far"] = np.maximum.accumulate(results["score"].to_numpy(float))
    results = _mark_unresolved(campaign, space, settings, results)
    viol = results.index[results["verdict"] == "violation"]
    ce, first = None, None
    results["cause"] = ""
    results["explanation"] = ""
    if len(viol):
        first = int(viol[0]) + 1
        ce_i = int(results.loc[viol, "score"].idxmax())  # the counterexample: the violating candidate with the largest score
        if settings.explain:
            cause, text = _explain(campaign, space, settings, results.loc[[ce_i]])
            results.loc[ce_i, "cause"] = cause
            results.loc[ce_i, "explanation"] = text
        ce = results.loc[ce_i]
    checked = int(results["bound_applicable"].to_numpy(bool).sum())
    verdict = judge(results, failing_everywhere=_failing_everywhere(campaign, space, settings, results) if checked == 0 else None)
    hint = (replay_hint or f"timebound falsify {campaign.spec.name} --searcher {settings.searcher} --out {out.parent.parent} --replay {{K}}")
    _write_parquet(results, out / "results.parquet", fsync=True)
    fig = convergence_figure({settings.searcher: results}, out / "convergence", title=campaign.spec.name)
    best_i = int(results["score"].idxmax())
    outcome = FalsifyOutcome(out, results, results.loc[best_i], int(len(results)), first, ce, evaluate.computed, evaluate.reused,
                             wall, verdict, hint)
    _write_text(report_text(campaign, space, settings, outcome, fig), out / "report.md")
    _write_text(json.dumps({"wall_s": wall, "generations_computed": evaluate.computed, "generations_reused": evaluate.reused,
                            "sims_used": int(len(results))}, indent=2), out / "timings.json")
    return outcome


def _explain(campaign, space, settings, rows: pd.DataFrame) -> tuple[str, str]:
    """Verify's cause (:func:`~timebound.verify.explain.explain_violations`) for one violating
    candidate, plus the assumed hypotheses that fail there."""
    from .explain import explain_violations

    r = rows.iloc[0]
    u = r[[f"u_{j}" for j in range(space.dim)]].to_numpy(float)
    s = space.sample(u, int(r["candidate"]), int(r["seed"]))
    cand = CandidateBatch(campaign, [s], settings.assume)
    df = rows.rename(columns={"candidate": "run", "generation": "chunk"})
    cause, text = explain_violations(cand, df)
    c, t = str(cause.iloc[0]), str(text.iloc[0])
    if settings.assume:
        g = campaign.guarantee(campaign.system_for(s), s.x0[None, :])
        failing = [h for h in g.hypotheses if any(n in h.name for n in settings.assume) and not h.holds[0]]
        if failing:
            t += "; assumed but failing here: " + "; ".join(f"{h.name} ({h.detail[0]})" for h in failing)
    return c, t


def replay_candidate(campaign: Campaign, out_dir, candidate: int, *, plot: bool = True):
    """Re-simulate candidate ``candidate`` of the search stored in ``out_dir`` from its cube
    coordinates (and seed), with every tick saved, as verify's ``--replay`` does
    (:func:`~timebound.verify.replay_run`: ``replay_<candidate>.nc`` and a plot)."""
    from .replay import replay_run

    out = Path(out_dir)
    manifest = json.loads((out / "manifest.json").read_text())
    settings = FalsifySettings.model_validate(manifest["settings"])
    space = SearchSpace(campaign)
    if list(space.names) != manifest["space"]:
        raise ValueError(f"{out}: the stored search space {manifest['space']} is not this campaign's {list(space.names)}")
    df = pd.read_parquet(out / "results.parquet")
    rows = df[df["candidate"] == int(candidate)]
    if rows.empty:
        raise ValueError(f"candidate {candidate!r}: not in {out / 'results.parquet'} (0..{len(df) - 1})")
    r = rows.iloc[0]
    s = space.sample(r[[f"u_{j}" for j in range(space.dim)]].to_numpy(float), int(candidate), int(r["seed"]))
    return replay_run(CandidateBatch(campaign, [s], settings.assume), int(candidate), out, plot=plot)
