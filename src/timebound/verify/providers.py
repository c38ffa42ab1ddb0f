"""Bound providers: the theoretical settling time of each run of a campaign.

A provider is a callable ``(system, x0s, t0, t1, band) -> BoundBatch`` for a closed loop (one
system shared by the ``B`` runs) and initial states ``x0s`` of shape ``(B, n_states)``.
``t0``/``t1`` are the horizon and ``band`` the verified settling band (a bound may hold
only for bands above a precision of the design). It checks the theorem's hypotheses on the closed loop (exact model, set-point reference,
no disturbance, ...) and returns the bound per run, or "not applicable" with the failed
hypothesis. Providers are registered per controller class with
:func:`register_bound_provider` and found by ``bound.kind = "auto"``. A provider calls the
controller's own bound method (the controller "exposes its own bound for its gains"), so
verify checks that method, not a copy of it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "BoundBatch",
    "register_bound_provider",
    "find_bound_provider",
    "constant_bound",
    "no_bound",
    "reference_is_constant",
    "model_is_exact",
    "disturbance_is_zero",
    "actuator_is_ideal",
]


@dataclass(frozen=True)
class BoundBatch:
    """Bounds of ``B`` runs: ``value`` (nan where not applicable), ``applicable`` and one
    reason per run (``"not applicable, because ..."`` or the theorem's name)."""

    value: np.ndarray
    applicable: np.ndarray
    reason: tuple[str, ...]
    name: str

    @classmethod
    def not_applicable(cls, B: int, why: str, name: str) -> BoundBatch:
        return cls(np.full(B, np.nan), np.zeros(B, bool), (f"not applicable, because {why}",) * B, name)

    @classmethod
    def from_values(cls, values, name: str, ok_reason: str, applicable=None, why=None) -> BoundBatch:
        v = np.asarray(values, dtype=float).reshape(-1)
        app = np.isfinite(v) if applicable is None else (np.asarray(applicable, bool) & np.isfinite(v))
        reasons = tuple(ok_reason if a else f"not applicable, because {why[i] if why is not None else 'the bound is not finite'}" for i, a in enumerate(app))
        return cls(np.where(app, v, np.nan), app, reasons, name)


BoundProvider = Callable[..., BoundBatch]
_PROVIDERS: dict[str, BoundProvider] = {}


def register_bound_provider(class_name: str) -> Callable[[BoundProvider], BoundProvider]:
    """Decorator: ``provider(system, x0s, t0, t1, band) -> BoundBatch`` for controllers whose class
    (or a base class) is called ``class_name``."""

    def deco(fn: BoundProvider) -> BoundProvider:
        _PROVIDERS[class_name] = fn
        return fn

    return deco


def find_bound_provider(controller) -> BoundProvider | None:
    for cls in type(controller).__mro__:
        if cls.__name__ in _PROVIDERS:
            return _PROVIDERS[cls.__name__]
    return None


def constant_bound(value: float, name: str = "user-set time") -> BoundProvider:
    """Every run has the bound ``value`` (e.g. the predefined time ``Tc`` of a design)."""

    def provider(system, x0s, t0, t1, band) -> BoundBatch:
        B = np.asarray(x0s).shape[0]
        return BoundBatch(np.full(B, float(value)), np.ones(B, bool), (name,) * B, name)

    return provider


def no_bound(system, x0s, t0, t1, band) -> BoundBatch:
    return BoundBatch.not_applicable(np.asarray(x0s).shape[0], "the campaign has no bound (bound.kind = 'none')", "none")


# ------------------------------------------------------------------ hypothesis checks


def reference_is_constant(system, t0: float, t1: float, n: int = 65) -> bool:
    """True when the reference is the same vector at ``n`` times in ``[t0, t1]`` and its
    first derivative is zero at ``t0`` (a set-point)."""
    ts = np.linspace(t0, t1, n)
    r = np.stack([np.asarray(system.reference(jnp.asarray(t))) for t in ts])
    d = np.asarray(system.reference.derivatives(jnp.asarray(t0), 1))[1]
    return bool(np.all(r == r[0]) and np.all(d == 0))


def _leaves_equal(a, b) -> bool:
    la, ta = jax.tree.flatten(a)
    lb, tb = jax.tree.flatten(b)
    if ta != tb:
        return False
    return all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(la, lb))


def model_is_exact(model, plant) -> bool:
    """True when the controller's nominal ``model`` is the simulated ``plant`` (same class,
    same parameters)."""
    return type(model) is type(plant) and _leaves_equal(model, plant)


def disturbance_is_zero(system) -> bool:
    """True for no disturbance, :class:`~timebound.signals.Zero`, or a sampled
    :class:`BoundedMultiSine` whose amplitudes and offset are all zero."""
    from ..signals import Zero
    from .sampling import BoundedMultiSine

    d = system.disturbance
    if d is None or isinstance(d, Zero):
        return True
    if isinstance(d, BoundedMultiSine):
        return bool(np.all(np.asarray(d.amplitudes) == 0) and np.all(np.asarray(d.offset) == 0))
    return False


def actuator_is_ideal(system) -> bool:
    from ..actuators import IdealActuator

    return isinstance(system.actuator, IdealActuator)


# ------------------------------------------------------------------ zhao2010: FTSC, Theorem 1


@register_bound_provider("FTSC")
def ftsc_theorem1(system, x0s, t0, t1, band) -> BoundBatch:
    """Zhao et al. (seed 004) Theorem 1, eqs. (10)–(16): ``T <= V2^(1-gamma)(0)/(k (1-gamma))``
    for law (7) with the exact model, a set-point and no uncertainty (``rho = 0``), via
    ``FTSC.settling_time_bound``."""
    name = "zhao2010 Theorem 1"
    x0s = np.asarray(x0s, dtype=float)
    B = x0s.shape[0]
    ctrl = system.controller
    if not model_is_exact(ctrl.model, system.plant):
        return BoundBatch.not_applicable(B, "the controller's model differs from the plant (Theorem 1 needs rho = 0)", name)
    if not disturbance_is_zero(system):
        return BoundBatch.not_applicable(B, "a disturbance acts (Theorem 1 needs rho = 0; RFTSC's Theorem 2 covers it)", name)
    if not actuator_is_ideal(system):
        return BoundBatch.not_applicable(B, f"the actuator is {type(system.actuator).__name__}, not ideal", name)
    if not reference_is_constant(system, t0, t1):
        return BoundBatch.not_applicable(B, "the reference is not a set-point over the horizon (A4)", name)
    n = system.plant.n_joints
    qd = np.asarray(system.reference(jnp.asarray(t0)))
    x1 = x0s[:, :n] - qd
    x2 = x0s[:, n : 2 * n]
    values = np.asarray(ctrl.settling_time_bound(x1, x2))
    return BoundBatch.from_values(values, name, name)
