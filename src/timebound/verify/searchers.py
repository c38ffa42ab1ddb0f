"""The searchers of ``timebound falsify`` and the settings that drive them.

Every searcher works on the unit cube ``[0, 1]^d`` of :class:`~timebound.verify.falsify.SearchSpace`
and follows one ask/tell protocol: :meth:`ask` gives the next evaluation batch (``batch``
points, one compiled simulation batch), :meth:`tell` takes their scores (settling / bound,
larger is worse). All randomness comes from generators seeded by ``settings.seed``, so the same
seed gives the same points bit for bit and a resumed search replays its stored batches.

* ``uniform`` -- i.i.d. uniform points (the baseline; the only searcher with a statistical
  statement);
* ``sobol`` -- a scrambled Sobol sequence (``scipy.stats.qmc.Sobol``), space filling;
* ``cmaes`` -- IPOP-CMA-ES (Auger & Hansen, "A restart CMA evolution strategy with increasing
  population size", CEC 2005): CMA-ES (the ``cmaes`` package's ask/tell, one generation of
  ``lambda`` points) restarted at a fresh uniform point with the population doubled whenever
  the run stops (``should_stop``) or stagnates (``stall`` generations without improving its
  best by ``1e-9``); the first run starts at the cube's centre with population ``batch``. A
  generation larger than ``batch`` is evaluated over several batches;
* ``portfolio`` (the default) -- an initial design (half scrambled Sobol points, half boundary
  points, below) for the first batch, then in every batch a share ``explore`` (default 1/2) of
  exploration points and the rest from IPOP-CMA-ES (started at the design's best point). Of
  the exploration points, up to a quarter are *probes* of the best points
  found so far (a point not probed yet): its mirror ``1 - u`` (through the centre: the same
  healthy value on an odd-symmetric loop, where a defect that breaks the symmetry shows), its
  nearest vertex ``round(u)`` and that vertex's mirror; of the rest, two thirds (rounded up)
  are *boundary points* -- each coordinate independently at a bound of the cube with probability
  1/2 (either bound, even odds), else uniform -- since worst cases of settling bounds sit on the
  boundary (largest initial error, largest disturbance) and a defect in a corner has volume
  ``0.1^k`` under uniform sampling but ``0.35^k`` under this one; the others continue the
  Sobol sequence;
* ``gradient`` -- multi-start projected gradient ascent on a smooth surrogate (see
  :mod:`timebound.verify.falsify`).
"""

from __future__ import annotations

import hashlib
import json
import warnings
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

__all__ = [
    "FalsifySettings",
    "SEARCHERS",
    "UniformSearcher",
    "SobolSearcher",
    "CMAESSearcher",
    "IPOPCMAES",
    "PortfolioSearcher",
    "GradientSearcher",
    "make_searcher",
]

SEARCHERS = ("portfolio", "cmaes", "sobol", "gradient", "uniform")


class FalsifySettings(BaseModel):
    """How to search (everything that changes the result is here, fingerprinted)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    searcher: Literal["portfolio", "cmaes", "sobol", "gradient", "uniform"] = "portfolio"
    budget: int = Field(default=1000, ge=1, description="maximum number of simulations")
    batch: int = Field(default=16, ge=2, description="candidates per evaluation batch (one compiled batch)")
    seed: int = Field(default=0, ge=0)
    assume: tuple[str, ...] = ()
    stop_on_violation: bool = True
    sigma0: float = Field(default=0.3, gt=0, le=1.0, description="CMA-ES initial step in cube units")
    stall: int = Field(default=8, ge=1, description="CMA-ES generations without improvement before a restart")
    explore: float = Field(default=0.5, gt=0, lt=1, description="portfolio: share of every batch spent on exploration")
    lr: float = Field(default=0.08, gt=0, le=1.0, description="gradient ascent step (max-norm, cube units)")
    tau: float = Field(default=0.1, gt=0, description="surrogate temperature in decades of |e|")
    edge: bool = True
    explain: bool = True

    def fingerprint(self) -> str:
        return hashlib.sha256(json.dumps(self.model_dump(mode="json"), sort_keys=True).encode()).hexdigest()


class _Searcher:
    """Ask/tell: :meth:`ask` gives the next batch's cube points ``(batch, d)``; :meth:`tell`
    takes their scores (and, for the gradient searcher, gradients). Deterministic given the seed."""

    needs_gradient = False

    def __init__(self, dim: int, settings: FalsifySettings):
        self.dim, self.s = dim, settings
        self.rng = np.random.default_rng(np.random.SeedSequence([settings.seed, 0x5EA7C4]))

    def ask(self) -> np.ndarray:
        """Returns the next ``(batch, dim)`` points of the cube."""
        raise NotImplementedError

    def tell(self, u: np.ndarray, scores: np.ndarray, grads: np.ndarray | None = None) -> None:
        """Arguments: ``u`` the points asked (after any edge projection), ``scores`` their
        scores ``(batch,)``, ``grads`` the score gradients ``(batch, dim)`` (gradient searcher)."""
        raise NotImplementedError

    def moved(self, i: int, u: np.ndarray) -> None:
        """Point ``i`` of the last batch was moved to ``u`` (edge projection) before evaluation."""


class UniformSearcher(_Searcher):
    """i.i.d. uniform points on the cube (the baseline, and verify's box sampling in cube form)."""

    def ask(self):
        return self.rng.uniform(0.0, 1.0, (self.s.batch, self.dim))

    def tell(self, u, scores, grads=None):
        pass


def _sobol(dim: int, seed_seq: np.random.SeedSequence):
    from scipy.stats import qmc

    return qmc.Sobol(dim, scramble=True, seed=np.random.default_rng(seed_seq))


def _draw(sobol, n: int) -> np.ndarray:
    with warnings.catch_warnings():  # balance properties need powers of 2; the sequence is still space filling
        warnings.simplefilter("ignore", UserWarning)
        return sobol.random(n)


class SobolSearcher(_Searcher):
    """Successive points of one scrambled Sobol sequence (space filling, no adaptation)."""

    def __init__(self, dim, settings):
        super().__init__(dim, settings)
        self.sobol = _sobol(dim, np.random.SeedSequence([settings.seed, 0x50B01]))

    def ask(self):
        return _draw(self.sobol, self.s.batch)

    def tell(self, u, scores, grads=None):
        pass


class IPOPCMAES:
    """IPOP-CMA-ES maximising a score on the cube (see the module docstring), with points asked
    and told in pieces of any size: :meth:`ask` returns at most ``n`` points of the current
    generation, :meth:`tell` their scores; a generation is told to CMA-ES once all its points
    are scored. Boundary handling: a sample ``z`` is evaluated at ``clip(z, 0, 1)`` with the
    penalty ``0.01 ||z - clip(z)||^2`` (Hansen, arXiv:1604.00772, appendix B)."""

    def __init__(self, dim: int, sigma0: float, population: int, stall: int, rng: np.random.Generator, mean=None):
        self.dim, self.sigma0, self.stall, self.rng = dim, sigma0, stall, rng
        self.population = population
        self.restarts = 0
        self._start(np.full(dim, 0.5) if mean is None else np.asarray(mean, float))

    def _start(self, mean):
        from cmaes import CMA

        self.opt = CMA(mean=mean, sigma=self.sigma0, seed=int(self.rng.integers(2**31)), population_size=self.population)
        self.best, self.since_best = -np.inf, 0
        self._new_generation()

    def _new_generation(self):
        self.z = np.stack([self.opt.ask() for _ in range(self.population)])
        self.scores = np.full(self.population, np.nan)
        self.next = 0  # first point not yet asked
        self.pending: list[int] = []  # asked, not yet told

    def remaining(self) -> int:
        return self.population - self.next

    def ask(self, n: int) -> np.ndarray:
        k = min(n, self.remaining())
        self.pending = list(range(self.next, self.next + k))
        self.next += k
        return np.clip(self.z[self.pending], 0.0, 1.0)

    def moved(self, j: int, u: np.ndarray) -> None:
        self.z[self.pending[j]] = u

    def tell(self, scores: np.ndarray) -> None:
        self.scores[self.pending] = scores
        self.pending = []
        if self.next < self.population:
            return
        z = self.z
        pen = 0.01 * np.sum((z - np.clip(z, 0.0, 1.0)) ** 2, axis=1)
        self.opt.tell([(z[i], -float(self.scores[i]) + float(pen[i])) for i in range(self.population)])
        top = float(np.max(self.scores))
        if top > self.best + 1e-9:
            self.best, self.since_best = top, 0
        else:
            self.since_best += 1
        if self.opt.should_stop() or self.since_best >= self.stall:
            self.restarts += 1
            self.population *= 2
            self._start(self.rng.uniform(0.0, 1.0, self.dim))
        else:
            self._new_generation()


class CMAESSearcher(_Searcher):
    """IPOP-CMA-ES alone: every batch holds points of the current generation only (a generation
    of ``batch * 2^k`` points after ``k`` restarts spans ``2^k`` batches)."""

    def __init__(self, dim, settings):
        super().__init__(dim, settings)
        self.cma = IPOPCMAES(dim, settings.sigma0, settings.batch, settings.stall, self.rng)

    def ask(self):
        return self.cma.ask(self.s.batch)

    def moved(self, i, u):
        self.cma.moved(i, u)

    def tell(self, u, scores, grads=None):
        self.cma.tell(np.asarray(scores, float))


class PortfolioSearcher(_Searcher):
    """Sobol design, then IPOP-CMA-ES with a share of every batch spent on probes and Sobol
    points (see the module docstring)."""

    def __init__(self, dim, settings):
        super().__init__(dim, settings)
        self.sobol = _sobol(dim, np.random.SeedSequence([settings.seed, 0x50B01]))
        self.cma: IPOPCMAES | None = None
        self.n_explore = max(1, int(round(settings.explore * settings.batch)))
        self.elite_u = np.zeros((0, dim))
        self.elite_s = np.zeros(0)
        self.probed: set[bytes] = set()
        self._n_cma = 0

    def _probes(self, n: int) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for i in np.argsort(-self.elite_s, kind="stable"):
            u = self.elite_u[i]
            vertex = np.round(u)
            for p in (1.0 - u, vertex, 1.0 - vertex):
                key = np.round(p, 9).tobytes()
                if key not in self.probed and len(out) < n:
                    self.probed.add(key)
                    out.append(p)
            if len(out) >= n:
                break
        return out

    def ask(self):
        b = self.s.batch
        if self.cma is None:  # the initial design: half Sobol, half boundary points
            self._n_cma = 0
            return np.concatenate([_draw(self.sobol, b - b // 2), self._boundary(b // 2)], axis=0)
        cma = self.cma.ask(b - self.n_explore)
        self._n_cma = len(cma)
        slots = b - self._n_cma
        probes = self._probes(max(1, slots // 4))
        rest = slots - len(probes)
        n_boundary = -(-2 * rest // 3)
        parts = [cma] + ([np.stack(probes)] if probes else [])
        if n_boundary:
            parts.append(self._boundary(n_boundary))
        if rest - n_boundary:
            parts.append(_draw(self.sobol, rest - n_boundary))
        return np.concatenate(parts, axis=0)

    def _boundary(self, n: int) -> np.ndarray:
        """Points with each coordinate, independently, at a bound of the cube (0 or 1, even
        odds) with probability 1/2, else uniform: faces, edges and vertices get a share."""
        u = self.rng.uniform(0.0, 1.0, (n, self.dim))
        at_bound = self.rng.uniform(0.0, 1.0, (n, self.dim)) < 0.5
        side = (self.rng.uniform(0.0, 1.0, (n, self.dim)) < 0.5).astype(float)
        return np.where(at_bound, side, u)

    def moved(self, i, u):
        if i < self._n_cma:
            self.cma.moved(i, u)

    def tell(self, u, scores, grads=None):
        scores = np.asarray(scores, float)
        for p in u:
            self.probed.add(np.round(p, 9).tobytes())
        self.elite_u = np.concatenate([self.elite_u, u])
        self.elite_s = np.concatenate([self.elite_s, scores])
        keep = np.argsort(-self.elite_s, kind="stable")[:4]
        self.elite_u, self.elite_s = self.elite_u[keep], self.elite_s[keep]
        if self.cma is None:
            self.cma = IPOPCMAES(self.dim, self.s.sigma0, self.s.batch, self.s.stall, self.rng, mean=u[int(np.argmax(scores))])
        elif self._n_cma:
            self.cma.tell(scores[: self._n_cma])


class GradientSearcher(_Searcher):
    """Multi-start projected gradient ascent: ``batch`` uniform starts, then
    ``u <- clip(u + lr * g / max|g|)`` per start (a normalised step: the score's scale varies by
    decades across problems). A start whose gradient is not finite or zero is restarted at a
    fresh uniform point; the step halves every time a start's score drops."""

    needs_gradient = True

    def __init__(self, dim, settings):
        super().__init__(dim, settings)
        self.u = self.rng.uniform(0.0, 1.0, (settings.batch, dim))
        self.lr = np.full(settings.batch, settings.lr)
        self.last = np.full(settings.batch, -np.inf)

    def ask(self):
        return self.u.copy()

    def moved(self, i: int, u: np.ndarray) -> None:
        self.u[i] = u

    def tell(self, u, scores, grads=None):
        g = np.asarray(grads, dtype=float)
        nxt = u.copy()
        for i in range(u.shape[0]):
            if scores[i] < self.last[i]:
                self.lr[i] *= 0.5
            self.last[i] = scores[i]
            gi = g[i]
            big = np.max(np.abs(gi)) if np.all(np.isfinite(gi)) else np.nan
            if not np.isfinite(big) or big == 0 or self.lr[i] < 1e-4:
                nxt[i] = self.rng.uniform(0.0, 1.0, self.dim)
                self.lr[i], self.last[i] = self.s.lr, -np.inf
            else:
                nxt[i] = np.clip(u[i] + self.lr[i] * gi / big, 0.0, 1.0)
        self.u = nxt


def make_searcher(dim: int, settings: FalsifySettings) -> _Searcher:
    """The searcher ``settings.searcher`` on a ``dim``-dimensional cube."""
    classes = {"portfolio": PortfolioSearcher, "cmaes": CMAESSearcher, "sobol": SobolSearcher,
               "gradient": GradientSearcher, "uniform": UniformSearcher}
    return classes[settings.searcher](dim, settings)
