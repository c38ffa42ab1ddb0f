"""How the simulator runs a MuJoCo plant (:class:`~timebound.plants.mujoco.MujocoPlant`).

The plant's forward dynamics is MuJoCo's ``mj_forward``, called from the JAX tick as an XLA
FFI call of ``libmujoco`` (``plants/_mujoco_ffi.py``; C speed, no Python per call) or, without
a C++ compiler, through ``jax.pure_callback`` and the Python bindings (slow). Either way the
loop runs on the XLA path, with the same tick, integrator, statuses, records and metrics as
every other plant. The generated-C backend (:mod:`.native`) has no MuJoCo driver:
``backend="auto"`` says so in ``backend_reason``, ``backend="native"`` refuses.
"""

from __future__ import annotations

import jax

from ..plants.mujoco import MujocoPlant

__all__ = ["mujoco_plants", "xla_reason"]


def mujoco_plants(system) -> list[MujocoPlant]:
    """The :class:`MujocoPlant` blocks of ``system`` (e.g. both sides of a ``ParameterSwitch``)."""
    nodes = jax.tree.leaves(system, is_leaf=lambda node: isinstance(node, MujocoPlant))
    return [node for node in nodes if isinstance(node, MujocoPlant)]


def xla_reason(plants: list[MujocoPlant]) -> str:
    """Why a loop with these MuJoCo plants runs on the XLA path, and how MuJoCo is called."""
    paths = sorted({p.model.path for p in plants})
    return (
        "the loop holds a MuJoCo plant: the generated-C backend has no MuJoCo driver, so the XLA path runs it, "
        f"with MuJoCo's forward dynamics as {' / '.join(paths)}"
    )
