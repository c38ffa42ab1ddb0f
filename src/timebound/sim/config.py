"""Simulation settings as data (hashable, saved with every result)."""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Literal

import numpy as np

from .integrators import STEPPERS

Mode = Literal["sampled", "continuous"]

#: Default caps (see :class:`SimConfig`): beyond them a run is refused before it starts.
MAX_TICKS = 10**9
MAX_SAVED = 10**7


def _bad(field, value, rule):
    raise ValueError(f"SimConfig.{field}={value!r}: {rule}")


def _real(field, value, *, optional: bool = False) -> float | None:
    """``value`` as a finite Python float; numpy scalars accepted, ``bool`` and strings not.
    A numpy float narrower than float64 is read as its shortest decimal (``np.float32(1e-3)``
    is ``1e-3``, not ``0.0010000000474974513``), which is what its writer meant."""
    if value is None and optional:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        _bad(field, value, f"must be a real number (got {type(value).__name__})")
    v = float(str(value)) if isinstance(value, np.floating) and value.dtype.itemsize < 8 else float(value)
    if not math.isfinite(v):
        _bad(field, value, "must be finite")
    return v


def _int(field, value) -> int:
    """``value`` as a Python int; numpy integers accepted, ``bool`` and floats not."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        _bad(field, value, f"must be an integer (got {type(value).__name__})")
    return int(value)


def window_ticks(window: tuple[float, float], t0: float, tick: float, n_ticks: int) -> tuple[int, int]:
    """The ticks ``k`` (time ``t0 + k*tick``, ``0 <= k <= n_ticks``) of the half-open window
    ``t_start <= t < t_end``, as ``range(lo, hi)``; a tick within ``1e-9`` ticks of a
    boundary counts as on it, and ``t_end = inf`` includes the final tick ``n_ticks``."""
    a, b = window
    eps = 1e-9

    def first_at_or_after(t: float) -> int:
        if t == -math.inf:
            return 0
        if t == math.inf:
            return n_ticks + 1
        return min(max(math.ceil((t - t0) / tick - eps), 0), n_ticks + 1)

    return first_at_or_after(a), first_at_or_after(b)


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Fixed-step simulation settings.

    * ``mode = "sampled"``: the controller and observer outputs are computed at each tick
      of period ``Ts`` and held (zero-order hold) over it; the plant and block states are
      integrated with ``Ts / dt`` fixed steps per tick.
    * ``mode = "continuous"``: every block is evaluated at every integrator stage (as the
      papers' MATLAB runs did); ``Ts`` must equal ``dt``.
    * ``save_every``: keep one tick in ``save_every``; the final state is always kept.
    * ``bands``: settling bands tracked at every tick, at full resolution, whatever
      ``save_every`` is (last time ``|e_i| > band``).
    * Divergence rule (status ``diverged``), checked after every tick: the plant state
      ``x`` has ``max|x| > divergence_threshold`` (absolute), or, unless
      ``divergence_factor`` is ``None``, the tracked output ``p = plant.position(x)`` has
      ``max|p| > divergence_factor * (max|x0| + max|r(t)| + 1)`` with ``r(t)`` the
      reference (relative to the initial state and the reference: an output a hundred
      times larger than anything the run started from or was asked to follow). The
      relative rule reads the output, not the velocities, so the large but finite
      velocity transients of fast finite/fixed/predefined-time laws are not divergence.
    * ``windows``: time windows ``(t_start, t_end)``, half-open ``t_start <= t < t_end``
      (``t_end = inf`` includes the final time; ``t_start = -inf`` starts at ``t0``), over
      which the peaks ``max |u_j|`` and ``max |e_i|`` and the settling time in each band are
      tracked at every tick, like the whole-run online metrics, whatever ``save_every`` is
      (:attr:`~timebound.sim.Result.windowed`). A tick within ``1e-9`` ticks of a boundary
      counts as on it; the metrics of a window that holds no tick of the run (one past
      ``t1``, say, when a shorter ``t1`` is asked for) are NaN.
    * ``max_ticks`` / ``max_saved``: caps on the number of ticks and of saved points; a
      configuration beyond them is refused with the memory it would take.

    Numbers may be Python or numpy scalars; ``bool`` is not a number here.
    """

    t1: float
    dt: float
    Ts: float | None = None
    t0: float = 0.0
    mode: Mode = "sampled"
    solver: str = "rk4"
    save_every: int = 1
    divergence_threshold: float = 1e8
    divergence_factor: float | None = 100.0
    bands: tuple[float, ...] = ()
    windows: tuple[tuple[float, float], ...] = ()
    max_ticks: int = MAX_TICKS
    max_saved: int = MAX_SAVED

    def __post_init__(self):
        put = lambda name, v: object.__setattr__(self, name, v)  # noqa: E731
        t1, dt, t0 = _real("t1", self.t1), _real("dt", self.dt), _real("t0", self.t0)
        Ts = _real("Ts", self.Ts, optional=True)
        save_every = _int("save_every", self.save_every)
        max_ticks, max_saved = _int("max_ticks", self.max_ticks), _int("max_saved", self.max_saved)
        put("t1", t1), put("dt", dt), put("t0", t0), put("Ts", Ts), put("save_every", save_every)
        put("max_ticks", max_ticks), put("max_saved", max_saved)
        if not dt > 0:
            _bad("dt", self.dt, "must be a finite number > 0")
        if not t1 > t0:
            _bad("t1", self.t1, f"must be > t0={t0}")
        if self.mode not in ("sampled", "continuous"):
            _bad("mode", self.mode, "must be 'sampled' or 'continuous'")
        if not (isinstance(self.solver, str) and self.solver in STEPPERS):
            _bad("solver", self.solver, f"must be one of {sorted(STEPPERS)}")
        if max_ticks < 1:
            _bad("max_ticks", max_ticks, "must be >= 1")
        if max_saved < 2:
            _bad("max_saved", max_saved, "must be >= 2")
        tick = dt if Ts is None else Ts
        if not tick > 0:
            _bad("Ts", self.Ts, "must be > 0")
        ratio = tick / dt
        if not math.isfinite(ratio):
            _bad("Ts", self.Ts, f"Ts / dt = {tick:g} / {dt:g} overflows: the tick would need infinitely many integration steps")
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            _bad("Ts", self.Ts, f"must be an integer multiple of dt={dt}")
        if self.mode == "continuous" and round(ratio) != 1:
            _bad("Ts", self.Ts, "continuous mode evaluates the controller at every stage; Ts must equal dt")
        n = (t1 - t0) / tick
        if not math.isfinite(n) or n > max_ticks:
            _bad("t1", self.t1, f"(t1 - t0) / {'Ts' if Ts is not None else 'dt'} = {n:.4g} ticks: more than max_ticks={max_ticks}")
        if round(n) < 1:
            _bad("t1", self.t1, f"t1 - t0 = {t1 - t0:g} is shorter than one tick ({tick:g} s): the run would have no tick")
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            _bad("t1", self.t1, f"t1 - t0 must be an integer multiple of {'Ts' if Ts is not None else 'dt'}={tick}")
        if save_every < 1:
            _bad("save_every", self.save_every, "must be an integer >= 1")
        n_ticks = round(n)
        if n_ticks % save_every:
            _bad("save_every", self.save_every, f"must divide the number of ticks ({n_ticks})")
        n_saved = n_ticks // save_every + 1
        if n_saved > max_saved:
            _bad(
                "save_every",
                save_every,
                f"{n_saved} saved points exceed max_saved={max_saved} ({n_saved * 8 / 1e9:.3g} GB per recorded scalar "
                "and run); raise save_every or max_saved",
            )
        put("divergence_threshold", _real("divergence_threshold", self.divergence_threshold))
        if not self.divergence_threshold > 0:
            _bad("divergence_threshold", self.divergence_threshold, "must be > 0")
        factor = _real("divergence_factor", self.divergence_factor, optional=True)
        if factor is not None and not factor > 0:
            _bad("divergence_factor", self.divergence_factor, "must be > 0, or None to use divergence_threshold only")
        put("divergence_factor", factor)
        try:
            bands = tuple(self.bands)
        except TypeError:
            _bad("bands", self.bands, "must be a sequence of numbers")
        bands = tuple(_real("bands", b) for b in bands)
        if any(not b > 0 for b in bands):
            _bad("bands", self.bands, "every band must be > 0")
        put("bands", bands)
        put("windows", self._check_windows())

    def _check_windows(self) -> tuple[tuple[float, float], ...]:
        try:
            windows = tuple(tuple(w) for w in self.windows)
        except TypeError:
            _bad("windows", self.windows, "must be a sequence of (t_start, t_end) pairs")
        out = []
        for i, w in enumerate(windows):
            if len(w) != 2:
                _bad(f"windows[{i}]", w, "must be a pair (t_start, t_end)")
            a, b = w
            for name, v in (("t_start", a), ("t_end", b)):
                if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real) or math.isnan(float(v)):
                    _bad(f"windows[{i}]", w, f"{name} must be a real number (not NaN; -inf/inf allowed)")
            a, b = float(a), float(b)
            if not a < b or a == math.inf or b == -math.inf:
                _bad(f"windows[{i}]", w, "must have t_start < t_end")
            out.append((a, b))
        return tuple(out)

    @property
    def tick(self) -> float:
        return self.dt if self.Ts is None else self.Ts

    @property
    def n_ticks(self) -> int:
        return round((self.t1 - self.t0) / self.tick)

    @property
    def substeps(self) -> int:
        return round(self.tick / self.dt)

    @property
    def n_saved(self) -> int:
        return self.n_ticks // self.save_every + 1

    def output_bytes(self, scalars_per_point: int, runs: int = 1) -> int:
        """Bytes of the saved signals: ``runs * n_saved * scalars_per_point`` doubles."""
        return int(runs) * self.n_saved * int(scalars_per_point) * 8

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)
