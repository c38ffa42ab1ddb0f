"""Fixed-step integrators over PyTree states (explicit Euler, Heun, classical RK4).

Core numerics, shared by the simulator (:mod:`timebound.sim`) and the offline runs of
the blocks themselves (:func:`timebound.differentiators.differentiate`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import jax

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
    k1 = f(t, X)
    k2 = f(t + 0.5 * h, _axpy(0.5 * h, k1, X))
    k3 = f(t + 0.5 * h, _axpy(0.5 * h, k2, X))
    k4 = f(t + h, _axpy(h, k3, X))
    return jax.tree.map(lambda x, a, b, c, d: x + (h / 6.0) * (a + 2.0 * b + 2.0 * c + d), X, k1, k2, k3, k4)


STEPPERS: dict[str, Callable] = {"rk4": rk4_step, "euler": euler_step, "heun": heun_step}
