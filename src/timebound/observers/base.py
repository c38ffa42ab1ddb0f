"""The observer protocol. The block holds no state: its state is returned by ``init``
and carried by the simulator."""

from __future__ import annotations

import abc

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float, PyTree


class AbstractObserver(eqx.Module):
    """A continuous-time observer ``s' = f(t, s, y, u)`` with output ``d_hat = h(s, y)``.

    ``y`` is the measurement, ``u`` the commanded control (before the actuator).
    """

    @abc.abstractmethod
    def init(self, y0: Float[Array, " ny"]) -> PyTree: ...

    @abc.abstractmethod
    def estimate(self, s: PyTree, y: Float[Array, " ny"]) -> PyTree: ...

    @abc.abstractmethod
    def deriv(self, t: Float[Array, ""], s: PyTree, y: Float[Array, " ny"], u: Float[Array, " nu"]) -> PyTree: ...

    def signals(self, s: PyTree, y: Float[Array, " ny"]) -> dict[str, Array]:
        """Extra signals recorded in results (default: none)."""
        return {}


class NoObserver(AbstractObserver):
    """No observer: ``d_hat = 0`` of the given size."""

    n: int = eqx.field(static=True, default=1)

    def init(self, y0):
        return jnp.zeros((0,))

    def estimate(self, s, y):
        return jnp.zeros(self.n)

    def deriv(self, t, s, y, u):
        return s
