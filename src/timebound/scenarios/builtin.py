"""The built-in scenario block types: every factory a scenario file can name by ``type``.

A factory is a plain function with keyword parameters; its signature (with type
annotations) is the schema of the block's ``params`` table (see
:mod:`timebound.scenarios.registry`). :data:`BUILTIN_BLOCKS` at the end of this module is
the one list of built-in types, kind by kind; nothing registers itself by being imported.
User blocks come on top of these through :func:`timebound.scenarios.register_block`, the
``timebound.blocks`` entry-point group or ``--plugin MODULE`` (CONTRIBUTING.md).

The blocks of the papers are here too, under their generic names, so that any scenario can
use them without a paper module: the backstepping laws of Zhao et al. (2010), the FTDO and
integral FTSM of Wang et al. (2024), the FxTESDO/ESO and FxTIDTC of Gao et al. (2021), the
AUV plant, FTSMDO/URED and adaptive fixed-time SMC of the AUV study (2019), the linear
motor, PTNDO and predefined-time BLF law of the servo study (2025), and the Franka Panda.
"""

from __future__ import annotations

import inspect
import math

from collections.abc import Callable
from typing import Annotated, Literal

import jax
import jax.numpy as jnp
import numpy as np

from .. import actuators, controllers, sensors, signals
from ..controllers.adaptive_smc import AdaptiveFixedTimeSMC
from ..controllers.backstepping import ASC, FTSC, RFTSC, HongNonsmoothPD, RobustASC, SaturatedFTSC
from ..controllers.ftsm import IntegralFTSM, ReferenceFTSM30
from ..controllers.inverse_dynamics import FxTIDTC
from ..controllers.predefined import PredefinedTimeBLFController, PredefinedTimeSurface
from ..differentiators import DifferentiatedReference
from ..disturbances import TipForceDisturbance, ViscousLoad
from ..math import ratio
from ..observers.eso import LinearESO
from ..observers.ftdo import FTDO
from ..observers.ftsmdo import FTSMDO, LumpedChainModel, SlidingAuxiliary
from ..observers.fxtesdo import FxTESDO
from ..observers.ptndo import PTNDO
from ..observers.ured import URED
from ..plants import AbstractManipulator, AbstractPlant, IntegratorChain, ParameterSwitch, TwoLinkArm
from ..plants import feng_yu_man_arm, point_mass_arm, vertical_arm
from ..plants.auv import AUVDepthPlane
from ..plants.linear_motor import LinearMotor
from ..plants.mujoco import MujocoPlant, mujoco_plant
from ..plants.urdf import PANDA_FLANGE, UrdfManipulator, panda
from ..signals import AbstractReference, HeldGaussianNoise, SinusoidalDisturbance
from .units import Unit

__all__ = ["BUILTIN_BLOCKS"]

Vec = float | list[float]
Num = float | str  # a number or an exact ratio "p/q" (math.ratio)
# parameters with a unit (shown by `timebound blocks` and docs/blocks.md; ignored by validation)
Seconds = Annotated[float, Unit("s")]
Kg = Annotated[float, Unit("kg")]
Metre = Annotated[float, Unit("m")]
MaybeMetre = Annotated[float | None, Unit("m")]
Inertia = Annotated[float, Unit("kg m^2")]
Gravity = Annotated[float, Unit("m/s^2")]
RadPerS = Annotated[Vec, Unit("rad/s")]
Rad = Annotated[Vec, Unit("rad")]


def default_of(block: Callable, name: str):
    """The default of parameter ``name`` of ``block`` (a block class or a function that makes one).

    A factory takes its defaults from the constructor it calls instead of copying them, so the
    two cannot drift apart (``tests/test_scenario_defaults.py`` checks that none is copied).
    """
    default = inspect.signature(block).parameters[name].default
    if default is inspect.Parameter.empty:
        raise TypeError(f"{getattr(block, '__name__', block)}({name}=...) has no default to take")
    return default


# ----------------------------------------------------------------------------- plants
def _two_link_arm(
    m1: Kg, m2: Kg, l1: Metre, l2: Metre, lc1: MaybeMetre = None, lc2: MaybeMetre = None,
    I1: Inertia = default_of(TwoLinkArm, "I1"), I2: Inertia = default_of(TwoLinkArm, "I2"),
    J1: Inertia = default_of(TwoLinkArm, "J1"), J2: Inertia = default_of(TwoLinkArm, "J2"),
    g: Gravity = default_of(TwoLinkArm, "g"),
    gravity_form: Literal["physical", "printed"] = default_of(TwoLinkArm, "gravity_form"),
) -> TwoLinkArm:
    """Planar two-link arm (:class:`~timebound.plants.TwoLinkArm`)."""
    return TwoLinkArm(m1, m2, l1, l2, lc1, lc2, I1, I2, J1, J2, g, gravity_form)


def _feng(
    m1: Kg = default_of(feng_yu_man_arm, "m1"), m2: Kg = default_of(feng_yu_man_arm, "m2"),
    gravity_form: Literal["physical", "printed"] = default_of(feng_yu_man_arm, "gravity_form"),
    g: Gravity = default_of(feng_yu_man_arm, "g"),
) -> TwoLinkArm:
    """The two-link arm of Feng, Yu and Man (Zhao et al. 2010's plant)."""
    return feng_yu_man_arm(m1, m2, gravity_form=gravity_form, g=g)


def _point_mass(
    m1: Kg = default_of(point_mass_arm, "m1"), m2: Kg = default_of(point_mass_arm, "m2"),
    l1: Metre = default_of(point_mass_arm, "l1"), l2: Metre = default_of(point_mass_arm, "l2"),
    g: Gravity = default_of(point_mass_arm, "g"),
) -> TwoLinkArm:
    """Two-link arm with point masses at the link ends."""
    return point_mass_arm(m1, m2, l1, l2, g=g)


def _vertical(
    m1: Kg = default_of(vertical_arm, "m1"), m2: Kg = default_of(vertical_arm, "m2"),
    l1: Metre = default_of(vertical_arm, "l1"), l2: Metre = default_of(vertical_arm, "l2"),
    lc1: MaybeMetre = None, lc2: MaybeMetre = None, I1: Inertia = default_of(vertical_arm, "I1"),
    I2: Inertia = default_of(vertical_arm, "I2"), g: Gravity = default_of(vertical_arm, "g"),
) -> TwoLinkArm:
    """Two-link arm in the vertical plane (Gao et al. 2021's plant)."""
    return vertical_arm(m1, m2, l1, l2, lc1=lc1, lc2=lc2, I1=I1, I2=I2, g=g)


def _chain(order: int) -> IntegratorChain:
    """Chain of ``order`` integrators ``x^(order) = u + w``."""
    return IntegratorChain(order)


def _switch(before: AbstractPlant, after: AbstractPlant, t_switch: Seconds) -> ParameterSwitch:
    """Plant ``before`` up to ``t_switch``, then ``after`` (e.g. a payload picked up)."""
    if math.isnan(float(t_switch)):
        raise ValueError(f"t_switch={t_switch!r}: must be a time in s (inf: never switches), not NaN")
    return ParameterSwitch(before, after, t_switch)


def _auv(
    I_yy: float = default_of(AUVDepthPlane, "I_yy"), M_qdot: float = default_of(AUVDepthPlane, "M_qdot"),
    M_theta: float = default_of(AUVDepthPlane, "M_theta"), M_uq: float = default_of(AUVDepthPlane, "M_uq"),
    M_uudelta: float = default_of(AUVDepthPlane, "M_uudelta"), h: float = default_of(AUVDepthPlane, "h"),
    disturbance_input: Literal["d_tur", "d0"] = default_of(AUVDepthPlane, "disturbance_input"),
    disturbance_sign: Literal[-1, 1] = default_of(AUVDepthPlane, "disturbance_sign"),
) -> AUVDepthPlane:
    """AUV depth plane (pitch and depth), auv2019."""
    return AUVDepthPlane(I_yy, M_qdot, M_theta, M_uq, M_uudelta, h, disturbance_input, disturbance_sign)


def _linear_motor(
    mass: Kg, viscous: Annotated[float, Unit("N s/m")] = default_of(LinearMotor, "viscous"),
    coulomb: Annotated[float, Unit("N")] = default_of(LinearMotor, "coulomb"),
    coulomb_velocity: Annotated[float, Unit("m/s")] = default_of(LinearMotor, "coulomb_velocity"),
    ripple_amplitude: Annotated[float, Unit("N")] = default_of(LinearMotor, "ripple_amplitude"),
    ripple_pitch: Metre = default_of(LinearMotor, "ripple_pitch"),
) -> LinearMotor:
    """Permanent-magnet linear motor with friction and force ripple, ptsmc2025."""
    return LinearMotor(mass, viscous, coulomb, coulomb_velocity, ripple_amplitude, ripple_pitch)


def _panda(
    armature: Annotated[Vec, Unit("kg m^2")] = 0.0, payload_mass: Kg = default_of(panda, "payload_mass"),
    payload_com: Annotated[list[float], Unit("m")] = default_of(panda, "payload_com"),
    payload_inertia_diag: Annotated[list[float], Unit("kg m^2")] = (0.0, 0.0, 0.0),
    payload_frame: str = default_of(panda, "payload_frame"), mass_scale: float = 1.0,
    gravity: Gravity = default_of(panda, "gravity"),
) -> UrdfManipulator:
    """Franka Panda from example-robot-data (fingers locked), optional payload and uniform mass scale."""
    n = 7
    arm = np.broadcast_to(np.asarray(armature, dtype=float), (n,))
    if np.any(arm < 0):
        raise ValueError(f"armature={armature!r}: must be >= 0")
    if not mass_scale > 0:
        raise ValueError(f"mass_scale={mass_scale!r}: must be > 0")
    robot = panda(
        payload_mass=payload_mass,
        payload_com=payload_com,
        payload_inertia=np.diag(np.asarray(payload_inertia_diag, dtype=float)),
        payload_frame=payload_frame,
        gravity=gravity,
        armature=arm,
    )
    return robot if mass_scale == 1.0 else robot.with_mass_scale(mass_scale)


def _mujoco(
    model: str = default_of(mujoco_plant, "model"), armature: Annotated[Vec | None, Unit("kg m^2")] = None,
    damping: Annotated[Vec | None, Unit("N m s/rad")] = None,
    frictionloss: Annotated[Vec | None, Unit("N m")] = None,
    torque_limit: Annotated[Vec, Unit("N m")] = default_of(mujoco_plant, "torque_limit"),
    payload_mass: Kg = default_of(mujoco_plant, "payload_mass"),
    payload_com: Annotated[list[float], Unit("m")] = default_of(mujoco_plant, "payload_com"),
    table: bool = default_of(mujoco_plant, "table"),
    table_height: Metre = default_of(mujoco_plant, "table_height"),
    contact_timeconst: Seconds = default_of(mujoco_plant, "contact_timeconst"),
) -> MujocoPlant:
    """A robot stepped by MuJoCo's forward dynamics (plants/mujoco.py): a packaged id ("panda", "feng_yu_man_arm"), an .xml or .urdf file; armature, damping, frictionloss left out keep the model's."""
    return mujoco_plant(
        model, armature=armature, damping=damping, frictionloss=frictionloss, torque_limit=torque_limit,
        payload_mass=payload_mass, payload_com=payload_com, table=table, table_height=table_height,
        contact_timeconst=contact_timeconst,
    )


# ----------------------------------------------------------------------------- references
def _const(value: Vec) -> signals.Constant:
    """Constant set-point."""
    return signals.Constant(value)


def _step(
    amplitude: Vec, delay: Annotated[Vec, Unit("s")] = default_of(signals.Step, "delay"),
    initial: Vec = default_of(signals.Step, "initial"),
) -> signals.Step:
    """Step from ``initial`` to ``amplitude`` at ``delay``, per channel."""
    return signals.Step(amplitude, delay, initial)


def _sin_ref(
    amplitude: Vec, omega: RadPerS = default_of(signals.Sinusoid, "omega"),
    phase: Rad = default_of(signals.Sinusoid, "phase"), offset: Vec = default_of(signals.Sinusoid, "offset"),
) -> signals.Sinusoid:
    """``offset + amplitude sin(omega t + phase)``."""
    return signals.Sinusoid(amplitude, omega, phase, offset)


def _quintic(
    start: Vec, goal: Vec, duration: Seconds, t0: Seconds = default_of(signals.Quintic, "t0"),
) -> signals.Quintic:
    """Quintic rest-to-rest move from ``start`` to ``goal``."""
    return signals.Quintic(start, goal, duration, t0)


def _diff_ref(
    signal: AbstractReference, order: int = default_of(DifferentiatedReference, "order"),
    t1: Seconds = default_of(DifferentiatedReference, "t1"),
    dt: Seconds = default_of(DifferentiatedReference, "dt"),
    lam: float = default_of(DifferentiatedReference, "lam"),
) -> DifferentiatedReference:
    """``signal`` with derivatives from the fixed-time differentiator (37) of auv2019."""
    return DifferentiatedReference(signal, order=order, t1=t1, dt=dt, lam=lam)


# ----------------------------------------------------------------------------- disturbances
def _sin_dist(
    amplitude: Vec, omega: RadPerS = default_of(signals.SinusoidalDisturbance, "omega"),
    phase: Rad = default_of(signals.SinusoidalDisturbance, "phase"),
    offset: Vec = default_of(signals.SinusoidalDisturbance, "offset"),
) -> signals.SinusoidalDisturbance:
    """``offset + amplitude sin(omega t + phase)``, per channel."""
    return signals.SinusoidalDisturbance(amplitude, omega, phase, offset)


def _windowed(inner: signals.AbstractDisturbance, t_on: Seconds, t_off: Seconds) -> signals.Windowed:
    """``inner`` switched on for ``t_on <= t <= t_off``."""
    return signals.Windowed(inner, t_on, t_off)


def _sum(terms: list[signals.AbstractDisturbance]) -> signals.SumDisturbance:
    """Sum of disturbances."""
    return signals.SumDisturbance(tuple(terms))


def _noise(
    seed: int, std: Vec, bandwidth: Annotated[float, Unit("rad/s")],
    n: int = default_of(signals.BandLimitedNoise, "n"),
    n_tones: int = default_of(signals.BandLimitedNoise, "n_tones"),
) -> signals.BandLimitedNoise:
    """Band-limited noise (sum of random tones), from a PRNG seed."""
    return signals.BandLimitedNoise(jax.random.PRNGKey(seed), std, bandwidth, n, n_tones)


def _held_noise(
    seed: int, std: Vec, hold: Seconds, t_max: Seconds, n: int = default_of(HeldGaussianNoise, "n"),
) -> HeldGaussianNoise:
    """Gaussian noise held over intervals of ``hold`` s, from a PRNG seed."""
    return HeldGaussianNoise(jax.random.PRNGKey(seed), std, hold, t_max, n)


def _viscous(coefficient: Vec) -> ViscousLoad:
    """Velocity-proportional load ``w = -c q'``."""
    return ViscousLoad(coefficient)


def _tip_force(
    arm: AbstractManipulator,
    force_amplitude: Vec = 0.3,
    force_omega: RadPerS = 1.0,
    force_phase: Rad = [0.0, 1.5707963267948966],  # noqa: B006  (sin t, cos t)
    torque_amplitude: Vec = 0.1,
    torque_omega: RadPerS = 1.0,
    torque_phase: Rad = [0.0, 1.5707963267948966],  # noqa: B006
) -> TipForceDisturbance:
    """Sinusoidal tip force through ``J(q)^T`` plus a sinusoidal joint torque (Wang et al. 2024)."""
    n = arm.n_joints

    def vec(v):
        return jnp.broadcast_to(jnp.asarray(v, dtype=float), (n,))

    f = SinusoidalDisturbance(vec(force_amplitude), vec(force_omega), vec(force_phase))
    te = SinusoidalDisturbance(vec(torque_amplitude), vec(torque_omega), vec(torque_phase))
    return TipForceDisturbance(arm, f, te)


# ----------------------------------------------------------------------------- actuators
def _ideal() -> actuators.IdealActuator:
    """``u_applied = u``."""
    return actuators.IdealActuator()


def _sat(limit: Vec) -> actuators.Saturation:
    """Symmetric saturation at ``limit``."""
    return actuators.Saturation(limit)


def _dz(slope: Vec, b_right: Vec, b_left: Vec) -> actuators.DeadZone:
    """Dead zone with breakpoints ``b_left < 0 < b_right``."""
    return actuators.DeadZone(slope, b_right, b_left)


def _fault(
    effectiveness: Vec, bias: Vec = default_of(actuators.ActuatorFault, "bias"),
    t_fault: Seconds = default_of(actuators.ActuatorFault, "t_fault"),
) -> actuators.ActuatorFault:
    """Loss of effectiveness and bias from ``t_fault`` on."""
    return actuators.ActuatorFault(effectiveness, bias, t_fault)


def _chain_act(stages: list[actuators.AbstractActuator]) -> actuators.Chain:
    """Actuators applied in order."""
    return actuators.Chain(tuple(stages))


# ----------------------------------------------------------------------------- sensors
def _full() -> sensors.FullState:
    """``y = x``."""
    return sensors.FullState()


def _noisy(noise: signals.AbstractDisturbance) -> sensors.NoisySensor:
    """``y = x + noise(t, x)``."""
    return sensors.NoisySensor(noise)


#: the torque an observer integrates: the controller's ("commanded") or the actuator's output ("applied")
ObsInput = Literal["commanded", "applied"]


# ----------------------------------------------------------------------------- observers
def _ftdo(
    model: AbstractManipulator, mu1: Vec, mu2: Vec, mu3: Vec, mu4: Vec, lambda1: Num, lambda2: Num,
    lambda3: Num = default_of(FTDO, "lambda3"),
    switching: Literal["tanh", "sign"] = default_of(FTDO, "switching"), initial_error: Vec | None = None,
    input: ObsInput = default_of(FTDO, "input"),
) -> FTDO:
    """Finite-time disturbance observer (21) of Wang et al. (2024). ``input``: the torque the
    observer integrates, the controller's ``"commanded"`` one or the actuator's ``"applied"``
    one (after saturation, dead-zone and faults)."""
    return FTDO(model, mu1, mu2, mu3, mu4, ratio(lambda1), ratio(lambda2), ratio(lambda3),
                switching=switching, initial_error=initial_error, input=input)


def _fxtesdo(
    model: AbstractManipulator, k1: float, k2: float, k3: float, alpha: float, beta: float,
    init_offset: list[list[float]] | None = None, lambda_M: float | None = None,
    strict: bool = default_of(FxTESDO, "strict"), input: ObsInput = default_of(FxTESDO, "input"),
) -> FxTESDO:
    """Fixed-time extended state disturbance observer (6) of Gao et al. (2021); ``input`` as for ``ftdo``."""
    return FxTESDO(model, k1, k2, k3, alpha, beta, init_offset=init_offset, lambda_M=lambda_M, strict=strict, input=input)


def _fxtesdo_manipulator(
    model: AbstractManipulator, k1: float, k2: float, k3: float, alpha: float, beta: float,
    lambda_M: float | None = None, strict: bool = True, input: ObsInput = default_of(FxTESDO, "input"),
) -> FxTESDO:
    """FxTESDO (6) for an n-joint arm, with the gain condition checked (``strict``); ``input`` as for ``ftdo``."""
    return FxTESDO(model, k1, k2, k3, alpha, beta, lambda_M=lambda_M, strict=strict, input=input)


def _linear_eso(
    model: AbstractManipulator, l1: float, l2: float, l3: float, init_offset: list[list[float]] | None = None,
    lambda_M: float | None = None, strict: bool = default_of(LinearESO, "strict"),
    input: ObsInput = default_of(LinearESO, "input"),
) -> LinearESO:
    """Linear extended state observer (Han), the baseline of Gao et al. (2021); ``input`` as for ``ftdo``."""
    return LinearESO(model, l1, l2, l3, init_offset=init_offset, lambda_M=lambda_M, strict=strict, input=input)


def _ftsmdo(
    model: AbstractPlant, c: list[float], phi1: float, phi2: float, eta: float, p: float,
    m: float = default_of(LumpedChainModel, "m"),
    initial: Literal["sigma_zero", "Z_zero"] = default_of(SlidingAuxiliary, "initial"),
    reference: AbstractReference | None = None, input: ObsInput = default_of(FTSMDO, "input"),
) -> FTSMDO:
    """Finite-time sliding-mode disturbance observer of auv2019 (Lemma 3); ``input`` as for ``ftdo``."""
    return FTSMDO(SlidingAuxiliary(c, LumpedChainModel(model, m), reference, initial), phi1, phi2, eta, p, input=input)


def _ured(
    model: AbstractPlant, c: list[float], k1: float, k2: float, mu1: float = default_of(URED, "mu1"),
    mu2: float = default_of(URED, "mu2"), m: float = default_of(LumpedChainModel, "m"),
    initial: Literal["sigma_zero", "Z_zero"] = default_of(SlidingAuxiliary, "initial"),
    reference: AbstractReference | None = None, input: ObsInput = default_of(URED, "input"),
) -> URED:
    """Uniform robust exact differentiator as a disturbance observer (docs/papers/auv2019.md §10);
    ``input`` as for ``ftdo``."""
    return URED(SlidingAuxiliary(c, LumpedChainModel(model, m), reference, initial), k1, k2, mu1, mu2, input=input)


def _ptndo(
    model: AbstractManipulator, T_o: Seconds, p_o: float = default_of(PTNDO, "p_o"),
    K_o: Vec = default_of(PTNDO, "K_o"), eps_o: Vec = default_of(PTNDO, "eps_o"),
    variant: Literal["layer", "sign"] = default_of(PTNDO, "variant"), b_min: float = default_of(PTNDO, "b_min"),
    sigma0: Vec = default_of(PTNDO, "sigma0"), input: ObsInput = default_of(PTNDO, "input"),
) -> PTNDO:
    """Predefined-time nonlinear disturbance observer, ptsmc2025; ``input`` as for ``ftdo``."""
    return PTNDO(model, T_o, p_o, K_o, eps_o, variant=variant, b_min=b_min, sigma0=sigma0, input=input)


# ----------------------------------------------------------------------------- controllers
def _pd(kp: Vec, kd: Vec, feedforward: bool = default_of(controllers.PD, "feedforward")) -> controllers.PD:
    """PD with reference feedforward on a chain of double integrators."""
    return controllers.PD(kp, kd, feedforward)


def _ctpd(model: AbstractManipulator, kp: Vec, kd: Vec) -> controllers.ComputedTorquePD:
    """Computed-torque PD with a nominal model."""
    return controllers.ComputedTorquePD(model, kp, kd)


def _ftsc(
    model: AbstractManipulator, k1: Vec, k2: Vec, alpha: float = default_of(FTSC, "alpha"),
    delta: Vec = default_of(FTSC, "delta"),
    singularity: Literal["literal", "floor"] = default_of(FTSC, "singularity"),
) -> FTSC:
    """Finite-time set-point control (7) of Zhao et al. (2010)."""
    return FTSC(model, k1, k2, alpha, delta=delta, singularity=singularity)


def _rftsc(
    model: AbstractManipulator, k1: Vec, k2: Vec, alpha: float = default_of(RFTSC, "alpha"),
    b: list[float] = default_of(RFTSC, "b"), eps: float | None = None, delta: Vec = default_of(RFTSC, "delta"),
    singularity: Literal["literal", "floor"] = default_of(RFTSC, "singularity"),
) -> RFTSC:
    """Robust finite-time control (17)/(25) of Zhao et al. (2010)."""
    return RFTSC(model, k1, k2, alpha, b, eps=eps, delta=delta, singularity=singularity)


def _asc(model: AbstractManipulator, k1: Vec, k2: Vec) -> ASC:
    """Asymptotic backstepping control (26) of Zhao et al. (2010)."""
    return ASC(model, k1, k2)


def _robust_asc(
    model: AbstractManipulator, k1: Vec, k2: Vec, b: list[float] = default_of(RobustASC, "b"),
    eps: float | None = None,
) -> RobustASC:
    """Robust asymptotic control (27) of Zhao et al. (2010)."""
    return RobustASC(model, k1, k2, b, eps=eps)


def _saturated_ftsc(
    model: AbstractManipulator, k1: Vec, k2: Vec, alpha: float = default_of(SaturatedFTSC, "alpha"),
    limit: Vec = default_of(SaturatedFTSC, "limit"),
    sat_form: Literal["clip", "unit"] = default_of(SaturatedFTSC, "sat_form"),
    delta: Vec = default_of(SaturatedFTSC, "delta"),
    singularity: Literal["literal", "floor"] = default_of(SaturatedFTSC, "singularity"),
) -> SaturatedFTSC:
    """FTSC with saturated virtual control (Remark 13 of Zhao et al. 2010)."""
    return SaturatedFTSC(model, k1, k2, alpha, limit, sat_form=sat_form, delta=delta, singularity=singularity)


def _hong(
    model: AbstractManipulator, l1: Vec, l2: Vec, alpha1: float = default_of(HongNonsmoothPD, "alpha1"),
    form: Literal["inverse_dynamics", "gravity_compensation"] = default_of(HongNonsmoothPD, "form"),
) -> HongNonsmoothPD:
    """Nonsmooth PD of Hong et al. ((4), (5) of Zhao et al. 2010)."""
    return HongNonsmoothPD(model, l1, l2, alpha1, form=form)


def _integral_ftsm(
    model: AbstractManipulator, alpha1: Vec, alpha2: Vec, beta1: Vec, beta2: Vec, r_low: Num, r_high: Num,
    k1: Vec, p_high: Num, k2: Vec, p_low: Num, k3: Vec = default_of(IntegralFTSM, "k3"),
    k4: Vec = default_of(IntegralFTSM, "k4"), lambda3: Num = default_of(IntegralFTSM, "lambda3"),
    initial_surface: Vec | None = None,
) -> IntegralFTSM:
    """Integral fixed-time sliding mode (11)/(26) with reaching law (13)/(28) of Wang et al. (2024)."""
    return IntegralFTSM(model, alpha1, alpha2, beta1, beta2, ratio(r_low), ratio(r_high), k1, ratio(p_high),
                        k2, ratio(p_low), k3, k4, ratio(lambda3), initial_surface)


def _ref30(
    model: AbstractManipulator, alpha1: Vec, beta1: Vec, r_low: Num, r_high: Num, k1: Vec, p_high: Num, k2: Vec,
    p_low: Num, k4: Vec, lambda3: Num = default_of(ReferenceFTSM30, "lambda3"),
    e1_floor: float = default_of(ReferenceFTSM30, "e1_floor"),
    switching: Literal["sign", "tanh"] = default_of(ReferenceFTSM30, "switching"),
) -> ReferenceFTSM30:
    """Placeholder for the comparator of ref. [30] of Wang et al. (2024) (reconstructed)."""
    return ReferenceFTSM30(model, alpha1, beta1, ratio(r_low), ratio(r_high), k1, ratio(p_high), k2, ratio(p_low),
                           k4, ratio(lambda3), e1_floor, switching)


def _fxtidtc(
    model: AbstractManipulator, c1: Vec, c2: Vec, alpha_c: float = 0.8, beta_c: float = 1.2,
    c3: Vec | None = None, c4: Vec | None = None, separate_gains: bool = default_of(FxTIDTC, "separate_gains"),
    compensate: bool = default_of(FxTIDTC, "compensate"),
) -> FxTIDTC:
    """Fixed-time inverse-dynamics tracking control (19) of Gao et al. (2021)."""
    return FxTIDTC(model, c1, c2, alpha_c, beta_c, c3=c3, c4=c4, separate_gains=separate_gains, compensate=compensate)


def _fxtidtc_manipulator(
    model: AbstractManipulator, c1: Vec, c2: Vec, alpha_c: float, beta_c: float,
    compensate: bool = default_of(FxTIDTC, "compensate"),
) -> FxTIDTC:
    """FxTIDTC (19) for an n-joint arm (exponents given, one gain pair)."""
    return FxTIDTC(model, c1, c2, alpha_c, beta_c, compensate=compensate)


def _smc(
    model: AbstractPlant, k: list[float], K: list[float],
    gamma_n: float = default_of(AdaptiveFixedTimeSMC, "gamma_n"),
    eta_n: float = default_of(AdaptiveFixedTimeSMC, "eta_n"), m: float = default_of(LumpedChainModel, "m"),
    gamma_order: Literal["recurrence", "printed_reverse"] = default_of(AdaptiveFixedTimeSMC, "gamma_order"),
    eta_s: float = default_of(AdaptiveFixedTimeSMC, "eta_s"),
    beta: float = default_of(AdaptiveFixedTimeSMC, "beta"),
    phi_hat0: float = default_of(AdaptiveFixedTimeSMC, "phi_hat0"),
    s_source: Literal["oracle", "differentiator", "u_n"] = default_of(AdaptiveFixedTimeSMC, "s_source"),
) -> AdaptiveFixedTimeSMC:
    """Adaptive fixed-time sliding-mode control of auv2019."""
    return AdaptiveFixedTimeSMC(
        LumpedChainModel(model, m), k, K, gamma_n, eta_n, gamma_order=gamma_order, eta_s=eta_s, beta=beta,
        phi_hat0=phi_hat0, s_source=s_source,
    )


def _pt_blf(
    model: AbstractManipulator, T_s: Seconds, T_c: Seconds, k_b: Vec,
    p: float = default_of(PredefinedTimeBLFController, "p"),
    eps: float = default_of(PredefinedTimeSurface, "eps"),
    gamma: float = default_of(PredefinedTimeSurface, "gamma"),
    eta: float = default_of(PredefinedTimeBLFController, "eta"),
) -> PredefinedTimeBLFController:
    """Predefined-time sliding-mode control with a barrier Lyapunov function, ptsmc2025."""
    return PredefinedTimeBLFController(model, PredefinedTimeSurface(T_s, p, eps, gamma), T_c, k_b, p=p, eta=eta)


def _zero(n: int = default_of(controllers.ZeroControl, "n")) -> controllers.ZeroControl:
    """``u = 0`` (open loop, e.g. an observer run alone)."""
    return controllers.ZeroControl(n)


#: every built-in block type, kind by kind: ``{kind: {type name: factory}}``
BUILTIN_BLOCKS: dict[str, dict[str, Callable]] = {
    "plant": {
        "two_link_arm": _two_link_arm,
        "feng_yu_man_arm": _feng,
        "point_mass_arm": _point_mass,
        "vertical_arm": _vertical,
        "integrator_chain": _chain,
        "parameter_switch": _switch,
        "auv_depth_plane": _auv,
        "linear_motor": _linear_motor,
        "panda": _panda,
        "mujoco": _mujoco,
    },
    "controller": {
        "pd": _pd,
        "computed_torque_pd": _ctpd,
        "zero": _zero,
        "ftsc": _ftsc,
        "rftsc": _rftsc,
        "asc": _asc,
        "robust_asc": _robust_asc,
        "saturated_ftsc": _saturated_ftsc,
        "hong_nonsmooth_pd": _hong,
        "integral_ftsm": _integral_ftsm,
        "reference_ftsm30_placeholder": _ref30,
        "fxtidtc": _fxtidtc,
        "fxtidtc_manipulator": _fxtidtc_manipulator,
        "adaptive_fixed_time_smc": _smc,
        "predefined_blf_smc": _pt_blf,
    },
    "observer": {
        "ftdo": _ftdo,
        "fxtesdo": _fxtesdo,
        "fxtesdo_manipulator": _fxtesdo_manipulator,
        "linear_eso": _linear_eso,
        "ftsmdo": _ftsmdo,
        "ured": _ured,
        "ptndo": _ptndo,
    },
    "actuator": {
        "ideal": _ideal,
        "saturation": _sat,
        "dead_zone": _dz,
        "fault": _fault,
        "chain": _chain_act,
    },
    "reference": {
        "constant": _const,
        "step": _step,
        "sinusoid": _sin_ref,
        "quintic": _quintic,
        "fixed_time_differentiated": _diff_ref,
    },
    "disturbance": {
        "sinusoid": _sin_dist,
        "windowed": _windowed,
        "sum": _sum,
        "band_limited_noise": _noise,
        "held_gaussian_noise": _held_noise,
        "viscous_load": _viscous,
        "tip_force_and_joint_torque": _tip_force,
    },
    "sensor": {
        "full_state": _full,
        "noisy": _noisy,
    },
}
