"""Falsification problems whose worst case is known in closed form (``timebound falsify --list``).

**Norm power laws.** On ``n`` single integrators ``x' = u`` the law
``u = -(k1 ||x||^(a-1) + k2 ||x||^(b-1)) x`` keeps the direction of ``x`` and gives
``rho' = -k1 rho^a - k2 rho^b`` for ``rho = ||x||_2`` (for ``n = 1``:
``x' = -k1 sig(x)^a - k2 sig(x)^b``). Verify's settling time is the last exit of
``max_i |x_i| = c rho`` (``c = ||x0||_inf / ||x0||_2``) from the band ``eps``, so
``T(x0) = F(||x0||) - F(eps / c)`` with, for ``k2 = 0`` (finite time, Bhat & Bernstein 2000),
``F(rho) = rho^(1-a) / (k1 (1-a))``, and for ``a = 1/2, b = 3/2`` (fixed time)
``F(rho) = 2 atan(sqrt(k2/k1) sqrt(rho)) / sqrt(k1 k2)`` (substitute ``y = sqrt(rho)``).

* ``corner-1d``, ``corner-2d``, ``corner-4d``: ``k1 = 1``, ``a = 1/2``, ``x0`` uniform in the
  box ``[-1, 1]^n``, band ``1e-3``. The true worst case is a corner of the box,
  ``T_max = T((1, ..., 1))``. The planted, deliberately wrong claim is the constant
  ``T(0.97 (1, ..., 1))`` (about 0.985 ``T_max``): it fails exactly where
  ``||x0|| > 0.97 sqrt(n)`` (up to the band term and one tick), a fraction ``0.029``
  (1-D), ``1.8e-3`` (2-D) and ``9.6e-6`` (4-D) of the box (Monte Carlo of the closed form,
  1e7 points, with verify's one-tick tolerance: violated where ``T(x0) > claim + 1 ms``).
* ``fixed-time``: ``n = 1``, ``k1 = k2 = 1``, ``a = 1/2``, ``b = 3/2``, ``|x0|`` log-uniform in
  ``[1e-2, 1e3]`` (random sign), with its own bound: Polyakov (IEEE TAC 57(8) 2012, Lemma 1;
  :func:`timebound.bounds.polyakov_bound`) ``T <= 1/(k1 (1-a)) + 1/(k2 (b-1)) = 4`` s for every
  ``x0``. It holds; the true worst case over the range is ``T(1e3) = 2 (atan(sqrt 1e3) -
  atan(sqrt 1e-3)) = 3.0152`` s (ratio 0.7538; the supremum over all ``x0`` is ``pi``).
* ``fixed-time-planted``: the same system with the claim ``0.95 T(1e3) = 2.8645`` s, violated
  for ``|x0| > 86.69`` (``tan(claim / 2 + atan(sqrt 1e-3))^2``; 21 % of the log range).

* ``sign-odd-10d``, ``sign-decoy-10d``: ten coordinates, five initial errors and five constant
  disturbance biases: ``x_i' = u_i + d_i`` (``i = 1..5``) under the sign law
  ``u_i = -K_i sign(x_i)`` (:class:`PlantedSignLaw`), ``x0`` uniform in ``[-1, 1]^5``, ``d``
  uniform in ``[-0.2, 0.2]^5``, band ``1e-2``. Each channel moves at the constant speed
  ``K_i - d_i sign(x0_i)`` until it reaches the band, so the settling time is exactly
  ``T = max_i (|x0_i| - band) / (K_i - d_i sign(x0_i))`` (:func:`sign_law_settling`; the
  chattering after that is below ``(K + 0.2) dt = 1.2e-3``). A planted defect divides every gain
  by 10 when ``x0_1, x0_2, x0_3 > 0.8`` (all three): there ``T >= 0.79 / 0.3`` exceeds the bound
  and channels with an opposing bias never settle -- a violating set of volume exactly
  ``0.1^3 = 1e-3`` of the space, at a corner. In ``sign-odd-10d`` ``K_i = 1`` for both signs: the
  healthy landscape is odd-symmetric (``T(x0, d) = T(-x0, -d)``), with its worst case
  ``0.99 / 0.8`` on every vertex with ``d_i sign(x0_i) = 0.2``. In ``sign-decoy-10d`` the gain is
  ``0.9`` for negative errors: the healthy worst case ``0.99 / 0.7`` is the vertex
  ``x0 = -1, d = -0.2``, opposite the violating corner (a decoy basin). The claimed bound is
  the healthy worst case divided by ``0.86`` (so the healthy worst case sits at ``0.86`` of it).

The documented violations of the seed papers are the ``seed-*`` problems (built from the
packaged scenarios; :func:`seed_problems`).
"""

from __future__ import annotations

import math
import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..controllers.base import AbstractController
from ..guarantee import Guarantee, GuaranteeContext, Hypothesis
from ..plants.base import AbstractPlant
from .campaign import Campaign
from .problem import KnownAnswer
from .spec import VerifySpec

__all__ = ["SingleIntegrators", "NormPowerLaw", "PlantedSignLaw", "sign_law_settling", "KnownAnswer", "KNOWN_ANSWER", "known_answer_names", "get_known_answer", "power_law_settling"]


class SingleIntegrators(AbstractPlant):
    """``x' = u + w`` with ``n`` states and ``n`` inputs; the tracked output is ``x``."""

    n: int = eqx.field(static=True)

    @property
    def n_states(self) -> int:
        return self.n

    @property
    def n_inputs(self) -> int:
        return self.n

    def dynamics(self, t, x, u, w):
        return u + w


class NormPowerLaw(AbstractController):
    """``u = -(k1 ||e||^(a-1) + k2 ||e||^(b-1)) e`` (``0`` at ``e = 0``), ``e = y - r``: the
    norm form of ``-k1 sig(e)^a - k2 sig(e)^b`` (see the module docstring for its exact
    settling time). ``claim`` (seconds) replaces the theorem by a planted constant bound."""

    ref_order = 0
    k1: jnp.ndarray
    a: jnp.ndarray
    k2: jnp.ndarray
    b: jnp.ndarray
    claim: float | None = eqx.field(static=True, default=None)
    claim_name: str = eqx.field(static=True, default="")

    def __init__(self, k1, a, k2=0.0, b=1.0, *, claim=None, claim_name=""):
        self.k1, self.a, self.k2, self.b = (jnp.asarray(v, dtype=float) for v in (k1, a, k2, b))
        self.claim = None if claim is None else float(claim)
        self.claim_name = claim_name

    def control(self, t, s, y, ref, d_hat):
        e = y - ref[0]
        n = jnp.sqrt(jnp.sum(e * e))
        safe = jnp.where(n > 0, n, 1.0)
        gain = self.k1 * safe ** (self.a - 1.0) + self.k2 * safe ** (self.b - 1.0)
        return jnp.where(n > 0, -gain * e, 0.0)

    def settling_guarantee(self, x0s, context: GuaranteeContext) -> Guarantee:
        """The planted claim (a constant), or for ``k2 > 0`` Polyakov's fixed-time bound on
        ``V = ||e||``, ``dV/dt = -k1 V^a - k2 V^b`` (Polyakov 2012, Lemma 1; entry 3 of
        :mod:`timebound.bounds`), when the loop has no disturbance."""
        from .. import bounds

        B = int(np.shape(x0s)[0])
        free = Hypothesis.check("no disturbance", context.disturbance_bound == 0, f"sup ||w|| = {context.disturbance_bound}", B)
        if self.claim is not None:
            return Guarantee.evaluate(self.claim, [free], signal=context.signal, theorem=self.claim_name or "planted claim", B=B)
        if float(self.k2) > 0:
            r = bounds.polyakov_bound(float(self.k1), float(self.k2), float(self.a), float(self.b), 1.0)
            return Guarantee.evaluate(r.value if r.applicable else math.inf, [free], signal=context.signal,
                                      theorem="Polyakov 2012 Lemma 1 (entry 3)", B=B)
        e0 = np.linalg.norm(np.asarray(x0s, dtype=float), axis=1)
        T = e0 ** (1 - float(self.a)) / (float(self.k1) * (1 - float(self.a)))
        return Guarantee.evaluate(T, [free], signal=context.signal, theorem="Bhat & Bernstein 2000 (entry 1)", B=B)


def power_law_settling(x0, band: float, k1: float, a: float, k2: float = 0.0, b: float = 1.0) -> np.ndarray:
    """Exact settling time of :class:`NormPowerLaw` from ``x0`` (``(B, n)``) into
    ``max_i |x_i| <= band`` (closed form of the module docstring; ``k2 > 0`` needs
    ``a = 1/2, b = 3/2``)."""
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    rho0 = np.linalg.norm(x0, axis=1)
    c = np.max(np.abs(x0), axis=1) / rho0
    rho1 = band / c
    if k2 == 0:
        F = lambda r: r ** (1 - a) / (k1 * (1 - a))  # noqa: E731
    else:
        if not (a == 0.5 and b == 1.5):
            raise ValueError(f"a = {a}, b = {b}: the fixed-time closed form needs a = 1/2, b = 3/2")
        F = lambda r: 2 * np.arctan(np.sqrt(k2 / k1) * np.sqrt(r)) / np.sqrt(k1 * k2)  # noqa: E731
    return np.where(rho0 > rho1, F(rho0) - F(rho1), 0.0)


BAND = 1e-3
RHO = 0.97


def _corner(n: int) -> KnownAnswer:
    corner = np.ones((1, n))
    t_max = float(power_law_settling(corner, BAND, 1.0, 0.5)[0])
    claim = float(power_law_settling(RHO * corner, BAND, 1.0, 0.5)[0])
    frac = {1: 0.029, 2: 1.8e-3, 4: 9.6e-6}[n]

    def build() -> Campaign:
        from ..signals import Constant
        from ..sim import ClosedLoop, SimConfig

        system = ClosedLoop(
            plant=SingleIntegrators(n),
            controller=NormPowerLaw(1.0, 0.5, claim=claim, claim_name=f"planted: T at {RHO} x the corner (wrong on purpose)"),
            reference=Constant(np.zeros(n)),
        )
        spec = VerifySpec(
            name=f"corner-{n}d", description=f"planted corner violation, {n}-D norm power law", scenario="<python>",
            runs=1000, chunk_size=250, band=BAND, disturbance={"kind": "none"},
            initial={"kind": "box", "components": "full", "half_width": 1.0}, bound={"kind": "auto"},
        )
        return Campaign(spec, system, np.zeros(n), SimConfig(t1=4.0, dt=1e-3))

    return KnownAnswer(
        f"corner-{n}d", f"x' = -sig(x)^0.5 in norm form, {n}-D box [-1, 1]^{n}; claim T(0.97 corner) = {claim:.4f} s "
        f"= {claim / t_max:.4f} T_max, violated only where ||x0|| > 0.97 sqrt({n})",
        build, t_max / claim, True, frac, tags=("corner",),
    )


def _fixed(planted: bool) -> KnownAnswer:
    t_top = float(power_law_settling([[1e3]], BAND, 1.0, 0.5, 1.0, 1.5)[0])
    claim = 0.95 * t_top if planted else None

    def build() -> Campaign:
        from ..signals import Constant
        from ..sim import ClosedLoop, SimConfig

        ctrl = NormPowerLaw(1.0, 0.5, 1.0, 1.5, claim=claim, claim_name="planted: 0.95 T(1e3) (wrong on purpose)")
        system = ClosedLoop(plant=SingleIntegrators(1), controller=ctrl, reference=Constant(np.zeros(1)))
        spec = VerifySpec(
            name="fixed-time" + ("-planted" if planted else ""), description="fixed time x' = -sig^0.5 - sig^1.5",
            scenario="<python>", runs=1000, chunk_size=250, band=BAND, disturbance={"kind": "none"},
            initial={"kind": "log_radii", "components": "full", "radius_min": 1e-2, "radius_max": 1e3, "n_radii": 11, "relative": False},
            bound={"kind": "auto"},
        )
        return Campaign(spec, system, np.ones(1), SimConfig(t1=4.0, dt=1e-3))

    if planted:
        # violated where T(r) > claim: F(r) > claim + F(band) -> r = (tan((claim + F(band)) / 2))^2
        r_star = math.tan((claim + 2 * math.atan(math.sqrt(BAND))) / 2) ** 2
        frac = (math.log10(1e3) - math.log10(r_star)) / 5.0
        return KnownAnswer("fixed-time-planted", f"fixed time, claim 0.95 T(1e3) = {claim:.4f} s, violated for |x0| > {r_star:.4g}",
                           build, 1 / 0.95, True, frac)
    return KnownAnswer("fixed-time", "fixed time with Polyakov's bound 4 s (holds; true worst case T(1e3) = 3.0152 s)",
                       build, t_top / 4.0, False)


class PlantedSignLaw(AbstractController):
    """``u_i = -g K_i(e_i) sign(e_i)`` with ``K_i = k`` for ``e_i >= 0`` and ``k * k_neg`` for
    ``e_i < 0``, ``g = 0.1`` when the initial error has ``e0_j > corner`` for every ``j`` in
    ``planted`` (the planted defect, held in the state), else ``g = 1``. ``claim`` is the
    planted constant bound (see the module docstring)."""

    ref_order = 0
    k: jnp.ndarray
    k_neg: jnp.ndarray
    claim: float = eqx.field(static=True)
    d_max: float = eqx.field(static=True)
    corner: float = eqx.field(static=True, default=0.8)
    planted: tuple[int, ...] = eqx.field(static=True, default=(0, 1, 2))

    def __init__(self, k, k_neg, claim, d_max, corner=0.8, planted=(0, 1, 2)):
        self.k, self.k_neg = jnp.asarray(k, dtype=float), jnp.asarray(k_neg, dtype=float)
        self.claim, self.d_max, self.corner, self.planted = float(claim), float(d_max), float(corner), tuple(planted)

    def init(self, y0, ref0):
        e0 = y0 - ref0[0]
        return jnp.where(jnp.all(e0[jnp.asarray(self.planted)] > self.corner), 1.0, 0.0)[None]

    def control(self, t, s, y, ref, d_hat):
        e = y - ref[0]
        g = jnp.where(s[0] > 0.5, 0.1, 1.0)
        return -g * self.k * jnp.where(e < 0, self.k_neg, 1.0) * jnp.sign(e)

    def deriv(self, t, s, y, ref, d_hat):
        return jnp.zeros_like(s)

    def settling_guarantee(self, x0s, context: GuaranteeContext) -> Guarantee:
        """The planted claim (a constant), for biases within ``d_max`` per channel."""
        B = int(np.shape(x0s)[0])
        n = int(np.shape(x0s)[1])
        d = context.disturbance_bound
        small = Hypothesis.check("sup ||d|| <= d_max sqrt(n)", d is not None and d <= self.d_max * math.sqrt(n) * (1 + 1e-12),
                                 f"sup ||d|| = {d}", B)
        return Guarantee.evaluate(self.claim, [small], signal=context.signal, theorem="planted claim (wrong in a corner)", B=B)


def sign_law_settling(x0, d, band: float, k: float = 1.0, k_neg: float = 1.0, corner: float = 0.8, planted=(0, 1, 2)) -> np.ndarray:
    """Exact settling time of :class:`PlantedSignLaw` under constant biases ``d`` (``(B, n)``
    each): ``max_i (|x0_i| - band) / (K_i - d_i sign(x0_i))``, ``inf`` where a channel outside
    the band does not move towards it."""
    x0, d = np.atleast_2d(np.asarray(x0, float)), np.atleast_2d(np.asarray(d, float))
    g = np.where(np.all(x0[:, list(planted)] > corner, axis=1), 0.1, 1.0)[:, None]
    K = g * k * np.where(x0 < 0, k_neg, 1.0)
    speed = K - d * np.sign(x0)
    outside = np.abs(x0) > band
    T = np.where(outside, np.where(speed > 0, (np.abs(x0) - band) / np.where(speed > 0, speed, 1.0), np.inf), 0.0)
    return T.max(axis=1)


SIGN_BAND = 1e-2
SIGN_D = 0.2
SIGN_N = 5
HEALTHY_AT = 0.86


def _sign_case(decoy: bool) -> KnownAnswer:
    k_neg = 0.9 if decoy else 1.0
    healthy = (1.0 - SIGN_BAND) / (k_neg - SIGN_D)
    claim = healthy / HEALTHY_AT
    name = "sign-decoy-10d" if decoy else "sign-odd-10d"

    def build() -> Campaign:
        from ..signals import Constant
        from ..sim import ClosedLoop, SimConfig

        ctrl = PlantedSignLaw(1.0, k_neg, claim, SIGN_D)
        system = ClosedLoop(plant=SingleIntegrators(SIGN_N), controller=ctrl, reference=Constant(np.zeros(SIGN_N)))
        spec = VerifySpec(
            name=name, description=f"planted corner, 5 sign-law channels and 5 biases ({'decoy' if decoy else 'odd-symmetric'})",
            scenario="<python>", runs=1000, chunk_size=250, band=SIGN_BAND,
            disturbance={"kind": "constant", "amplitude": SIGN_D},
            initial={"kind": "box", "components": "full", "half_width": 1.0}, bound={"kind": "auto"},
        )
        return Campaign(spec, system, np.zeros(SIGN_N), SimConfig(t1=round(1.5 * claim, 1), dt=1e-3))

    where = "the vertex x0 = -1, d = -0.2 (opposite the violating corner)" if decoy else "every vertex with d_i sign(x0_i) = 0.2"
    return KnownAnswer(
        name, f"10-D: 5 sign-law channels + 5 biases, claim {claim:.4f} s; healthy worst {healthy:.4f} s ({HEALTHY_AT} of the claim) "
        f"at {where}; violated exactly where x0_1, x0_2, x0_3 > 0.8 (1e-3 of the space), where channels never settle",
        build, math.inf, True, 1e-3, tags=("corner", "decoy") if decoy else ("corner", "odd"),
        notes=f"healthy worst score {HEALTHY_AT}",
    )


def _problems() -> dict[str, KnownAnswer]:
    probs = [_corner(1), _corner(2), _corner(4), _fixed(False), _fixed(True), _sign_case(False), _sign_case(True)]
    from .seed_cases import seed_problems

    probs += seed_problems()
    return {p.name: p for p in probs}


def _all() -> dict[str, KnownAnswer]:
    return _problems()  # cheap (no simulation): built on every call, no module-level cache


KNOWN_ANSWER = _all  # call: the problems by name (built on first use)


def known_answer_names() -> list[str]:
    return list(_all())


def get_known_answer(name: str) -> KnownAnswer:
    probs = _all()
    if name not in probs:
        from .spec import VerifySpecError

        raise VerifySpecError("problem", name, f"unknown known-answer problem; known: {sorted(probs)}")
    return probs[name]
