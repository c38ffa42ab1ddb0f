"""Many runs of different closed loops, batched by structure: :func:`simulate_many`."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import jax
import numpy as np

from .closed_loop import ClosedLoop
from .config import SimConfig
from .result import Result
from .simulate import simulate, simulate_batch, stack_systems

__all__ = ["RunItem", "simulate_many", "structure_key"]


@dataclasses.dataclass(frozen=True)
class RunItem:
    """One run to simulate: its name, closed loop, initial state and config."""

    key: str
    system: ClosedLoop
    x0: np.ndarray
    config: SimConfig


def structure_key(system: ClosedLoop):
    """What decides whether two loops share one compiled program: the tree structure (block
    types and static fields) and the shape of every leaf (values are run-time inputs)."""
    leaves, treedef = jax.tree.flatten(system)
    return treedef, tuple(np.shape(leaf) for leaf in leaves)


def simulate_many(items: Sequence[RunItem]) -> Mapping[str, Result]:
    """Simulate every item; the runs whose loops share a structure and a config are one
    compiled, vmapped batch (``simulate_batch(stack_systems(...), vary_system=True)``), a run
    alone is a :func:`simulate`. Returns the results by ``key``, each named by its key, in
    the order they were computed: batch by batch (in the order of each batch's first item),
    the items of a batch in their order.

    Arguments:
        items: the runs; keys must be unique.

    Returns:
        ``{key: Result}``, batch by batch.
    """
    keys = [it.key for it in items]
    if len(set(keys)) != len(keys):
        dup = sorted({k for k in keys if keys.count(k) > 1})
        raise ValueError(f"simulate_many: keys must be unique; repeated: {dup}")
    groups: dict = {}
    for it in items:
        groups.setdefault((structure_key(it.system), it.config), []).append(it)
    out: dict[str, Result] = {}
    for (_, cfg), group in groups.items():
        if len(group) == 1:
            results = [simulate(group[0].system, group[0].x0, cfg, name=group[0].key)]
        else:
            batch = simulate_batch(stack_systems([g.system for g in group]), np.stack([g.x0 for g in group]), cfg, vary_system=True)
            results = [batch[i] for i in range(len(group))]
        for it, res in zip(group, results):
            res.name = it.key
            out[it.key] = res
    return out
