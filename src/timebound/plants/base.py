"""The plant protocol: ``dynamics(t, x, u, w) -> xdot``."""

from __future__ import annotations

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._validate import TypedFields


class AbstractPlant(TypedFields, eqx.Module):
    """A continuous-time plant ``x' = f(t, x, u, w)``.

    ``u`` is the actuator output (after any actuator block) and ``w`` the exogenous
    input (disturbance) in the same channel unless the plant documents otherwise.
    Subclasses are final; their parameters are PyTree leaves, so batches over them are
    a ``vmap`` away.
    """

    @property
    @abc.abstractmethod
    def n_states(self) -> int: ...

    @property
    @abc.abstractmethod
    def n_inputs(self) -> int: ...

    @abc.abstractmethod
    def dynamics(
        self, t: Float[Array, ""], x: Float[Array, " nx"], u: Float[Array, " nu"], w: Float[Array, " nu"]
    ) -> Float[Array, " nx"]: ...

    def position(self, x: Float[Array, " nx"]) -> Float[Array, " ny"]:
        """The tracked output compared with the reference (default: the whole state)."""
        return x

    def signals(self, x: Float[Array, " nx"]) -> dict[str, Array]:
        """Named views of the state for results (default: ``{"x": x}``)."""
        return {"x": x}

    def units(self) -> dict[str, str]:
        """Units of :meth:`signals`, of the input ``u`` and of the disturbance ``d``."""
        return {"x": "", "u": "", "d": ""}

    def applied_input(self, t: Float[Array, ""], u: Float[Array, " nu"]) -> Float[Array, " nu"]:
        """The input the plant's dynamics actually applies when given ``u`` (the actuator's
        output): ``u`` itself unless the plant limits it (a MuJoCo motor's ``ctrlrange``).
        Recorded as ``u_applied``; :meth:`dynamics` still receives ``u``."""
        return u


class ParameterSwitch(AbstractPlant):
    """Plant whose parameters jump from ``before`` to ``after`` at ``t_switch``.

    Models a payload picked up at a known time (zhao2010, Case 3). ``before`` and
    ``after`` must be the same plant class with the same structure.
    """

    before: AbstractPlant
    after: AbstractPlant
    t_switch: Float[Array, ""]

    def __init__(self, before: AbstractPlant, after: AbstractPlant, t_switch: float):
        if jax.tree.structure(before) != jax.tree.structure(after):
            raise ValueError("ParameterSwitch: 'before' and 'after' must have the same structure")
        self.before = before
        self.after = after
        self.t_switch = jnp.asarray(t_switch, dtype=float)

    def active(self, t: Float[Array, ""]) -> AbstractPlant:
        return jax.tree.map(lambda a, b: jnp.where(t >= self.t_switch, b, a), self.before, self.after)

    @property
    def n_states(self) -> int:
        return self.before.n_states

    @property
    def n_inputs(self) -> int:
        return self.before.n_inputs

    def dynamics(self, t, x, u, w):
        return self.active(t).dynamics(t, x, u, w)

    def position(self, x):
        return self.before.position(x)

    def signals(self, x):
        return self.before.signals(x)

    def units(self):
        return self.before.units()

    def applied_input(self, t, u):
        return self.active(t).applied_input(t, u)
