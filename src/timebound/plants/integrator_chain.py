"""Integrator chains ``x_i' = x_{i+1}``, ``x_n' = g(x, t) u + f(x, t) + w`` (auv2019, eq. (1))."""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._validate import check_int
from .base import AbstractPlant


class IntegratorChain(AbstractPlant):
    """Single-input ``order``-th order integrator chain.

    ``f`` and ``g`` are optional plain functions ``(t, x) -> scalar``; by default
    ``f = 0`` and ``g = 1`` (the pure chain, e.g. a double integrator for ``order = 2``).
    The tracked output is ``x_1``.
    """

    order: int = eqx.field(static=True, converter=lambda v: int(v) if isinstance(v, np.integer) else v)
    f: Callable | None = eqx.field(static=True, default=None)
    g: Callable | None = eqx.field(static=True, default=None)

    def __check_init__(self):
        check_int("IntegratorChain", "order", self.order)  # IntegratorChain(2.5) or (True) is an error

    @property
    def n_states(self) -> int:
        return self.order

    @property
    def n_inputs(self) -> int:
        return 1

    def dynamics(self, t, x, u, w):
        gain = 1.0 if self.g is None else self.g(t, x)
        drift = 0.0 if self.f is None else self.f(t, x)
        top = gain * u[0] + drift + w[0]
        return jnp.concatenate([x[1:], jnp.atleast_1d(top)])

    def position(self, x):
        return x[:1]

    def signals(self, x):
        return {"x": x}

    def units(self):
        return {"x": "", "u": "", "d": ""}
