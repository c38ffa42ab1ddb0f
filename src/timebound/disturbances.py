"""Physical disturbances that depend on the plant state ``w(t, x)``.

The simulator adds ``w`` in the plant's input channel (``M q'' + C q' + G = tau + w`` for a
manipulator). Pure functions of time (sinusoids, windows, noise) are in
:mod:`timebound.signals`; the blocks here need the state, or a plant model, to map a
physical load into that channel:

* :class:`TipForceDisturbance` — a force at the arm's tip through the tip Jacobian, plus a
  joint torque (Wang et al. 2024, Section 5; docs/papers/wang2024.md, docs/papers/wang2024.md §3.1);
* :class:`ViscousLoad` — a velocity-proportional load torque ``w = -c q'`` (the load of the
  predefined-time servo study, docs/papers/ptsmc2025.md, docs/papers/ptsmc2025.md §8).
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

from . import _config  # noqa: F401
from .plants.manipulator import AbstractManipulator
from .signals import AbstractDisturbance

__all__ = ["TipForceDisturbance", "ViscousLoad"]


class TipForceDisturbance(AbstractDisturbance):
    """``w(t, x) = -(J(q)^T f(t) + tau_e(t))`` (Wang et al. 2024, Section 5; docs/papers/wang2024.md §3.1).

    The paper's disturbance enters as ``M q'' + C q' + G + J^T(q) f + tau_e = tau``: in the
    simulator's channel (``M q'' + C q' + G = tau + w``) that is ``w = -(J^T f + tau_e)``, and
    the lumped acceleration disturbance of the paper's eq. (6) is ``varpi = M^{-1} w``.
    ``arm`` supplies the tip Jacobian ``J(q)`` (any manipulator with ``tip_jacobian``) and
    the mass matrix used by :meth:`lumped_acceleration`; ``force`` and ``torque`` are
    disturbances of time (their ``x`` argument is ignored by the paper's sinusoids).
    """

    arm: AbstractManipulator
    force: AbstractDisturbance
    torque: AbstractDisturbance

    def __init__(self, arm: AbstractManipulator, force: AbstractDisturbance, torque: AbstractDisturbance):
        if not (isinstance(arm, AbstractManipulator) and hasattr(arm, "tip_jacobian")):
            raise ValueError(f"TipForceDisturbance.arm={type(arm).__name__}: must be a manipulator with tip_jacobian(q)")
        self.arm, self.force, self.torque = arm, force, torque

    def __call__(self, t, x) -> Float[Array, " n"]:
        q = x[: self.arm.n_joints]
        return -(self.arm.tip_jacobian(q).T @ self.force(t, x) + self.torque(t, x))

    def lumped_acceleration(self, t, x) -> Float[Array, " n"]:
        """``varpi = -M^{-1}(q) [J^T(q) f(t) + tau_e(t)]`` of the paper's eq. (6).

        Arguments:
            t: time [s].
            x: plant state ``(q, q')``.

        Returns:
            the disturbance as a joint acceleration, shape ``(n,)``.
        """
        q = x[: self.arm.n_joints]
        return jnp.linalg.solve(self.arm.mass_matrix(q), self(t, x))


class ViscousLoad(AbstractDisturbance):
    """``w = -c q'``: a velocity-proportional load torque, on the left-hand side of the plant
    (docs/papers/ptsmc2025.md §8: ``tau_d = [2 sin t + 0.5 q1'; 2 cos t + 0.5 q2']``). The state is
    ``x = (q, q')`` with ``n`` = the length of ``coefficient`` channels."""

    coefficient: Float[Array, " n"]

    def __init__(self, coefficient):
        c = jnp.atleast_1d(jnp.asarray(coefficient, dtype=float))
        if c.ndim != 1:
            raise ValueError(f"ViscousLoad.coefficient={coefficient!r}: must be a number or a vector")
        self.coefficient = c

    def __call__(self, t, x):
        n = self.coefficient.shape[0]
        return -self.coefficient * x[n : 2 * n]
