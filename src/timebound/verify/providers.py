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
    "observer_is_silent",
    "registered_bound_providers",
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
_PROVIDERS: dict[tuple[str, str], BoundProvider] = {}


def register_bound_provider(class_name: str, signal: str = "e") -> Callable[[BoundProvider], BoundProvider]:
    """Decorator: ``provider(system, x0s, t0, t1, band) -> BoundBatch`` for controllers whose class
    (or a base class) is called ``class_name``, bounding the settling of ``signal`` (``"e"``:
    the tracking error; otherwise a recorded signal such as a sliding variable ``"S"``)."""

    def deco(fn: BoundProvider) -> BoundProvider:
        _PROVIDERS[(class_name, signal)] = fn
        return fn

    return deco


def find_bound_provider(controller, signal: str = "e") -> BoundProvider | None:
    for cls in type(controller).__mro__:
        if (cls.__name__, signal) in _PROVIDERS:
            return _PROVIDERS[(cls.__name__, signal)]
    return None


def registered_bound_providers() -> dict[tuple[str, str], BoundProvider]:
    """``{(controller class name, signal): provider}`` of every registered provider."""
    return dict(_PROVIDERS)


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
    values = _setpoint_theorem_bound(system, ctrl, x0s, t0, t1, name)
    if isinstance(values, BoundBatch):
        return values
    return BoundBatch.from_values(values, name, name)


def _setpoint_theorem_bound(system, ctrl, x0s, t0, t1, name: str):
    """The hypotheses Theorems 1 and 2 of seed 004 share (ideal actuator, set-point (A4))
    and, when they hold, ``ctrl.settling_time_bound(q0 - q_d, q0')`` per run; otherwise
    the "not applicable" :class:`BoundBatch`."""
    B = x0s.shape[0]
    if not actuator_is_ideal(system):
        return BoundBatch.not_applicable(B, f"the actuator is {type(system.actuator).__name__}, not ideal", name)
    if not reference_is_constant(system, t0, t1):
        return BoundBatch.not_applicable(B, "the reference is not a set-point over the horizon (A4)", name)
    n = system.plant.n_joints
    qd = np.asarray(system.reference(jnp.asarray(t0)))
    return np.asarray(ctrl.settling_time_bound(x0s[:, :n] - qd, x0s[:, n : 2 * n]))


def observer_is_silent(system) -> bool:
    """True when the loop has no observer, or an observer whose estimate is exactly zero at
    every state with zero observer error (``estimate(init(y0), y0) == 0``), checked at the
    scenario's nominal output: with no disturbance and the exact model such an observer
    stays at zero error, so the controller sees ``d_hat = 0`` as its theorem assumes."""
    obs = system.observer
    if obs is None:
        return True
    y0 = jnp.zeros(system.plant.n_states)
    try:
        d = np.asarray(obs.estimate(obs.init(y0), y0))
    except Exception:  # noqa: BLE001 - an observer that cannot be probed is not silent
        return False
    return bool(np.all(d == 0))


# ------------------------------------------------------------------ wang2024 (seed 001): integral FTSM


def _ftsm_theorem1_hypotheses(system, t0, t1) -> str | None:
    ctrl = system.controller
    if not model_is_exact(ctrl.model, system.plant):
        return "the controller's model differs from the plant (Theorem 1 is stated for varpi = 0)"
    if not disturbance_is_zero(system):
        return "a disturbance acts (Theorem 1 is stated for varpi = 0; with the FTDO S only reaches a band)"
    if not actuator_is_ideal(system):
        return f"the actuator is {type(system.actuator).__name__}, not ideal"
    if not observer_is_silent(system):
        return f"the observer {type(system.observer).__name__} does not start at zero estimate"
    return None


@register_bound_provider("IntegralFTSM", signal="S")
def ftsm_theorem1_reaching(system, x0s, t0, t1, band) -> BoundBatch:
    """Wang et al. (seed 001) Theorem 1 with Lemma 1 (spec-001 §6.3, catalogue entry 3): the
    sliding variable ``S`` of surface (11)/(26) reaches 0 within
    ``T1 = 1/(A (1 - p)) + 1/(B (q - 1))`` from *any* ``S(0)`` (fixed time), via
    :meth:`IntegralFTSM.reaching_time_bound`; needs ``varpi = 0`` (exact model, no
    disturbance, silent observer, ideal actuator)."""
    name = "wang2024 Theorem 1 (T1, Lemma 1 = entry 3)"
    B = np.asarray(x0s).shape[0]
    why = _ftsm_theorem1_hypotheses(system, t0, t1)
    if why is not None:
        return BoundBatch.not_applicable(B, why, name)
    res = system.controller.reaching_time_bound()
    if not res.applicable:
        return BoundBatch.not_applicable(B, res.reason.removeprefix("not applicable, because "), name)
    return BoundBatch.from_values(np.full(B, res.value), name, f"{name}: T1 = {res.value:.6g} s")


@register_bound_provider("IntegralFTSM", signal="e")
def ftsm_tracking(system, x0s, t0, t1, band) -> BoundBatch:
    """The tracking error of the integral FTSM has no closed-form bound: after the reaching
    time ``T1`` the sliding dynamics are globally fixed-time by bi-limit homogeneity
    (spec-001 §6.1), but ``T2`` is only a numerical estimate. Verify it with ``signal = "S"``
    (reaching, bounded by ``T1``) and measure the boundedness of the tracking settling."""
    return BoundBatch.not_applicable(
        np.asarray(x0s).shape[0],
        "the sliding phase's fixed time T2 has no closed form (spec-001 §6.1: bi-limit homogeneity, T2 only estimated numerically)",
        "wang2024 Theorem 1 (T1 + T2)",
    )


# ------------------------------------------------------------------ ptsmc2025 (seed 003): predefined-time BLF


def _input_gain_ratio(system, x0, t1: float) -> float:
    """``b = rho g / g0`` of spec-003 A4 at ``x0``: the smallest eigenvalue of
    ``M(q0)^-1 M0(q0)`` times the actuator effectiveness (of a fault before ``t1``)."""
    from ..actuators import ActuatorFault

    plant, model = system.plant, system.observer.model
    n = plant.n_joints
    q = jnp.asarray(x0[:n])
    M = np.asarray(plant.mass_matrix(q))
    M0 = np.asarray(model.mass_matrix(q))
    b = float(np.min(np.real(np.linalg.eigvals(np.linalg.solve(M, M0)))))
    act = system.actuator
    if isinstance(act, ActuatorFault) and float(act.t_fault) < t1:
        b *= min(1.0, float(np.min(np.asarray(act.effectiveness))))
    return b


@register_bound_provider("PredefinedTimeBLFController")
def ptsmc_user_set_time(system, x0s, t0, t1, band) -> BoundBatch:
    """Seed 003 (spec-003 §5, Theorem 2; claim P7): every run with ``|s(0)| < k_b`` settles in
    any band ``>= eps`` by the user-set time ``T_o b_min / b + T_c + T_s``
    (:meth:`PredefinedTimeBLFController.settling_time_bound`, ideal statement, with the
    PTNDO's guaranteed time ``T_o b_min / b`` of :meth:`PTNDO.guaranteed_time`, ``b`` the input-gain ratio of the
    plant to the observer's model at ``q(0)``, times a fault's effectiveness). Runs outside the BLF's
    admissible set are "not applicable". The PTNDO gain condition ``K_o >= 2 D_bar / b_min``
    (layer variant) is the campaign's responsibility: its disturbance family must keep
    ``D_bar`` below ``K_o b_min / 2``."""
    from ..actuators import ActuatorFault
    from ..observers.ptndo import PTNDO

    name = "ptsmc2025 user-set time T_o + T_c + T_s"
    x0s = np.asarray(x0s, dtype=float)
    B = x0s.shape[0]
    ctrl = system.controller
    eps = ctrl.surface.eps
    if band < eps * (1 - 1e-12):
        return BoundBatch.not_applicable(B, f"the band {band:g} is below the surface precision eps = {eps:g} (|e| < eps converges exponentially)", name)
    if not isinstance(system.observer, PTNDO):
        return BoundBatch.not_applicable(B, "the loop has no PTNDO (Theorem 2 needs the predefined-time observer)", name)
    act = system.actuator
    if not (actuator_is_ideal(system) or isinstance(act, ActuatorFault)):
        return BoundBatch.not_applicable(B, f"the actuator is {type(act).__name__} (Theorem 2 allows loss of effectiveness and bias only)", name)
    obs = system.observer
    ref = system.reference.derivatives(jnp.asarray(float(t0)), 2)
    s0 = np.asarray(jax.vmap(lambda x: ctrl.sliding_variable(x, ref))(jnp.asarray(x0s)))
    adm = np.all(ctrl.admissible(s0), axis=1)
    values, why = np.full(B, np.nan), [None] * B
    b_min = float(obs.b_min)
    for i in range(B):
        if not adm[i]:
            why[i] = f"|s(0)| = {np.max(np.abs(s0[i])):.4g} is not < k_b = {float(np.min(np.asarray(ctrl.k_b))):g} (outside the BLF's admissible set)"
            continue
        b = _input_gain_ratio(system, x0s[i], t1)
        if not b > 0:
            why[i] = f"the input-gain ratio b = {b:.4g} is not > 0"
            continue
        # the PTNDO's error obeys sigma' = D_a - b D_hat: Lemma 3 with the gain scaled by b
        values[i] = float(ctrl.settling_time_bound(T_o=float(obs.T_o) * b_min / b))
    ok = np.isfinite(values)
    return BoundBatch.from_values(values, name, name, applicable=ok, why=why)


# ------------------------------------------------------------------ auv2019 (seed 002): adaptive fixed-time SMC


@register_bound_provider("AdaptiveFixedTimeSMC")
def afsmc_cascade(system, x0s, t0, t1, band) -> BoundBatch:
    """Seed 002 eq. (31) (catalogue entry 14): ``T <= T1 + T2`` with ``T1`` the FTSMDO time of
    Lemma 3 (entry 12, :meth:`FTSMDO.settling_time_bound`, ``L = 0`` for a disturbance-free
    loop; otherwise a bound on ``|D'|`` is not known to verify) and ``T2`` the chain time of
    Lemma 4 (entry 13, :meth:`AdaptiveFixedTimeSMC.settling_time_bound`). As the catalogue
    notes, the seed's sum omits the finite-time reaching of ``s``; it is checked as printed."""
    from .. import bounds
    from ..observers.ftsmdo import FTSMDO

    name = "auv2019 eq. (31): T1 (Lemma 3) + T2 (Lemma 4)"
    B = np.asarray(x0s).shape[0]
    obs = system.observer
    if not isinstance(obs, FTSMDO):
        return BoundBatch.not_applicable(B, "the loop has no FTSMDO (eq. (31) needs the observer time T1)", name)
    if not disturbance_is_zero(system):
        return BoundBatch.not_applicable(B, "a bound L on |D'| of the lumped disturbance is not known for this loop", name)
    T1 = obs.settling_time_bound(0.0)
    T2 = system.controller.settling_time_bound()
    total = bounds.cascade_bound(T1, T2)
    if not total.applicable:
        return BoundBatch.not_applicable(B, total.reason.removeprefix("not applicable, because "), name)
    return BoundBatch.from_values(np.full(B, total.value), name, f"{name} = {total.value:.6g} s (reaching of s not included)")


# ------------------------------------------------------------------ zhao2010: RFTSC, Theorem 2


def disturbance_norm_bound(system) -> float | None:
    """A bound on ``sup_t ||w(t)||_2`` of the loop's exogenous disturbance: 0 for none, the
    Euclidean norm of the per-channel amplitude bounds for a sampled
    :class:`BoundedMultiSine`; ``None`` when unknown."""
    from .sampling import BoundedMultiSine

    if disturbance_is_zero(system):
        return 0.0
    d = system.disturbance
    if isinstance(d, BoundedMultiSine):
        return float(np.linalg.norm(d.amplitude_bound()))
    return None


@register_bound_provider("RFTSC")
def rftsc_theorem2(system, x0s, t0, t1, band) -> BoundBatch:
    """Zhao et al. (seed 004) Theorem 2, eqs. (17)–(24): for law (17) with (A3)
    ``||rho|| <= b0 + b1 ||q|| + b2 ||q'||^2``, ``T <= V4^(1-gamma)(0)/(k (1-gamma))`` (the
    Theorem 1 constant, :meth:`RFTSC.settling_time_bound`). With the exact model ``rho`` is
    the disturbance torque ``w``; (A3) is then guaranteed by ``sup ||w|| <= b0`` (a sampled
    :class:`BoundedMultiSine` family). The boundary-layer law (25) (``eps > 0``) is checked
    against the same bound, although Remark 11 gives it only practical convergence:
    violations then read as *regularisation*."""
    name = "zhao2010 Theorem 2"
    x0s = np.asarray(x0s, dtype=float)
    B = x0s.shape[0]
    ctrl = system.controller
    if not model_is_exact(ctrl.nominal.model, system.plant):
        return BoundBatch.not_applicable(B, "the controller's model differs from the plant: (A3) would have to cover the model error (spec-004 finding 4: it does not)", name)
    wbar = disturbance_norm_bound(system)
    b0 = float(np.asarray(ctrl.b)[0])
    if wbar is None:
        return BoundBatch.not_applicable(B, f"no bound on ||w|| is known for {type(system.disturbance).__name__}", name)
    if not wbar <= b0:
        return BoundBatch.not_applicable(B, f"sup ||w|| <= {wbar:.4g} is not <= b0 = {b0:g} ((A3) not guaranteed)", name)
    values = _setpoint_theorem_bound(system, ctrl, x0s, t0, t1, name)
    if isinstance(values, BoundBatch):
        return values
    law = "law (17)" if ctrl.eps is None else f"boundary layer (25), eps = {float(ctrl.eps):g}"
    return BoundBatch.from_values(values, name, f"{name} ({law}; sup ||w|| <= {wbar:.3g} <= b0 = {b0:g})")
