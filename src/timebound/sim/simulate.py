"""One entry point per job: :func:`simulate` (one run) and :func:`simulate_batch` (many).

The whole simulation of a run, or of a batch, is one compiled computation: a
``lax.scan`` over saved ticks with an inner loop over the ticks between saves and a
``fori_loop`` over the fixed integrator steps of each tick.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _config  # noqa: F401
from . import native
from ._status import STATUS_NAMES
from ._tick import raw_result, ticks
from .closed_loop import ClosedLoop
from .config import SimConfig
from .result import BatchResult, Result

__all__ = ["simulate", "simulate_batch", "stack_systems", "STATUS_NAMES", "BACKENDS"]


def _run(system: ClosedLoop, x0, cfg: SimConfig) -> dict:
    pieces = ticks(system, cfg)

    def saved_block(state, i):
        k0 = i * cfg.save_every
        t, rec = pieces.record(state, k0)
        state = jax.lax.fori_loop(0, cfg.save_every, lambda j, c: pieces.tick(c, k0 + j), state)
        return state, (t, rec)

    state, (ts, recs) = jax.lax.scan(saved_block, pieces.init(x0), jnp.arange(cfg.n_saved - 1))
    state = pieces.close(state)
    t_end, rec_end = pieces.record(state, cfg.n_ticks)
    recs = jax.tree.map(lambda a, b: jnp.concatenate([a, b[None]], axis=0), recs, rec_end)
    ts = jnp.concatenate([ts, jnp.asarray(t_end)[None]])
    return raw_result(state, ts, recs, cfg)


_run_jit = eqx.filter_jit(_run)


@eqx.filter_jit
def _run_batch(system, x0s, cfg: SimConfig, vary_system: bool):
    if vary_system:
        return eqx.filter_vmap(_run, in_axes=(eqx.if_array(0), 0, None))(system, x0s, cfg)
    return jax.vmap(lambda x0: _run(system, x0, cfg))(x0s)


def _check_x0(system: ClosedLoop, x0, batched: bool):
    x0 = np.asarray(x0, dtype=float)
    nx = system.plant.n_states
    want = "(B, %d)" % nx if batched else "(%d,)" % nx
    if (batched and (x0.ndim != 2 or x0.shape[1] != nx)) or (not batched and x0.shape != (nx,)):
        raise ValueError(f"x0 has shape {x0.shape}: must be {want} for a plant with {nx} states")
    return jnp.asarray(x0)


def _check_loop(system: ClosedLoop, cfg: SimConfig) -> None:
    """:meth:`ClosedLoop.check` (memoised per loop structure) before anything is traced."""
    system.check(np.zeros(system.plant.n_states), cfg.t0)


BACKENDS = ("xla", "native", "auto")


def _native_program(system: ClosedLoop, config: SimConfig, backend: str, *, batch: bool, vary_system: bool = False):
    """``(program, reason)``: the compiled native program for ``backend`` ("native" or "auto"),
    or ``None`` for the XLA path, and why that path was taken (kept in ``result.attrs``).
    "native" raises if there is no C compiler, the loop cannot be translated or the C build
    fails; "auto" then falls back to XLA and says why."""
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r}: must be one of {BACKENDS}")
    if backend == "xla":
        return None, "requested"
    if not native.native_available():
        if backend == "native":
            raise RuntimeError("backend='native' needs a C compiler: none found on PATH (set $CC or install cc)")
        return None, "auto: no C compiler on PATH ($CC or cc)"
    try:
        prog = native.build(system, config, batch=batch, vary_system=vary_system)
    except native.UnsupportedPrimitive as exc:
        if backend == "native":
            raise
        return None, f"auto: the tick does not translate to C ({exc})"
    except RuntimeError as exc:  # the C build failed
        if backend == "native":
            raise
        return None, f"auto: the C build failed ({str(exc).splitlines()[0]})"
    return prog, "requested" if backend == "native" else "auto: C compiler found and the tick translates"


def simulate(
    system: ClosedLoop,
    x0,
    config: SimConfig,
    *,
    seed: int | None = None,
    name: str = "run",
    backend: str = "auto",
) -> Result:
    """Simulate one closed loop from ``x0``. Never raises on divergence: the result's
    ``status`` says ``ok``, ``non_finite``, ``diverged`` or ``left_domain`` (see
    :class:`~timebound.sim.Status`). Raises :class:`~timebound.sim.LoopShapeError` before
    any tracing if a block's sizes do not fit the plant (:meth:`ClosedLoop.check`).

    ``backend``: ``"auto"`` (default: native where a C compiler is present and the tick
    translates, XLA otherwise), ``"xla"`` (the jitted ``lax.scan``; the differentiable path,
    the one to use under ``jax.grad``/``vmap`` of :func:`timebound.sim.simulate._run`) or
    ``"native"`` (the same tick traced to C and compiled with ``cc``, see
    :mod:`timebound.sim.native`; raises if that is not possible).
    ``result.attrs["backend"]`` records which one ran and ``result.attrs["backend_reason"]`` why."""
    x0 = _check_x0(system, x0, batched=False)
    _check_loop(system, config)
    prog, reason = _native_program(system, config, backend, batch=False)
    if prog is None:
        raw = jax.device_get(_run_jit(system, x0, config))
    else:
        raw = prog.run(system, np.asarray(x0))
    res = Result.from_raw(raw, system, config, seed=seed, name=name)
    res.attrs["backend"] = "xla" if prog is None else "native"
    res.attrs["backend_reason"] = reason
    return res


def simulate_batch(
    system: ClosedLoop,
    x0s,
    config: SimConfig,
    *,
    vary_system: bool = False,
    seeds=None,
    chunk_size: int | None = None,
    name: str = "batch",
    backend: str = "auto",
) -> BatchResult:
    """Simulate ``B`` runs as one compiled, vmapped computation.

    ``x0s`` has shape ``(B, n_states)``. With ``vary_system=True`` every array leaf of
    ``system`` carries a leading axis of size ``B`` (see :func:`stack_systems`), so
    gains, plant parameters or disturbances vary per run. ``chunk_size`` bounds memory:
    the batch runs in equal chunks of one compiled shape. Each run carries its status;
    a failing run never spoils the others. ``seeds`` (one per run) are stored so that any
    run can be replayed. ``backend`` as in :func:`simulate`; the native batch runs lanes
    in vectorised chunks on OpenMP threads and ignores ``chunk_size``.
    """
    x0s = _check_x0(system, x0s, batched=True)
    B = x0s.shape[0]
    if vary_system:
        sizes = {leaf.shape[0] for leaf in jax.tree.leaves(eqx.filter(system, eqx.is_array)) if leaf.ndim > 0}
        if sizes != {B}:
            raise ValueError(f"vary_system=True: every array leaf needs leading axis {B}, found sizes {sorted(sizes)}")
    _check_loop(_take(system, 0) if vary_system else system, config)
    prog, reason = _native_program(system, config, backend, batch=True, vary_system=vary_system)
    if prog is not None:
        raw = prog.run_batch(system, np.asarray(x0s), vary_system=vary_system)
    elif chunk_size is None or chunk_size >= B:
        raw = jax.device_get(_run_batch(system, x0s, config, vary_system))
    else:
        parts = []
        for start in range(0, B, chunk_size):
            idx = np.arange(start, start + chunk_size) % B  # pad the last chunk by wrapping
            sub_sys = _take(system, idx) if vary_system else system
            part = jax.device_get(_run_batch(sub_sys, x0s[idx], config, vary_system))
            n_keep = min(chunk_size, B - start)
            parts.append(jax.tree.map(lambda a: a[:n_keep], part))
        raw = jax.tree.map(lambda *a: np.concatenate(a, axis=0), *parts)
    res = BatchResult.from_raw(raw, system, config, seeds=seeds, name=name)
    res.attrs["backend"] = "xla" if prog is None else "native"
    res.attrs["backend_reason"] = reason
    return res


def _take(system, idx):
    arrays, static = eqx.partition(system, eqx.is_array)
    return eqx.combine(jax.tree.map(lambda a: a[idx], arrays), static)


def stack_systems(systems: list[ClosedLoop]) -> ClosedLoop:
    """Stack same-structure systems into one whose array leaves have a leading batch axis."""
    arrays = [eqx.filter(s, eqx.is_array) for s in systems]
    static = eqx.filter(systems[0], eqx.is_array, inverse=True)
    stacked = jax.tree.map(lambda *a: jnp.stack(a), *arrays)
    return eqx.combine(stacked, static)
