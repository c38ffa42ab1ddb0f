"""Where a job's wall time goes: compiling, simulating, writing NetCDF and figures.

``timebound reproduce`` opens a :func:`recording` per paper. While one is open,
:func:`~timebound.sim.simulate` and :func:`~timebound.sim.simulate_batch` report every
simulation with :func:`simulation` (its name, the backend that ran it and why, the time spent
building the program and the time spent running it, and whether the program came from a
cache), the result writers time themselves with :func:`timed` (``"netcdf"``, ``"figures"``),
and XLA's own compile events (tracing, lowering, backend compile, persistent-cache hits, from
:mod:`jax.monitoring`) are added up as ``"compile"``. Outside a recording every call is a
no-op, so nothing is measured and nothing is kept.

Categories of :attr:`Recorder.totals` (seconds): ``compile`` (XLA tracing, lowering and
compiling, anywhere in the job, plus the native backend's tracing, C translation and ``cc``),
``run`` (simulation time net of the compiling inside it), ``netcdf``, ``figures`` (``savefig``
only; drawing is in ``other``), and ``other`` = wall time minus the rest (metrics, claims,
figure drawing, scipy references).
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import time
from collections.abc import Iterator

__all__ = ["Recorder", "SimulationTiming", "recording", "timed", "simulation", "active"]

_ACTIVE: contextvars.ContextVar = contextvars.ContextVar("timebound_timing", default=None)

#: the jax.monitoring duration events that make up an XLA compile (not nested in each other)
_XLA_COMPILE_EVENTS = (
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "/jax/core/compile/backend_compile_duration",
)
_XLA_CACHE_HIT = "/jax/compilation_cache/cache_hits"
_XLA_CACHE_REQUEST = "/jax/compilation_cache/compile_requests_use_cache"


@dataclasses.dataclass
class SimulationTiming:
    """One :func:`~timebound.sim.simulate` or :func:`~timebound.sim.simulate_batch` call.

    ``program``: where its compiled program came from. Native: ``"built"`` (translated and
    compiled by ``cc``), ``"disk cache"`` (a library of an earlier process), ``"reused"`` (built
    earlier in this process). XLA: ``"compiled"``, ``"disk cache"`` (JAX's persistent cache),
    ``"reused"`` (no compile: the jitted program of an earlier call)."""

    name: str
    backend: str
    backend_reason: str
    runs: int
    compile_s: float
    run_s: float
    program: str

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass
class Recorder:
    """The measurements of one recording (see the module docstring)."""

    start: float = dataclasses.field(default_factory=time.perf_counter)
    cpu_start: float = dataclasses.field(default_factory=time.process_time)
    totals: dict = dataclasses.field(default_factory=lambda: {"compile": 0.0, "run": 0.0, "netcdf": 0.0, "figures": 0.0})
    simulations: list = dataclasses.field(default_factory=list)
    xla_cache_requests: int = 0  # XLA compiles that looked up JAX's persistent cache
    xla_cache_hits: int = 0  # ... and found their executable there
    _native_seen: set = dataclasses.field(default_factory=set)
    _in_sim: list = dataclasses.field(default_factory=list)  # XLA compile seconds inside the open simulation(s)
    _in_sim_cache: list = dataclasses.field(default_factory=list)  # [requests, hits] inside the open simulation(s)

    def add(self, category: str, seconds: float) -> None:
        self.totals[category] = self.totals.get(category, 0.0) + float(seconds)

    def summary(self, wall_s: float | None = None) -> dict:
        """Seconds per category, ``other`` (wall time minus the rest), ``wall`` and ``cpu`` (the
        process's CPU time over the recording, all threads: steadier than wall time on a
        shared machine), rounded to ms."""
        wall = time.perf_counter() - self.start if wall_s is None else float(wall_s)
        out = {k: round(v, 3) for k, v in self.totals.items()}
        out["other"] = round(max(wall - sum(self.totals.values()), 0.0), 3)
        out["wall"] = round(wall, 3)
        out["cpu"] = round(time.process_time() - self.cpu_start, 3)
        return out

    def absorb(self, other: Recorder, categories: tuple[str, ...] | None = None) -> None:
        """Add a recording made inside this one (which saw none of its events) to this one:
        its totals of ``categories`` (default: all; the rest of its time falls in this one's
        ``other``), its simulations and its persistent-cache counts."""
        for k, v in other.totals.items():
            if categories is None or k in categories:
                self.add(k, v)
        self.simulations.extend(other.simulations)
        self.xla_cache_requests += other.xla_cache_requests
        self.xla_cache_hits += other.xla_cache_hits

    def backends(self) -> dict:
        """Simulations per backend, e.g. ``{"native": 12, "xla": 1}``."""
        out: dict = {}
        for s in self.simulations:
            out[s.backend] = out.get(s.backend, 0) + 1
        return out


def active() -> Recorder | None:
    """The open recording, or ``None``."""
    return _ACTIVE.get()


_LISTENING = False


def _on_duration(event: str, duration: float, **_kw) -> None:
    rec = _ACTIVE.get()
    if rec is None or event not in _XLA_COMPILE_EVENTS:
        return
    rec.add("compile", duration)
    if rec._in_sim:
        rec._in_sim[-1] += duration


def _on_event(event: str, **_kw) -> None:
    rec = _ACTIVE.get()
    if rec is None or event not in (_XLA_CACHE_HIT, _XLA_CACHE_REQUEST):
        return
    hit = event == _XLA_CACHE_HIT
    rec.xla_cache_hits += hit
    rec.xla_cache_requests += not hit
    if rec._in_sim_cache:
        rec._in_sim_cache[-1][int(hit)] += 1


def _listen() -> None:
    global _LISTENING
    if _LISTENING:
        return
    import jax.monitoring

    jax.monitoring.register_event_duration_secs_listener(_on_duration)
    jax.monitoring.register_event_listener(_on_event)
    _LISTENING = True


@contextlib.contextmanager
def recording() -> Iterator[Recorder]:
    """Measure the job run inside the block; yields its :class:`Recorder`."""
    _listen()
    rec = Recorder()
    token = _ACTIVE.set(rec)
    try:
        yield rec
    finally:
        _ACTIVE.reset(token)


@contextlib.contextmanager
def timed(category: str) -> Iterator[None]:
    """Add the block's wall time to ``category`` of the open recording (if any), net of the
    compile time recorded inside it (which ``compile`` already holds)."""
    rec = _ACTIVE.get()
    if rec is None:
        yield
        return
    t0, compile0 = time.perf_counter(), rec.totals["compile"]
    try:
        yield
    finally:
        rec.add(category, max(time.perf_counter() - t0 - (rec.totals["compile"] - compile0), 0.0))


class _Simulation:
    """What :func:`simulation` yields: the caller wraps the native program's build in
    :meth:`building`, names the program it got (:meth:`built`) and says which backend ran
    (:meth:`ran`)."""

    def __init__(self, rec: Recorder | None):
        self.rec = rec
        self.t0 = time.perf_counter()
        self.native_s = 0.0
        self.program = ""
        self.backend = ""
        self.reason = ""

    @contextlib.contextmanager
    def building(self) -> Iterator[None]:
        """The block gets the native program (tracing, C translation, ``cc``): its whole wall
        time is compile time (the XLA trace events inside it are not counted twice)."""
        rec = self.rec
        if rec is None:
            yield
            return
        t0, xla0 = time.perf_counter(), rec._in_sim[-1]
        try:
            yield
        finally:
            inner = rec._in_sim[-1] - xla0
            rec._in_sim[-1] -= inner
            rec.add("compile", -inner)
            self.native_s += time.perf_counter() - t0

    def built(self, prog) -> None:
        """The native program ``prog`` (or ``None``: the XLA path) was obtained."""
        if self.rec is None or prog is None:
            return
        if id(prog) in self.rec._native_seen:
            self.program = "reused"
        else:
            self.rec._native_seen.add(id(prog))
            self.program = "disk cache" if prog.timings.get("cached") else "built"

    def ran(self, backend: str, reason: str) -> None:
        self.backend, self.reason = backend, reason


@contextlib.contextmanager
def simulation(name: str, runs: int) -> Iterator[_Simulation]:
    """Time one simulation call (see :class:`SimulationTiming`)."""
    rec = _ACTIVE.get()
    sim = _Simulation(rec)
    if rec is None:
        yield sim
        return
    rec._in_sim.append(0.0)
    rec._in_sim_cache.append([0, 0])
    try:
        yield sim
    finally:
        xla_s = rec._in_sim.pop()
        requests, hits = rec._in_sim_cache.pop()
        wall = time.perf_counter() - sim.t0
        compile_s = xla_s + sim.native_s
        rec.add("compile", sim.native_s)  # XLA's share is already counted by the listener
        rec.add("run", max(wall - compile_s, 0.0))
        if sim.backend == "xla" or not sim.program:
            misses = requests - hits if requests else int(xla_s > 0)  # no request events: the persistent cache is off
            sim.program = "compiled" if misses > 0 else ("disk cache" if hits else "reused")
        if sim.backend:
            rec.simulations.append(SimulationTiming(name, sim.backend, sim.reason, int(runs), round(compile_s, 3),
                                                    round(max(wall - compile_s, 0.0), 3), sim.program))
