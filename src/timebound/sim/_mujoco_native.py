"""How the simulator runs a MuJoCo plant (:class:`~timebound.plants.mujoco.MujocoPlant`).

The plant's forward dynamics is MuJoCo's ``mj_forward``, called from the JAX tick as an XLA
FFI call of ``libmujoco`` (``plants/_mujoco_ffi.py``; C speed, no Python per call) or, without
a C++ compiler, through ``jax.pure_callback`` and the Python bindings (slow). Either way the
loop runs on the XLA path, with the same tick, integrator, statuses, records and metrics as
every other plant. The generated-C backend (:mod:`.native`) translates the FFI call into a call of the handler
library's plain C entry point ``tb_mj_forward_c`` (:mod:`.jaxpr_to_c`) and links that library
(:func:`link_arguments`): the whole tick, controller and MuJoCo, runs in C with no Python per
tick. Without the handler (no C++ compiler: the ``pure_callback`` path) ``backend="auto"`` runs
the XLA path and says so in ``backend_reason``; ``backend="native"`` refuses.
"""

from __future__ import annotations

import jax

from ..plants.mujoco import MujocoPlant
from ._cache import program_cache

__all__ = ["mujoco_plants", "translatable", "xla_reason", "link_arguments", "NATIVE_NOTE"]

NATIVE_NOTE = "the MuJoCo plant's mj_forward is called from the generated C through libmujoco"


def mujoco_plants(system) -> list[MujocoPlant]:
    """The :class:`MujocoPlant` blocks of ``system`` (e.g. both sides of a ``ParameterSwitch``;
    found once per loop object, in the :class:`~timebound.sim.ProgramCache` in use)."""
    memo = program_cache().mujoco_by_loop
    hit = memo.get(system)
    if hit is None:
        nodes = jax.tree.leaves(system, is_leaf=lambda node: isinstance(node, MujocoPlant))
        hit = memo.put(system, (), tuple(node for node in nodes if isinstance(node, MujocoPlant)))
    return list(hit)


def translatable(plants: list[MujocoPlant]) -> bool:
    """Whether the generated C can call these plants' MuJoCo (each has its FFI handler library)."""
    return all(p.model.ffi is not None for p in plants)


def xla_reason(plants: list[MujocoPlant]) -> str:
    """Why a loop with these MuJoCo plants runs on the XLA path, and how MuJoCo is called."""
    paths = sorted({p.model.path for p in plants})
    return (
        "the loop holds a MuJoCo plant without the C handler library, so the generated-C backend cannot call it; "
        f"the XLA path runs it, with MuJoCo's forward dynamics as {' / '.join(paths)}"
    )


def link_arguments(system) -> tuple[str, ...]:
    """What a native program of ``system`` links for its MuJoCo plants: the FFI handler library
    (whose ``tb_mj_forward_c`` the generated C calls) and ``libmujoco``'s folder as run path;
    nothing for a loop without one."""
    libs: list[str] = []
    for plant in mujoco_plants(system):
        ffi = plant.model.ffi
        if ffi is not None and str(ffi.path) not in libs:
            libs += [str(ffi.path), f"-Wl,-rpath,{ffi.path.parent}", f"-Wl,-rpath,{ffi.mujoco_dir}"]
    return tuple(libs)
