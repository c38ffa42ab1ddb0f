"""Linear reference laws: PD on a chain and computed-torque PD on a manipulator."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ..plants.manipulator import AbstractManipulator
from .base import AbstractController


def _vec(v) -> Array:
    return jnp.atleast_1d(jnp.asarray(v, dtype=float))


class PD(AbstractController):
    """``u = r'' - kp (y_pos - r) - kd (y_vel - r') - d_hat`` for a plant whose measurement
    is ``y = (position, velocity)`` of ``n`` channels (a double integrator per channel)."""

    kp: Float[Array, " n"]
    kd: Float[Array, " n"]
    feedforward: bool = eqx.field(static=True, default=True)

    def __init__(self, kp, kd, feedforward: bool = True):
        self.kp, self.kd, self.feedforward = _vec(kp), _vec(kd), feedforward

    def control(self, t, s, y, ref, d_hat):
        n = ref.shape[1]
        e, ed = y[:n] - ref[0], y[n : 2 * n] - ref[1]
        ff = ref[2] if self.feedforward else 0.0
        return ff - self.kp * e - self.kd * ed - d_hat


class ComputedTorquePD(AbstractController):
    """Computed torque with a nominal model:
    ``tau = M0(q) (q_d'' - Kp e - Kd e') + C0(q, q') q' + G0(q) - d_hat`` (Spong & Vidyasagar)."""

    model: AbstractManipulator
    kp: Float[Array, " n"]
    kd: Float[Array, " n"]

    def __init__(self, model: AbstractManipulator, kp, kd):
        self.model, self.kp, self.kd = model, _vec(kp), _vec(kd)

    def control(self, t, s, y, ref, d_hat):
        n = self.model.n_joints
        q, qd = y[:n], y[n:]
        e, ed = q - ref[0], qd - ref[1]
        v = ref[2] - self.kp * e - self.kd * ed
        return self.model.inverse_dynamics(q, qd, v) - d_hat
