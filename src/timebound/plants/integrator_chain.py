"""Integrator chains ``x_i' = x_{i+1}``, ``x_n' = g(x, t) u + f(x, t) + w`` (seed 002, eq. (1))."""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax.numpy as jnp

from .base import AbstractPlant


class IntegratorChain(AbstractPlant):
    """Single-input ``order``-th order integrator chain.

    ``f`` and ``g`` are optional plain functions ``(t, x) -> scalar``; by default
    ``f = 0`` and ``g = 1`` (the pure chain, e.g. a double integrator for ``order = 2``).
    The tracked output is ``x_1``.
    """

    order: int = eqx.field(static=True)
    f: Callable | None = eqx.field(static=True, default=None)
    g: Callable | None = eqx.field(static=True, default=None)

    def __check_init__(self):
        if self.order < 1:
            raise ValueError(f"order={self.order!r}: must be >= 1")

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
