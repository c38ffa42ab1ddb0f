"""Simulation settings as data (hashable, saved with every result)."""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

from .integrators import STEPPERS

Mode = Literal["sampled", "continuous"]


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
    """

    t1: float
    dt: float
    Ts: float | None = None
    t0: float = 0.0
    mode: Mode = "sampled"
    solver: str = "rk4"
    save_every: int = 1
    divergence_threshold: float = 1e8
    bands: tuple[float, ...] = ()

    def __post_init__(self):
        def bad(field, value, rule):
            raise ValueError(f"SimConfig.{field}={value!r}: {rule}")

        if not (isinstance(self.dt, (int, float)) and self.dt > 0 and math.isfinite(self.dt)):
            bad("dt", self.dt, "must be a finite number > 0")
        if not (isinstance(self.t1, (int, float)) and self.t1 > self.t0):
            bad("t1", self.t1, f"must be > t0={self.t0}")
        if self.mode not in ("sampled", "continuous"):
            bad("mode", self.mode, "must be 'sampled' or 'continuous'")
        if self.solver not in STEPPERS:
            bad("solver", self.solver, f"must be one of {sorted(STEPPERS)}")
        Ts = self.dt if self.Ts is None else self.Ts
        if not Ts > 0:
            bad("Ts", self.Ts, "must be > 0")
        ratio = Ts / self.dt
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            bad("Ts", self.Ts, f"must be an integer multiple of dt={self.dt}")
        if self.mode == "continuous" and round(ratio) != 1:
            bad("Ts", self.Ts, "continuous mode evaluates the controller at every stage; Ts must equal dt")
        n = (self.t1 - self.t0) / Ts
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            bad("t1", self.t1, f"t1 - t0 must be an integer multiple of Ts={Ts}")
        if not (isinstance(self.save_every, int) and self.save_every >= 1):
            bad("save_every", self.save_every, "must be an integer >= 1")
        if round(n) % self.save_every:
            bad("save_every", self.save_every, f"must divide the number of ticks ({round(n)})")
        if not self.divergence_threshold > 0:
            bad("divergence_threshold", self.divergence_threshold, "must be > 0")
        if any(not b > 0 for b in self.bands):
            bad("bands", self.bands, "every band must be > 0")
        object.__setattr__(self, "bands", tuple(float(b) for b in self.bands))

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

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)
