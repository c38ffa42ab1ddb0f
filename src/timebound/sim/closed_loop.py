"""Closed-loop assembly: plant + actuator + sensor + observer + controller + reference + disturbance.

Evaluation order within one evaluation (fixed, and tested):
measure ``y = sensor(t, x)`` → observer estimate ``d_hat = observer.estimate(s_o, y)`` →
control ``u = controller.control(t, s_c, y, ref, d_hat)`` → derivatives of the plant
(with ``actuator(t, u)`` and ``disturbance(t, x)``), the observer and the controller.
"""

from __future__ import annotations

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, PyTree

from ..actuators import AbstractActuator, IdealActuator
from ..controllers.base import AbstractController
from ..observers.base import AbstractObserver
from ..plants.base import AbstractPlant
from ..sensors import AbstractSensor, FullState
from ..signals import AbstractDisturbance, AbstractReference


class LoopState(NamedTuple):
    x: Array
    observer: PyTree
    controller: PyTree


class LoopOutputs(NamedTuple):
    y: Array
    d_hat: PyTree
    ref: Array
    u: Array


class ClosedLoop(eqx.Module):
    """A closed loop; every block is an immutable module, every state is explicit."""

    plant: AbstractPlant
    controller: AbstractController
    reference: AbstractReference
    observer: AbstractObserver | None = None
    actuator: AbstractActuator = IdealActuator()
    disturbance: AbstractDisturbance | None = None
    sensor: AbstractSensor = FullState()

    def init(self, x0: Array) -> LoopState:
        x0 = jnp.asarray(x0, dtype=float)
        y0 = self.sensor(jnp.asarray(0.0), x0)
        s_o = jnp.zeros((0,)) if self.observer is None else self.observer.init(y0)
        ref0 = self.reference.derivatives(jnp.asarray(0.0), self.controller.ref_order)
        s_c = self.controller.init(y0, ref0)
        return LoopState(x0, s_o, s_c)

    def disturbance_at(self, t, x) -> Array:
        if self.disturbance is None:
            return jnp.zeros(self.plant.n_inputs)
        return jnp.broadcast_to(self.disturbance(t, x), (self.plant.n_inputs,))

    def outputs(self, t, X: LoopState) -> LoopOutputs:
        y = self.sensor(t, X.x)
        d_hat = jnp.zeros(self.plant.n_inputs) if self.observer is None else self.observer.estimate(X.observer, y)
        ref = self.reference.derivatives(t, self.controller.ref_order)
        u = self.controller.control(t, X.controller, y, ref, d_hat)
        return LoopOutputs(y, d_hat, ref, u)

    def derivatives(self, t, X: LoopState, out: LoopOutputs) -> LoopState:
        w = self.disturbance_at(t, X.x)
        dx = self.plant.dynamics(t, X.x, self.actuator(t, out.u), w)
        if self.observer is None:
            ds_o = X.observer
        else:
            ds_o = self.observer.deriv(t, X.observer, out.y, out.u)
        ds_c = self.controller.deriv(t, X.controller, out.y, out.ref, out.d_hat)
        return LoopState(dx, ds_o, ds_c)

    def continuous_field(self, t, X: LoopState) -> LoopState:
        return self.derivatives(t, X, self.outputs(t, X))

    def record(self, t, X: LoopState, out: LoopOutputs) -> dict[str, Array]:
        """Signals saved in results at a tick."""
        rec = dict(self.plant.signals(X.x))
        rec["u"] = out.u
        rec["u_applied"] = self.actuator(t, out.u)
        rec["d"] = self.disturbance_at(t, X.x)
        rec["d_hat"] = out.d_hat
        rec["ref"] = out.ref[0]
        rec["e"] = self.plant.position(X.x) - out.ref[0]
        rec.update(self.controller.signals(t, X.controller, out.y, out.ref, out.d_hat))
        if self.observer is not None:
            rec.update(self.observer.signals(X.observer, out.y))
        return rec


def tree_all_finite(tree) -> Array:
    leaves = [jnp.all(jnp.isfinite(leaf)) for leaf in jax.tree.leaves(tree)]
    return jnp.all(jnp.stack(leaves)) if leaves else jnp.asarray(True)
