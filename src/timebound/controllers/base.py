"""The controller protocol."""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float, PyTree


class AbstractController(eqx.Module):
    """``u = k(t, s, y, ref, d_hat)`` with internal state ``s' = f(t, s, y, ref, d_hat)``.

    ``ref`` has shape ``(ref_order + 1, n)``: the reference and its first ``ref_order``
    time derivatives, computed by autodiff from the reference function. ``d_hat`` is the
    observer's estimate (zeros without an observer). A controller may hold its own
    nominal plant model; model uncertainty is the difference from the simulated plant.
    Stateless controllers keep the default ``init``/``deriv``.
    """

    ref_order: ClassVar[int] = 2

    def init(self, y0: Float[Array, " ny"], ref0: Float[Array, "k n"]) -> PyTree:
        return jnp.zeros((0,))

    @abc.abstractmethod
    def control(
        self, t: Float[Array, ""], s: PyTree, y: Float[Array, " ny"], ref: Float[Array, "k n"], d_hat: PyTree
    ) -> Float[Array, " nu"]: ...

    def deriv(self, t, s, y, ref, d_hat) -> PyTree:
        return jnp.zeros_like(s)

    def signals(self, t, s, y, ref, d_hat) -> dict[str, Array]:
        """Extra signals recorded in results, e.g. sliding variables (default: none)."""
        return {}
