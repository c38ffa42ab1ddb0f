"""Fixed-step integrators over PyTree states (explicit Euler, Heun, classical RK4).

Core numerics, shared by the simulator (:mod:`timebound.sim`) and the offline runs of
the blocks themselves (:func:`timebound.differentiators.differentiate`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import jax
import jax.numpy as jnp

Solver = Literal["rk4", "euler", "heun"]


def _axpy(a, x, y):
    return jax.tree.map(lambda xi, yi: yi + a * xi, x, y)


def euler_step(f: Callable, t, X, h):
    return _axpy(h, f(t, X), X)


def heun_step(f: Callable, t, X, h):
    k1 = f(t, X)
    k2 = f(t + h, _axpy(h, k1, X))
    return jax.tree.map(lambda x, a, b: x + 0.5 * h * (a + b), X, k1, k2)


def rk4_step(f: Callable, t, X, h):
    """Classical RK4: ``X + h/6 (k1 + 2 k2 + 2 k3 + k4)``, ``k_i = f(t + c_i h, X + c_i h k_{i-1})``,
    ``c = (0, 1/2, 1/2, 1)``.

    The four stages are one loop body (a ``fori_loop`` over the stage index), so ``f`` is
    traced and compiled once per step instead of four times: a 7-joint arm's forward
    dynamics is a few hundred XLA kernels, and four inlined copies dominated the compile
    time. The arithmetic is that of the written-out formula, operation by operation
    (``X + (c h) k``, then ``((k1 + 2 k2) + 2 k3) + k4``); the C translation of the
    native backend unrolls the loop back into four stages.
    """

    def stage(i, carry):
        k_prev, acc = carry
        c = jnp.where(i == 0, 0.0, jnp.where(i == 3, 1.0, 0.5))
        Xi = jax.tree.map(lambda x, k: jnp.where(i == 0, x, x + (c * h) * k), X, k_prev)
        k = f(t + c * h, Xi)
        w = jnp.where(i == 3, 1.0, 2.0)
        acc = jax.tree.map(lambda a, ki: jnp.where(i == 0, ki, a + w * ki), acc, k)
        return k, acc

    zeros = jax.tree.map(jnp.zeros_like, X)
    _, acc = jax.lax.fori_loop(0, 4, stage, (zeros, zeros))
    return jax.tree.map(lambda x, a: x + (h / 6.0) * a, X, acc)


STEPPERS: dict[str, Callable] = {"rk4": rk4_step, "euler": euler_step, "heun": heun_step}
