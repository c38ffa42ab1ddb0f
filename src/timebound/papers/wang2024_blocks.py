"""Scenario blocks of Wang et al. (2024), *Fixed-Time Sliding Mode Control for Robotic
Manipulators Based on Disturbance Observer* (doi:10.1155/2024/1263459; spec-001).

* :class:`TipForceDisturbance` — the paper's external disturbance: a force ``f(t)`` at the
  arm's tip, mapped to the joints by the tip Jacobian, plus a joint torque ``tau_e(t)``,
  entering as ``M q'' + C q' + G + J^T(q) f + tau_e = tau`` (spec-001 §3.1). In the
  simulator's channel (``M q'' + C q' + G = tau + w``) that is ``w = -(J^T f + tau_e)``,
  and the lumped acceleration disturbance of eq. (6) is ``varpi = M^{-1} w``.
* block factories for the FTDO (21), the integral FTSM (11)/(26) + (13)/(28), the
  placeholder comparator of ref. [30] and the tip-force disturbance.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Literal

import jax.numpy as jnp
from jaxtyping import Array, Float

from ..controllers.ftsm import IntegralFTSM, ReferenceFTSM30
from ..observers.ftdo import FTDO
from ..plants import AbstractManipulator, TwoLinkArm
from ..scenarios.registry import register_block
from ..signals import AbstractDisturbance, SinusoidalDisturbance

__all__ = ["TipForceDisturbance", "ratio"]

Num = float | str
Vec = float | list[float]


def ratio(v: Num) -> float:
    """A number or an exact ratio written as a string, e.g. ``"7/9"`` (the paper's odd/odd
    exponent ratios)."""
    if isinstance(v, str):
        try:
            return float(Fraction(v.strip()))
        except (ValueError, ZeroDivisionError):
            raise ValueError(f"{v!r}: must be a number or a ratio 'p/q'") from None
    return float(v)


class TipForceDisturbance(AbstractDisturbance):
    """``w(t, x) = -(J(q)^T f(t) + tau_e(t))`` (Wang et al. 2024, Section 5; spec-001 §3.1).

    ``arm`` supplies the tip Jacobian ``J(q)`` (any plant with ``tip_jacobian``) and the
    mass matrix used by :meth:`lumped_acceleration`; ``force`` and ``torque`` are
    disturbances of time (their ``x`` argument is ignored by the paper's sinusoids).
    """

    arm: TwoLinkArm
    force: AbstractDisturbance
    torque: AbstractDisturbance

    def __init__(self, arm, force: AbstractDisturbance, torque: AbstractDisturbance):
        if not (isinstance(arm, AbstractManipulator) and hasattr(arm, "tip_jacobian")):
            raise ValueError(f"TipForceDisturbance.arm={type(arm).__name__}: must be a manipulator with tip_jacobian(q)")
        self.arm, self.force, self.torque = arm, force, torque

    def __call__(self, t, x) -> Float[Array, " n"]:
        n = self.arm.n_joints
        q = x[:n]
        return -(self.arm.tip_jacobian(q).T @ self.force(t, x) + self.torque(t, x))

    def lumped_acceleration(self, t, x) -> Float[Array, " n"]:
        """``varpi = -M^{-1}(q) [J^T(q) f(t) + tau_e(t)]`` of eq. (6)."""
        q = x[: self.arm.n_joints]
        return jnp.linalg.solve(self.arm.mass_matrix(q), self(t, x))


# --- block factories -------------------------------------------------------------------
@register_block("disturbance", "tip_force_and_joint_torque")
def _tip_force(
    arm: AbstractManipulator,
    force_amplitude: Vec = 0.3,
    force_omega: Vec = 1.0,
    force_phase: Vec = [0.0, 1.5707963267948966],  # noqa: B006  (sin t, cos t)
    torque_amplitude: Vec = 0.1,
    torque_omega: Vec = 1.0,
    torque_phase: Vec = [0.0, 1.5707963267948966],  # noqa: B006
) -> TipForceDisturbance:
    n = arm.n_joints

    def vec(v):
        return jnp.broadcast_to(jnp.asarray(v, dtype=float), (n,))

    f = SinusoidalDisturbance(vec(force_amplitude), vec(force_omega), vec(force_phase))
    te = SinusoidalDisturbance(vec(torque_amplitude), vec(torque_omega), vec(torque_phase))
    return TipForceDisturbance(arm, f, te)


@register_block("observer", "ftdo")
def _ftdo(
    model: AbstractManipulator,
    mu1: Vec,
    mu2: Vec,
    mu3: Vec,
    mu4: Vec,
    lambda1: Num,
    lambda2: Num,
    lambda3: Num = 5.0,
    switching: Literal["tanh", "sign"] = "tanh",
    initial_error: Vec | None = None,
) -> FTDO:
    return FTDO(model, mu1, mu2, mu3, mu4, ratio(lambda1), ratio(lambda2), ratio(lambda3),
                switching=switching, initial_error=initial_error)


@register_block("controller", "integral_ftsm")
def _integral_ftsm(
    model: AbstractManipulator,
    alpha1: Vec,
    alpha2: Vec,
    beta1: Vec,
    beta2: Vec,
    r_low: Num,
    r_high: Num,
    k1: Vec,
    p_high: Num,
    k2: Vec,
    p_low: Num,
    k3: Vec = 0.0,
    k4: Vec = 0.0,
    lambda3: Num = 5.0,
    initial_surface: Vec | None = None,
) -> IntegralFTSM:
    return IntegralFTSM(model, alpha1, alpha2, beta1, beta2, ratio(r_low), ratio(r_high), k1, ratio(p_high),
                        k2, ratio(p_low), k3, k4, ratio(lambda3), initial_surface)


@register_block("controller", "reference_ftsm30_placeholder")
def _ref30(
    model: AbstractManipulator,
    alpha1: Vec,
    beta1: Vec,
    r_low: Num,
    r_high: Num,
    k1: Vec,
    p_high: Num,
    k2: Vec,
    p_low: Num,
    k4: Vec,
    lambda3: Num = 5.0,
    e1_floor: float = 1e-9,
    switching: Literal["sign", "tanh"] = "sign",
) -> ReferenceFTSM30:
    return ReferenceFTSM30(model, alpha1, beta1, ratio(r_low), ratio(r_high), k1, ratio(p_high), k2, ratio(p_low),
                           k4, ratio(lambda3), e1_floor, switching)



