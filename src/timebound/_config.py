"""Process-wide numerical configuration: float64 everywhere, and a persistent XLA compilation cache.

The cache keeps compiled XLA executables on disk, so a rerun of a job (``reproduce``, a test
session, a verify campaign) does not recompile the same programs. Where: ``$TIMEBOUND_JAX_CACHE``
if set, else ``$XDG_CACHE_HOME/timebound/jax`` (``~/.cache/timebound/jax``). Off with
``TIMEBOUND_JAX_CACHE=0`` (or ``off``), or from Python with :func:`compilation_cache`. A
directory the user gave JAX itself (``JAX_COMPILATION_CACHE_DIR``) is left alone.
"""

import os
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

_OFF = ("0", "off", "false", "no", "")


def default_cache_root() -> Path:
    """``$XDG_CACHE_HOME/timebound`` or ``~/.cache/timebound``."""
    base = os.environ.get("XDG_CACHE_HOME")
    return (Path(base) if base else Path.home() / ".cache") / "timebound"


def compilation_cache(enabled: bool = True, directory: str | os.PathLike | None = None) -> str | None:
    """Turn JAX's persistent compilation cache on (in ``directory``, default as in the module
    docstring) or off. Returns the directory in use, or ``None`` when off."""
    if not enabled:
        jax.config.update("jax_compilation_cache_dir", None)
        return None
    path = str(directory) if directory is not None else os.environ.get("TIMEBOUND_JAX_CACHE") or str(default_cache_root() / "jax")
    jax.config.update("jax_compilation_cache_dir", path)
    # only what took noticeable time: writing an entry for every compile (threshold 0) cost a cold
    # `timebound reproduce` 77 s of CPU (131 -> 208 s, measured 2026-12-24) to save 9 s warm
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path


def _from_environment() -> None:
    if os.environ.get("JAX_COMPILATION_CACHE_DIR") or jax.config.jax_compilation_cache_dir:
        return  # the user's own JAX setting wins
    value = os.environ.get("TIMEBOUND_JAX_CACHE")
    if value is not None and value.strip().lower() in _OFF:
        return
    compilation_cache(True)


_from_environment()


#: XLA options of the simulator's compiled loops (``jax.jit(..., compiler_options=...)``).
#: ``xla_cpu_use_fusion_emitters=False``: XLA:CPU's older (LLVM IR) fusion emitters instead of
#: the MLIR ones. A closed loop is hundreds of small fusions; on a loop over the 7-joint Panda's
#: forward dynamics (one process, load 9 on 2 cores) the older emitters compiled in 2.4 s CPU
#: instead of 3.8 s and ran 13.8 instead of 18.5 us per call (the same HLO is emitted; see
#: benchmarks/RESULTS.md). Other backends ignore the option.
SIM_COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}
