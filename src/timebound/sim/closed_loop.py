"""Closed-loop assembly: plant + actuator + sensor + observer + controller + reference + disturbance.

Evaluation order within one evaluation (fixed, and tested):
measure ``y = sensor(t, x)`` → observer estimate ``d_hat = observer.estimate(s_o, y)`` →
control ``u = controller.control(t, s_c, y, ref, d_hat)`` → derivatives of the plant
(with ``actuator(t, u)`` and ``disturbance(t, x)``), the observer and the controller.

"No observer" and "no disturbance" have one spelling inside a loop: ``None``. A
:class:`~timebound.observers.NoObserver` or a :class:`~timebound.signals.Zero`
disturbance given to :class:`ClosedLoop` is normalised to ``None`` at construction (both
mean ``d_hat = 0`` and ``w = 0`` of the plant's input size).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, PyTree

from ..actuators import AbstractActuator, IdealActuator
from ..controllers.base import AbstractController
from ..observers.base import AbstractObserver, NoObserver
from ..plants.base import AbstractPlant
from ..sensors import AbstractSensor, FullState
from ..signals import AbstractDisturbance, AbstractReference, Zero
from ._cache import program_cache
from ._leaves import TRACER_ERRORS


class LoopState(NamedTuple):
    x: Array
    observer: PyTree
    controller: PyTree


class LoopOutputs(NamedTuple):
    y: Array
    d_hat: PyTree
    ref: Array
    u: Array


class LoopShapeError(ValueError):
    """A block's input or output size does not fit the plant; the message names the
    block (``field``), the block type (``value``) and the rule."""

    def __init__(self, field: str, value: Any, rule: str):
        self.field, self.value, self.rule = field, value, rule
        super().__init__(f"ClosedLoop.{field} = {value}: {rule}")


class ClosedLoop(eqx.Module):
    """A closed loop; every block is an immutable module, every state is explicit."""

    plant: AbstractPlant
    controller: AbstractController
    reference: AbstractReference
    observer: AbstractObserver | None = None
    actuator: AbstractActuator = IdealActuator()
    disturbance: AbstractDisturbance | None = None
    sensor: AbstractSensor = FullState()

    def __post_init__(self):
        if isinstance(self.observer, NoObserver):
            self.observer = None
        if isinstance(self.disturbance, Zero):
            self.disturbance = None

    def init(self, x0: Array) -> LoopState:
        x0 = jnp.asarray(x0, dtype=float)
        y0 = self.sensor(jnp.asarray(0.0), x0)
        ref0 = self.reference.derivatives(jnp.asarray(0.0), self.controller.ref_order)
        s_o, s_c = self.law_init(y0, ref0)
        return LoopState(x0, s_o, s_c)

    def law_init(self, y0, ref0) -> tuple[PyTree, PyTree]:
        """The observer's and the controller's initial states from the first measurement
        ``y0`` and reference ``ref0`` (the law's part of :meth:`init`)."""
        s_o = jnp.zeros((0,)) if self.observer is None else self.observer.init(y0)
        return s_o, self.controller.init(y0, ref0)

    def disturbance_at(self, t, x) -> Array:
        if self.disturbance is None:
            return jnp.zeros(self.plant.n_inputs)
        return jnp.broadcast_to(self.disturbance(t, x), (self.plant.n_inputs,))

    def outputs(self, t, X: LoopState) -> LoopOutputs:
        y = self.sensor(t, X.x)
        return self.law_outputs(t, X.observer, X.controller, y, self.reference.derivatives(t, self.controller.ref_order))

    def law_outputs(self, t, s_o, s_c, y, ref) -> LoopOutputs:
        """The law's part of :meth:`outputs`: ``d_hat`` from the observer state ``s_o`` and
        the measurement ``y``, then ``u`` from the controller state ``s_c``, ``y``, the
        reference ``ref`` and ``d_hat``."""
        d_hat = jnp.zeros(self.plant.n_inputs) if self.observer is None else self.observer.estimate(s_o, y)
        u = self.controller.control(t, s_c, y, ref, d_hat)
        return LoopOutputs(y, d_hat, ref, u)

    def derivatives(self, t, X: LoopState, out: LoopOutputs) -> LoopState:
        dx = self.plant_derivative(t, X.x, out.u)
        ds_o, ds_c = self.law_derivatives(t, X.observer, X.controller, out)
        return LoopState(dx, ds_o, ds_c)

    def plant_derivative(self, t, x, u) -> Array:
        """The plant's part of :meth:`derivatives`: ``x'`` under the commanded input ``u``
        (through the actuator) and the disturbance."""
        w = self.disturbance_at(t, x)
        return self.plant.dynamics(t, x, self.actuator(t, u), w)

    def law_derivatives(self, t, s_o, s_c, out: LoopOutputs) -> tuple[PyTree, PyTree]:
        """The law's part of :meth:`derivatives`: the observer's and the controller's state
        derivatives given the held outputs ``out`` (they do not read the plant state)."""
        if self.observer is None:
            ds_o = s_o
        else:
            ds_o = self.observer.deriv(t, s_o, out.y, self.observer_input(t, out.u))
        ds_c = self.controller.deriv(t, s_c, out.y, out.ref, out.d_hat)
        return ds_o, ds_c

    def observer_input(self, t, u: Array) -> Array:
        """The input the observer sees: ``u`` as commanded, or :meth:`applied_input` when the
        observer was built with ``input = "applied"``."""
        if self.observer is not None and self.observer.input == "applied":
            return self.applied_input(t, u)
        return u

    def applied_input(self, t, u: Array) -> Array:
        """What reaches the plant's dynamics for the command ``u``: ``actuator(t, u)``, then
        the plant's own limit (:meth:`~timebound.plants.base.AbstractPlant.applied_input`,
        e.g. a MuJoCo motor's ``ctrlrange``). Recorded as ``u_applied``."""
        return self.plant.applied_input(t, self.actuator(t, u))

    def continuous_field(self, t, X: LoopState) -> LoopState:
        return self.derivatives(t, X, self.outputs(t, X))

    def in_domain(self, t, X: LoopState, out: LoopOutputs) -> Bool[Array, ""]:
        """Whether the controller's and the observer's states and inputs are inside the
        admissible sets the blocks declare (``in_domain``; default: everywhere)."""
        inside = jnp.all(jnp.asarray(self.controller.in_domain(t, X.controller, out.y, out.ref, out.d_hat), dtype=bool))
        if self.observer is not None:
            inside = inside & jnp.all(jnp.asarray(self.observer.in_domain(t, X.observer, out.y, self.observer_input(t, out.u)), dtype=bool))
        return inside

    def record(self, t, X: LoopState, out: LoopOutputs) -> dict[str, Array]:
        """Signals saved in results at a tick."""
        rec = dict(self.plant.signals(X.x))
        rec["u"] = out.u
        rec["u_applied"] = self.applied_input(t, out.u)
        rec["d"] = self.disturbance_at(t, X.x)
        rec["d_hat"] = out.d_hat
        rec["ref"] = out.ref[0]
        rec["e"] = self.plant.position(X.x) - out.ref[0]
        rec.update(self.controller.signals(t, X.controller, out.y, out.ref, out.d_hat))
        if self.observer is not None:
            rec.update(self.observer.signals(t, X.observer, out.y, self.observer_input(t, out.u)))
        return rec

    def check(self, x0, t0: float = 0.0) -> None:
        """Check, without tracing a run (``jax.eval_shape`` of each block), that every
        block's inputs and outputs fit the plant, starting from ``x0`` at ``t0``:

        * the reference gives ``(controller.ref_order + 1, n_pos)`` with ``n_pos`` the
          size of ``plant.position(x)``;
        * the controller's ``u``, the actuator's output and the disturbance (after
          broadcasting a scalar) have the plant's ``n_inputs`` entries;
        * the plant's derivative has ``n_states`` entries, and every block's state
          derivative has the shape of its state.

        Raises :class:`LoopShapeError` naming the block, its type and the rule. A loop
        structure that passed (same static parts, leaf shapes, ``x0`` shape and ``t0``) is
        not traced again."""
        arrays, static = eqx.partition(self, eqx.is_array)
        key = (jax.tree.structure(arrays), static, tuple(tuple(np.shape(a)) for a in jax.tree.leaves(arrays)), np.shape(x0), float(t0))
        checked = program_cache().checked_structures
        try:
            if key in checked:
                return
        except TypeError:  # an unhashable static part: check every time
            key = None
        self._check(x0, t0)
        if key is not None:
            checked.add(key)

    def _check(self, x0, t0: float) -> None:
        x0 = jax.ShapeDtypeStruct(np.shape(x0), jnp.float64)
        t = jnp.asarray(float(t0))
        nx, nu = self.plant.n_states, self.plant.n_inputs

        def shape_of(field, block, call, what):
            try:
                return jax.eval_shape(call)
            except (LoopShapeError, *TRACER_ERRORS):
                raise  # a tracer error: a float field used as a number (named by simulate)
            except Exception as exc:  # noqa: BLE001 - any failure of a block on these shapes
                msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                raise LoopShapeError(field, type(block).__name__, f"{what} fails on the plant's sizes (n_states={nx}, n_inputs={nu}): {msg}") from None

        def need(field, block, got, want, what):
            if tuple(got) != tuple(want):
                raise LoopShapeError(field, type(block).__name__, f"{what} has shape {tuple(got)}: must be {tuple(want)} for this plant (n_states={nx}, n_inputs={nu})")

        n_pos = shape_of("plant", self.plant, lambda: self.plant.position(jnp.zeros(x0.shape)), "position(x)").shape
        y = shape_of("sensor", self.sensor, lambda: self.sensor(t, jnp.zeros(x0.shape)), "sensor(t, x)")
        k = self.controller.ref_order
        ref = shape_of("reference", self.reference, lambda: self.reference.derivatives(t, k), f"derivatives(t, {k})")
        need("reference", self.reference, ref.shape, (k + 1,) + tuple(n_pos), f"[r, ..., r^({k})] (controller.ref_order = {k})")
        zeros = lambda sd: jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), sd)  # noqa: E731
        obs, ctrl = self.observer, self.controller
        if obs is None:
            s_o, d_hat = None, jax.ShapeDtypeStruct((nu,), jnp.float64)
        else:
            s_o = shape_of("observer", obs, lambda: obs.init(zeros(y)), "init(y0)")
            d_hat = shape_of("observer", obs, lambda: obs.estimate(zeros(s_o), zeros(y)), "estimate(s, y)")
        s_c = shape_of("controller", ctrl, lambda: ctrl.init(zeros(y), zeros(ref)), "init(y0, ref0)")
        u = shape_of("controller", ctrl, lambda: ctrl.control(t, zeros(s_c), zeros(y), zeros(ref), zeros(d_hat)), "control(t, s, y, ref, d_hat)")
        need("controller", ctrl, u.shape, (nu,), "u = control(t, s, y, ref, d_hat)")
        ua = shape_of("actuator", self.actuator, lambda: self.actuator(t, jnp.zeros((nu,))), "actuator(t, u)")
        need("actuator", self.actuator, ua.shape, (nu,), "actuator(t, u)")
        if self.disturbance is not None:
            w = shape_of("disturbance", self.disturbance, lambda: self.disturbance(t, jnp.zeros(x0.shape)), "disturbance(t, x)")
            if tuple(w.shape) not in ((), (1,), (nu,)):
                raise LoopShapeError("disturbance", type(self.disturbance).__name__, f"w(t, x) has shape {tuple(w.shape)}: must be (), (1,) or ({nu},) for this plant (n_inputs={nu})")
        dx = shape_of("plant", self.plant, lambda: self.plant.dynamics(t, jnp.zeros(x0.shape), jnp.zeros((nu,)), jnp.zeros((nu,))), "dynamics(t, x, u, w)")
        need("plant", self.plant, dx.shape, (nx,), "dynamics(t, x, u, w)")
        derivs = [("controller", ctrl, lambda: ctrl.deriv(t, zeros(s_c), zeros(y), zeros(ref), zeros(d_hat)), s_c, "deriv(t, s, y, ref, d_hat)")]
        if obs is not None:
            derivs.append(("observer", obs, lambda: obs.deriv(t, zeros(s_o), zeros(y), zeros(u)), s_o, "deriv(t, s, y, u)"))
        for field, block, call, state, what in derivs:
            ds = shape_of(field, block, call, what)
            got = [tuple(a.shape) for a in jax.tree.leaves(ds)]
            want = [tuple(a.shape) for a in jax.tree.leaves(state)]
            if jax.tree.structure(ds) != jax.tree.structure(state) or got != want:
                raise LoopShapeError(field, type(block).__name__, f"{what} returns shapes {got}: must match its state's shapes {want}")


def tree_all_finite(tree) -> Array:
    leaves = [jnp.all(jnp.isfinite(leaf)) for leaf in jax.tree.leaves(tree)]
    return jnp.all(jnp.stack(leaves)) if leaves else jnp.asarray(True)
