"""Closed-form settling-time bounds with their applicability conditions.

Every entry of the catalogue ``docs/settling-time-bounds.md`` (entries 1–15) is a
function returning a :class:`BoundResult`: the bound when the entry's conditions hold, or a
structured "not applicable" naming the failed condition. Notation: ``V >= 0`` is a Lyapunov
function with ``dV/dt <= -Phi(V)``; then ``T(x0) <= int_0^{V(x0)} dV / Phi(V)`` and the
fixed-time bound is that integral with ``V(x0) = inf`` (:func:`settling_time_bound`).

Bad input (a non-real or non-finite parameter where a number is required, a negative
``V0``, a non-square matrix) raises ``ValueError`` naming the field, the value and the rule.
A condition of the theorem that fails (e.g. ``gamma >= 1`` in entry 1) is *not* an error: it
returns ``BoundResult(applicable=False, reason="not applicable, because ...")``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import scipy.integrate
import scipy.special

__all__ = [
    "BoundResult",
    "NotApplicableError",
    "settling_time_bound",
    "finite_time_bound",
    "fast_terminal_bound",
    "polyakov_bound",
    "least_fixed_time_bound",
    "parsegov_bound",
    "bilimit_bound",
    "predefined_exp_bound",
    "predefined_time_bound",
    "scaled_predefined_bound",
    "practical_fixed_time_bound",
    "super_twisting_bound",
    "fixed_time_super_twisting_bound",
    "bi_limit_chain_bound",
    "cascade_bound",
    "homogeneous_norm",
    "homogeneous_projection",
    "homogeneous_scaling_bound",
]

_EMPTY: Mapping[str, float] = MappingProxyType({})


class NotApplicableError(ValueError):
    """Raised by ``float(result)`` when the bound's conditions do not hold."""


@dataclass(frozen=True)
class BoundResult:
    """A settling-time bound, or the reason it does not apply.

    ``value`` is ``nan`` when ``applicable`` is False; ``reason`` then reads
    ``"not applicable, because <failed condition>"``. ``entry`` is the catalogue entry
    number (0 for the generic quadrature), ``source`` the reference, ``details`` named
    intermediate quantities (terms of a sum, exponents, the set radius of entry 10, ...).
    """

    value: float
    applicable: bool
    reason: str
    entry: int
    source: str
    details: Mapping[str, float] = field(default_factory=lambda: _EMPTY)

    def __float__(self) -> float:
        if not self.applicable:
            raise NotApplicableError(f"bound of entry {self.entry} ({self.source}) is {self.reason}")
        return float(self.value)

    def __repr__(self) -> str:
        if self.applicable:
            return f"BoundResult(entry={self.entry}, value={self.value!r})"
        return f"BoundResult(entry={self.entry}, {self.reason})"


def _ok(value: float, entry: int, source: str, conditions: str, **details: float) -> BoundResult:
    return BoundResult(
        value=float(value),
        applicable=True,
        reason=f"applicable: {conditions}",
        entry=entry,
        source=source,
        details=MappingProxyType({k: float(v) for k, v in details.items()}),
    )


def _na(why: str, entry: int, source: str, **details: float) -> BoundResult:
    return BoundResult(
        value=math.nan,
        applicable=False,
        reason=f"not applicable, because {why}",
        entry=entry,
        source=source,
        details=MappingProxyType({k: float(v) for k, v in details.items()}),
    )


def _real(name: str, value, *, allow_inf: bool = False) -> float:
    """Coerce a scalar parameter to float; non-real or nan (or inf unless allowed) is bad input."""
    if isinstance(value, bool):
        raise ValueError(f"{name}={value!r}: must be a real number, not a bool")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: must be a real number") from None
    if arr.ndim != 0:
        raise ValueError(f"{name} has shape {arr.shape}: must be a scalar")
    x = float(arr)
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise ValueError(f"{name}={value!r}: must be finite")
    return x


def _V0(value) -> float:
    v = _real("V0", value, allow_inf=True)
    if v < 0:
        raise ValueError(f"V0={value!r}: a Lyapunov function value must be >= 0")
    return v


# ---------------------------------------------------------------------------------------
# generic quadrature
# ---------------------------------------------------------------------------------------

_SRC_GENERIC = "T <= int_0^V0 dV / Phi(V) (comparison lemma; spec settling-time-bounds, notes)"


def settling_time_bound(
    Phi: Callable[[float], float],
    V0: float = math.inf,
    *,
    rtol: float = 1e-10,
) -> BoundResult:
    """``int_0^{V0} dV / Phi(V)`` by adaptive quadrature (``scipy.integrate.quad``).

    Covers entries 1–9 of the catalogue (and any other comparison function): a closed loop
    with ``dV/dt <= -Phi(V)`` settles within this time; ``V0 = inf`` gives the fixed-time
    bound.

    Substitution. The catalogue suggests a tangent substitution ``V = tan(pi s/2)`` for
    ``V0 = inf``; that leaves an endpoint singularity ``(1 - s)^(-(1 - a))`` for
    ``Phi ~ V^(1 + a)`` at infinity, which QAGS misses for small ``a`` (``a = 0.1`` gives a
    relative error of ~1e-3). We use the exponential substitution ``V = e^s`` instead:
    ``int dV/Phi = int g(s) ds`` with ``g(s) = e^s / Phi(e^s)``, which turns both algebraic
    endpoint singularities (``Phi ~ V^gamma``, ``gamma < 1`` at 0; ``Phi ~ V^(1+a)`` at
    infinity) into exponentially decaying tails of a smooth integrand. The line is cut at
    ``|s| = 690`` (``V`` from 1e-300 to 1e300) into pieces integrated by QAGS, and each cut
    tail is added in closed form assuming a power law there (``int_S^inf g = g(S)/c`` with
    ``c = -d ln g/ds`` measured over the last 10 units of ``s``).

    Not applicable when ``Phi`` is not positive at a visited point (or is nan), when a tail
    does not decay (``c <= 0``: e.g. ``Phi(V) = V`` near 0 is exponential, not finite-time,
    convergence; ``Phi(V) = V^(1/2)`` to infinity is finite- but not fixed-time), when a tail
    is more than 1 % of the total (too slow to evaluate reliably), or when QAGS reports
    non-convergence. ``Phi`` overflowing (``OverflowError`` or ``inf``) counts as
    ``1/Phi = 0``. ``details["abserr"]`` is the quadrature error estimate plus the tails.
    """
    if not callable(Phi):
        raise ValueError(f"Phi={Phi!r}: must be a callable V -> Phi(V)")
    V0 = _V0(V0)
    if V0 == 0:
        return _ok(0.0, 0, _SRC_GENERIC, "V0 = 0", abserr=0.0)

    class _NonPositive(Exception):
        pass

    def g(s: float) -> float:
        v = math.exp(s)
        try:
            ph = float(Phi(v))
        except OverflowError:
            return 0.0
        if math.isinf(ph) and ph > 0:
            return 0.0
        if not ph > 0:
            raise _NonPositive(f"Phi({v!r}) = {ph!r} is not positive")
        return v / ph

    S = 690.0
    s_hi = S if math.isinf(V0) else math.log(V0)
    if s_hi <= -S + 20:
        return _na(f"V0 = {V0!r} is below the quadrature range (1e-290)", 0, _SRC_GENERIC)
    cuts = [c for c in (-S, -200.0, -50.0, -10.0, 0.0, 10.0, 50.0, 200.0) if c < s_hi] + [s_hi]

    def tail(s_end: float, inward: float) -> float:
        g_end, g_in = g(s_end), g(s_end + inward)
        if g_end == 0.0:
            return 0.0
        if g_in == 0.0:
            raise _NonPositive(f"the integrand does not decay towards V = {math.exp(s_end):.3g}")
        c = (math.log(g_in) - math.log(g_end)) / abs(inward)
        if not c > 1e-12:
            raise ArithmeticError(f"the integrand V/Phi(V) does not decay towards V = {math.exp(s_end):.3g}")
        return g_end / c

    total, err = 0.0, 0.0
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", scipy.integrate.IntegrationWarning)
            for lo, hi in zip(cuts[:-1], cuts[1:]):
                val, e = scipy.integrate.quad(g, lo, hi, epsabs=0.0, epsrel=rtol, limit=500)
                total += val
                err += e
        tails = tail(-S, 10.0) + (tail(S, -10.0) if math.isinf(V0) else 0.0)
    except _NonPositive as exc:
        return _na(f"{exc} (Phi must be > 0 on (0, V0])", 0, _SRC_GENERIC)
    except ArithmeticError as exc:
        return _na(f"the integral diverges: {exc}", 0, _SRC_GENERIC)
    except scipy.integrate.IntegrationWarning as exc:
        first = str(exc).strip().splitlines()[0]
        return _na(f"the quadrature did not converge (the integral may diverge): {first}", 0, _SRC_GENERIC)
    total += tails
    if not math.isfinite(total):
        return _na("the integral is not finite", 0, _SRC_GENERIC)
    if tails > 0.01 * total:
        return _na(
            f"the integral diverges or converges too slowly to evaluate (tails beyond V = 1e-300 / 1e300 "
            f"are {tails:.3g} of {total:.3g})",
            0,
            _SRC_GENERIC,
        )
    return _ok(total, 0, _SRC_GENERIC, "Phi > 0 on (0, V0] and the integral converges", abserr=err + tails)


# ---------------------------------------------------------------------------------------
# entries 1-10: scalar comparison inequalities
# ---------------------------------------------------------------------------------------

_SRC = {
    1: "Bhat & Bernstein, SIAM J. Control Optim. 38(3) 2000",
    2: "Yu, Yu, Shirinzadeh, Man, Automatica 41 (2005) (fast terminal)",
    3: "Polyakov, IEEE TAC 57(8) 2012",
    4: "Aldana-Lopez, Gomez-Gutierrez, Jimenez-Rodriguez, Sanchez-Torres, Defoort, IJRNC 29 (2019), least UBST",
    5: "Parsegov, Polyakov, Shcherbakov, CDC 2012 / Doklady Math. 2013",
    6: "Parsegov et al. 2012 re-parametrised (V^(1-a), V^(1+a))",
    7: "Sanchez-Torres, Sanchez, Loukianov, ACC 2015",
    8: "Sanchez-Torres, Gomez-Gutierrez, Lopez, Loukianov, IMA J. Math. Control Inf. 35 (2018)",
    9: "Jimenez-Rodriguez, Munoz-Vazquez, Sanchez-Torres, Defoort, Loukianov, IEEE TAC 65(6) 2020",
    10: "practical fixed-time lemma (entry 3 with alpha -> theta alpha, beta -> theta beta; primary source not verified)",
    11: "Moreno & Osorio, IEEE TAC 57(4) 2012",
    12: "auv2019 (Complexity 2019) eq. (12), Lemma 3, attributed to Basin et al. (ref [33])",
    13: "auv2019 (Complexity 2019) eq. (18), Lemma 4, attributed to its ref [2] (Basin, Shtessel, Aldukali 2016)",
    14: "auv2019 (Complexity 2019) eq. (31)",
    15: "Bhat & Bernstein, MCSS 17 (2005); Andrieu, Praly, Astolfi, SICON 47 (2008)",
}


def finite_time_bound(V0: float, k: float, gamma: float) -> BoundResult:
    """Entry 1: ``dV/dt <= -k V^gamma`` with ``k > 0``, ``0 < gamma < 1`` gives
    ``T <= V0^(1-gamma) / (k (1 - gamma))`` (Bhat & Bernstein 2000, Theorem 4.2). Tight."""
    V0, k, gamma = _V0(V0), _real("k", k), _real("gamma", gamma)
    if not k > 0:
        return _na(f"k = {k} is not > 0", 1, _SRC[1])
    if not 0 < gamma < 1:
        return _na(f"gamma = {gamma} is not in (0, 1)", 1, _SRC[1])
    if math.isinf(V0):
        return _na("V0 = inf (a finite-time bound grows without limit with V0)", 1, _SRC[1])
    return _ok(V0 ** (1 - gamma) / (k * (1 - gamma)), 1, _SRC[1], "k > 0, 0 < gamma < 1")


def fast_terminal_bound(V0: float, alpha: float, beta: float, gamma: float) -> BoundResult:
    """Entry 2: ``dV/dt <= -alpha V - beta V^gamma`` (``alpha, beta > 0``, ``0 < gamma < 1``)
    gives ``T <= ln((alpha V0^(1-gamma) + beta) / beta) / (alpha (1 - gamma))``
    (Yu, Yu, Shirinzadeh, Man 2005, fast terminal sliding mode). Tight."""
    V0, alpha, beta, gamma = _V0(V0), _real("alpha", alpha), _real("beta", beta), _real("gamma", gamma)
    for name, v in (("alpha", alpha), ("beta", beta)):
        if not v > 0:
            return _na(f"{name} = {v} is not > 0", 2, _SRC[2])
    if not 0 < gamma < 1:
        return _na(f"gamma = {gamma} is not in (0, 1)", 2, _SRC[2])
    if math.isinf(V0):
        return _na("V0 = inf (the bound grows like ln V0)", 2, _SRC[2])
    val = math.log1p(alpha * V0 ** (1 - gamma) / beta) / (alpha * (1 - gamma))
    return _ok(val, 2, _SRC[2], "alpha, beta > 0, 0 < gamma < 1")


def _fixed_time_conditions(entry: int, alpha, beta, p, q, k) -> tuple[tuple[float, ...], BoundResult | None]:
    vals = tuple(_real(n, v) for n, v in (("alpha", alpha), ("beta", beta), ("p", p), ("q", q), ("k", k)))
    for name, v in zip(("alpha", "beta", "p", "q", "k"), vals):
        if not v > 0:
            return vals, _na(f"{name} = {v} is not > 0", entry, _SRC[entry])
    _, _, p, q, k = vals
    if not p * k < 1:
        return vals, _na(f"p k = {p * k} is not < 1", entry, _SRC[entry])
    if not q * k > 1:
        return vals, _na(f"q k = {q * k} is not > 1", entry, _SRC[entry])
    return vals, None


def polyakov_bound(alpha: float, beta: float, p: float, q: float, k: float) -> BoundResult:
    """Entry 3: ``dV/dt <= -(alpha V^p + beta V^q)^k`` with ``alpha, beta, p, q, k > 0``,
    ``p k < 1 < q k`` gives ``T <= 1/(alpha^k (1 - p k)) + 1/(beta^k (q k - 1))``
    (Polyakov, IEEE TAC 57(8) 2012, Lemma 1). An upper bound, not tight: it splits the
    integral at ``V = 1`` and drops the other term (see :func:`least_fixed_time_bound`)."""
    (alpha, beta, p, q, k), bad = _fixed_time_conditions(3, alpha, beta, p, q, k)
    if bad is not None:
        return bad
    t0 = 1.0 / (alpha**k * (1 - p * k))
    t1 = 1.0 / (beta**k * (q * k - 1))
    return _ok(t0 + t1, 3, _SRC[3], "alpha, beta, p, q, k > 0, p k < 1 < q k", near_zero=t0, near_infinity=t1)


def least_fixed_time_bound(alpha: float, beta: float, p: float, q: float, k: float) -> BoundResult:
    """Entry 4: the least upper bound of the settling time of
    ``dV/dt = -(alpha V^p + beta V^q)^k`` (``p k < 1 < q k``):
    ``T_f = Gamma(a) Gamma(b) / (alpha^k Gamma(k) (q - p)) (alpha/beta)^a`` with
    ``a = (1 - k p)/(q - p)``, ``b = (k q - 1)/(q - p)``
    (Aldana-López et al., IJRNC 29 (2019), Lemma 1 / Theorem 1). Evaluated with
    ``gammaln`` so that large arguments do not overflow. Tight."""
    (alpha, beta, p, q, k), bad = _fixed_time_conditions(4, alpha, beta, p, q, k)
    if bad is not None:
        return bad
    a = (1 - k * p) / (q - p)
    b = (k * q - 1) / (q - p)
    log_t = (
        scipy.special.gammaln(a)
        + scipy.special.gammaln(b)
        - scipy.special.gammaln(k)
        - k * math.log(alpha)
        - math.log(q - p)
        + a * (math.log(alpha) - math.log(beta))
    )
    return _ok(math.exp(log_t), 4, _SRC[4], "alpha, beta, p, q, k > 0, p k < 1 < q k", a=a, b=b)


def parsegov_bound(alpha: float, beta: float, gamma: float) -> BoundResult:
    """Entry 5: ``dV/dt <= -alpha V^(1 - 1/(2 gamma)) - beta V^(1 + 1/(2 gamma))`` with
    ``alpha, beta > 0``, ``gamma > 1/2`` gives ``T <= pi gamma / sqrt(alpha beta)``
    (Parsegov, Polyakov, Shcherbakov, CDC 2012; equal to Zuo & Tie 2014 with mu = 2 gamma).
    Tight (entry 4 with k = 1, q - p = 1/gamma)."""
    alpha, beta, gamma = _real("alpha", alpha), _real("beta", beta), _real("gamma", gamma)
    for name, v in (("alpha", alpha), ("beta", beta)):
        if not v > 0:
            return _na(f"{name} = {v} is not > 0", 5, _SRC[5])
    if not gamma > 0.5:
        return _na(f"gamma = {gamma} is not > 1/2", 5, _SRC[5])
    return _ok(math.pi * gamma / math.sqrt(alpha * beta), 5, _SRC[5], "alpha, beta > 0, gamma > 1/2")


def bilimit_bound(alpha: float, beta: float, a: float) -> BoundResult:
    """Entry 6: ``dV/dt <= -alpha V^(1-a) - beta V^(1+a)`` with ``alpha, beta > 0``,
    ``0 < a < 1`` gives ``T <= pi / (2 a sqrt(alpha beta))`` (entry 5 re-parametrised). Tight."""
    alpha, beta, a = _real("alpha", alpha), _real("beta", beta), _real("a", a)
    for name, v in (("alpha", alpha), ("beta", beta)):
        if not v > 0:
            return _na(f"{name} = {v} is not > 0", 6, _SRC[6])
    if not 0 < a < 1:
        return _na(f"a = {a} is not in (0, 1)", 6, _SRC[6])
    return _ok(math.pi / (2 * a * math.sqrt(alpha * beta)), 6, _SRC[6], "alpha, beta > 0, 0 < a < 1")


def predefined_exp_bound(Tc: float, p: float) -> BoundResult:
    """Entry 7: ``dV/dt <= -exp(V^p) V^(1-p) / (p Tc)`` with ``0 < p <= 1``, ``Tc > 0`` gives
    ``T <= Tc`` (Sánchez-Torres, Sánchez, Loukianov, ACC 2015). ``Tc`` is the least bound."""
    Tc, p = _real("Tc", Tc), _real("p", p)
    if not Tc > 0:
        return _na(f"Tc = {Tc} is not > 0", 7, _SRC[7])
    if not 0 < p <= 1:
        return _na(f"p = {p} is not in (0, 1]", 7, _SRC[7])
    return _ok(Tc, 7, _SRC[7], "Tc > 0, 0 < p <= 1")


def predefined_time_bound(Tc: float, p: float) -> BoundResult:
    """Entry 8: ``dV/dt <= -pi/(2 p Tc) (V^(1-p) + V^(1+p))`` with ``0 < p < 1``, ``Tc > 0``
    gives ``T <= Tc`` (Sánchez-Torres, Gómez-Gutiérrez, López, Loukianov, IMA JMCI 35 (2018),
    in the normalisation where ``int_0^inf dV/Phi = Tc``). Tight."""
    Tc, p = _real("Tc", Tc), _real("p", p)
    if not Tc > 0:
        return _na(f"Tc = {Tc} is not > 0", 8, _SRC[8])
    if not 0 < p < 1:
        return _na(f"p = {p} is not in (0, 1)", 8, _SRC[8])
    return _ok(Tc, 8, _SRC[8], "Tc > 0, 0 < p < 1")


def scaled_predefined_bound(Tc: float, Phi: Callable[[float], float], *, rtol: float = 1e-6) -> BoundResult:
    """Entry 9: ``dV/dt <= -Phi(V) / Tc`` with ``Phi(0) = 0``, ``Phi > 0`` on ``(0, inf)`` and
    ``int_0^inf dz / Phi(z) = 1`` gives ``T <= Tc`` (Jiménez-Rodríguez, Muñoz-Vázquez,
    Sánchez-Torres, Defoort, Loukianov, IEEE TAC 65(6) 2020). The normalisation integral is
    checked by :func:`settling_time_bound` to relative tolerance ``rtol``; the measured
    integral is in ``details["integral"]``."""
    Tc = _real("Tc", Tc)
    if not callable(Phi):
        raise ValueError(f"Phi={Phi!r}: must be a callable z -> Phi(z)")
    if not Tc > 0:
        return _na(f"Tc = {Tc} is not > 0", 9, _SRC[9])
    phi0 = float(Phi(0.0))
    if phi0 != 0:
        return _na(f"Phi(0) = {phi0} is not 0", 9, _SRC[9])
    integral = settling_time_bound(Phi, math.inf)
    if not integral.applicable:
        return _na(f"int_0^inf dz/Phi(z) is not a finite positive number ({integral.reason})", 9, _SRC[9])
    if abs(integral.value - 1.0) > rtol:
        return _na(
            f"int_0^inf dz/Phi(z) = {integral.value:.10g} is not 1 (tolerance {rtol:g}); "
            f"rescale Phi by this factor",
            9,
            _SRC[9],
            integral=integral.value,
        )
    return _ok(Tc, 9, _SRC[9], "Phi(0) = 0, Phi > 0 on (0, inf), int_0^inf dz/Phi = 1", integral=integral.value)


def practical_fixed_time_bound(
    alpha: float, beta: float, p: float, q: float, vartheta: float, theta: float
) -> BoundResult:
    """Entry 10 (practical fixed time): ``dV/dt <= -alpha V^p - beta V^q + vartheta`` with
    ``alpha, beta > 0``, ``0 < p < 1 < q``, ``vartheta > 0``, ``0 < theta < 1``: ``V`` reaches
    ``{V <= R}``, ``R = min[(vartheta/((1-theta) alpha))^(1/p), (vartheta/((1-theta) beta))^(1/q)]``,
    within ``T <= 1/(alpha theta (1-p)) + 1/(beta theta (q-1))``.

    ``value`` is the time; the set radius ``R`` (a bound on ``V``) is ``details["radius"]``.
    Outside ``{V <= R}`` one of the two rate terms dominates ``vartheta / (1 - theta)``, so
    ``dV/dt <= -theta (alpha V^p + beta V^q)`` and entry 3 with ``k = 1`` applies. Not tight.
    """
    alpha, beta, p, q = _real("alpha", alpha), _real("beta", beta), _real("p", p), _real("q", q)
    vartheta, theta = _real("vartheta", vartheta), _real("theta", theta)
    for name, v in (("alpha", alpha), ("beta", beta), ("vartheta", vartheta)):
        if not v > 0:
            return _na(f"{name} = {v} is not > 0", 10, _SRC[10])
    if not 0 < p < 1:
        return _na(f"p = {p} is not in (0, 1)", 10, _SRC[10])
    if not q > 1:
        return _na(f"q = {q} is not > 1", 10, _SRC[10])
    if not 0 < theta < 1:
        return _na(f"theta = {theta} is not in (0, 1)", 10, _SRC[10])
    radius = min(
        (vartheta / ((1 - theta) * alpha)) ** (1 / p),
        (vartheta / ((1 - theta) * beta)) ** (1 / q),
    )
    t = 1 / (alpha * theta * (1 - p)) + 1 / (beta * theta * (q - 1))
    return _ok(t, 10, _SRC[10], "alpha, beta, vartheta > 0, 0 < p < 1 < q, 0 < theta < 1", radius=radius)


# ---------------------------------------------------------------------------------------
# entries 11-15: structured designs
# ---------------------------------------------------------------------------------------


def _spd(name: str, M) -> np.ndarray:
    try:
        A = np.asarray(M, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={M!r}: must be a real square matrix") from None
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"{name} has shape {A.shape}: must be a square matrix")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{name} has non-finite entries")
    if not np.allclose(A, A.T, rtol=1e-10, atol=1e-12):
        raise ValueError(f"{name} is not symmetric")
    return 0.5 * (A + A.T)


def super_twisting_bound(V0: float, P, Q) -> BoundResult:
    """Entry 11: super-twisting with ``zeta = (sig^(1/2) x1, x2)``, ``V = zeta^T P zeta``;
    under the Moreno–Osorio gain conditions (``P > 0`` solving the Lyapunov inequality
    ``A^T P + P A <= -Q`` with ``Q > 0``), ``dV/dt <= -c V^(1/2)`` with
    ``c = lambda_min^(1/2)(P) lambda_min(Q) / lambda_max(P)``, hence
    ``T <= 2 V0^(1/2) / c`` (Moreno & Osorio, IEEE TAC 57(4) 2012, Theorem 2, unperturbed
    case). The gain conditions themselves are the caller's responsibility: this function
    checks only that ``P`` and ``Q`` are positive definite. Finite time; not tight."""
    V0 = _V0(V0)
    P, Q = _spd("P", P), _spd("Q", Q)
    if P.shape != Q.shape:
        raise ValueError(f"P has shape {P.shape} and Q has shape {Q.shape}: must match")
    lp = np.linalg.eigvalsh(P)
    lq = np.linalg.eigvalsh(Q)
    if not lp[0] > 0:
        return _na(f"P is not positive definite (lambda_min = {lp[0]})", 11, _SRC[11])
    if not lq[0] > 0:
        return _na(f"Q is not positive definite (lambda_min = {lq[0]})", 11, _SRC[11])
    if math.isinf(V0):
        return _na("V0 = inf (a finite-time bound grows without limit with V0)", 11, _SRC[11])
    c = math.sqrt(lp[0]) * lq[0] / lp[-1]
    return _ok(2 * math.sqrt(V0) / c, 11, _SRC[11], "P > 0, Q > 0", c=c)


def fixed_time_super_twisting_bound(
    phi1: float, phi2: float, eta: float, p: float, L: float, eps: float | str | None = None
) -> BoundResult:
    """Entry 12: fixed-time super-twisting-like law of auv2019, Lemma 3 (eq. (12), attributed
    to Basin et al.): ``u = -phi1 sig^(1/2) x - phi2 sig^p x + y``, ``dy/dt = -eta sign x``,
    ``|df/dt| <= L``;

    ``T <= (1/(phi2 (p-1) eps^(p-1)) + 2 eps^(1/2)/phi1) (1 + 1/(m (1/M - h(phi1)/phi1)))``

    with ``M = eta + L``, ``m = eta - L``, ``h(phi1) = 1/phi1 + (2 e/(m phi1))^(1/3)`` (``e``
    Euler's number), any ``eps > 0``; ``eps=None`` takes ``eps* = (phi1/phi2)^(1/(p - 1/2))``,
    the minimiser of the first factor; ``eps="seed"`` takes the paper's printed
    ``(phi1/phi2)^(1/(p + 1/2))``, which is not the minimiser (docs/papers/auv2019.md §0.3, §12 item 1).

    Conditions: ``phi1, phi2 > 0``, ``p > 1``, ``L >= 0``, ``eta > L`` and
    ``phi1 > M h(phi1)``. **Valid only for ``y(t0) + f(t0) = 0``**: in general the settling
    time is at least ``|y(t0) + f(t0)| / (eta + L)`` (catalogue entry 12, derived and
    confirmed by simulation), so this is not a bound for an arbitrary initial integrator
    state. Not tight. ``details`` holds the two factors and ``eps``.
    """
    phi1, phi2, eta, p, L = (_real(n, v) for n, v in (("phi1", phi1), ("phi2", phi2), ("eta", eta), ("p", p), ("L", L)))
    if L < 0:
        raise ValueError(f"L={L!r}: a bound on |df/dt| must be >= 0")
    for name, v in (("phi1", phi1), ("phi2", phi2)):
        if not v > 0:
            return _na(f"{name} = {v} is not > 0", 12, _SRC[12])
    if not p > 1:
        return _na(f"p = {p} is not > 1", 12, _SRC[12])
    if not eta > L:
        return _na(f"eta = {eta} is not > L = {L}", 12, _SRC[12])
    if eps is None:
        eps_v = (phi1 / phi2) ** (1 / (p - 0.5))
    elif isinstance(eps, str):
        if eps != "seed":
            raise ValueError(f"eps={eps!r}: must be a number > 0, None (eps*) or 'seed' ((phi1/phi2)^(1/(p + 1/2)))")
        eps_v = (phi1 / phi2) ** (1 / (p + 0.5))  # as printed in auv2019; not the minimiser (docs/papers/auv2019.md §0.3)
    else:
        eps_v = _real("eps", eps)
        if not eps_v > 0:
            raise ValueError(f"eps={eps!r}: must be > 0 (or None for eps*)")
    M, m = eta + L, eta - L
    h = 1 / phi1 + (2 * math.e / (m * phi1)) ** (1 / 3)
    if not phi1 > M * h:
        return _na(
            f"phi1 = {phi1} is not > M h(phi1) = {M * h:.6g} (phi1/h(phi1) = {phi1 / h:.6g} <= M = eta + L = {M})",
            12,
            _SRC[12],
            h=h,
        )
    f1 = 1 / (phi2 * (p - 1) * eps_v ** (p - 1)) + 2 * math.sqrt(eps_v) / phi1
    f2 = 1 + 1 / (m * (1 / M - h / phi1))
    return _ok(
        f1 * f2,
        12,
        _SRC[12],
        "phi1, phi2 > 0, p > 1, eta > L, phi1 > M h(phi1); valid only for y(t0) + f(t0) = 0",
        reaching_factor=f1,
        twisting_factor=f2,
        eps=eps_v,
        h=h,
    )


def bi_limit_chain_bound(
    k,
    K,
    gamma_n: float,
    eta_n: float,
    Q=None,
    Q1=None,
    r: float | None = None,
) -> BoundResult:
    """Entry 13: bi-limit homogeneous chain controller of auv2019, Lemma 4 (eq. (18),
    attributed to its ref [2]): ``u = -sum k_i sig^(gamma_i) x_i - sum K_i sig^(eta_i) x_i``;

    ``T <= lambda_max(P)^rho / (r0 rho) + 1 / (r1 varpi r^varpi)``

    with ``rho = (1 - gamma)/gamma``, ``varpi = (eta - 1)/eta`` (``gamma = gamma_n``,
    ``eta = eta_n``), ``r0 = lambda_min(Q)/lambda_max(P)``, ``r1 = lambda_min(Q1)/lambda_max(P1)``,
    ``0 < r <= lambda_min(P1)`` (``r=None`` takes ``lambda_min(P1)``), and ``P A + A^T P = -Q``,
    ``P1 A1 + A1^T P1 = -Q1`` for the companion matrices ``A``, ``A1`` of ``k`` and ``K``
    (``Q = Q1 = I`` by default).

    Conditions: both gain polynomials Hurwitz, ``0 < gamma_n < 1``, ``eta_n > 1``, the
    Bhat–Bernstein exponent recurrence valid for both. Heuristic (the lemma holds only for
    exponents near 1) and very conservative. ``details``: the two terms.
    """
    from .math import companion, homogeneous_exponents, is_hurwitz, lyapunov

    def vec(name, v):
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name}={v!r}: must be a 1-D sequence of gains") from None
        if a.ndim != 1 or a.size < 1 or not np.all(np.isfinite(a)):
            raise ValueError(f"{name}={v!r}: must be a non-empty 1-D sequence of finite gains")
        return a

    k, K = vec("k", k), vec("K", K)
    if k.size != K.size:
        raise ValueError(f"k has {k.size} gains and K has {K.size}: must match")
    n = k.size
    gamma_n, eta_n = _real("gamma_n", gamma_n), _real("eta_n", eta_n)
    if not 0 < gamma_n < 1:
        return _na(f"gamma_n = {gamma_n} is not in (0, 1)", 13, _SRC[13])
    if not eta_n > 1:
        return _na(f"eta_n = {eta_n} is not > 1", 13, _SRC[13])
    for name, g in (("gamma_n", gamma_n), ("eta_n", eta_n)):
        try:
            homogeneous_exponents(n, g)
        except ValueError as exc:
            return _na(f"the exponent recurrence fails for {name}: {exc}", 13, _SRC[13])
    A, A1 = companion(k), companion(K)
    if not is_hurwitz(A):
        return _na(f"the gain polynomial of k = {k.tolist()} is not Hurwitz", 13, _SRC[13])
    if not is_hurwitz(A1):
        return _na(f"the gain polynomial of K = {K.tolist()} is not Hurwitz", 13, _SRC[13])
    Q = np.eye(n) if Q is None else _spd("Q", Q)
    Q1 = np.eye(n) if Q1 is None else _spd("Q1", Q1)
    for name, M in (("Q", Q), ("Q1", Q1)):
        if M.shape != (n, n):
            raise ValueError(f"{name} has shape {M.shape}: must be ({n}, {n})")
        if not np.linalg.eigvalsh(M)[0] > 0:
            return _na(f"{name} is not positive definite", 13, _SRC[13])
    P, P1 = lyapunov(A, Q), lyapunov(A1, Q1)
    lP, lP1 = np.linalg.eigvalsh(P), np.linalg.eigvalsh(P1)
    r_v = lP1[0] if r is None else _real("r", r)
    if not 0 < r_v <= lP1[0] * (1 + 1e-12):
        return _na(f"r = {r_v} is not in (0, lambda_min(P1) = {lP1[0]:.6g}]", 13, _SRC[13])
    rho = (1 - gamma_n) / gamma_n
    varpi = (eta_n - 1) / eta_n
    r0 = np.linalg.eigvalsh(Q)[0] / lP[-1]
    r1 = np.linalg.eigvalsh(Q1)[0] / lP1[-1]
    t0 = lP[-1] ** rho / (r0 * rho)
    t1 = 1 / (r1 * varpi * r_v**varpi)
    return _ok(
        t0 + t1,
        13,
        _SRC[13],
        "Hurwitz gain polynomials, 0 < gamma_n < 1 < eta_n, 0 < r <= lambda_min(P1) (heuristic: exponents near 1)",
        near_zero=t0,
        near_infinity=t1,
        r=r_v,
    )


def cascade_bound(T1: float | BoundResult, T2: float | BoundResult, *, reaching: float | None = None) -> BoundResult:
    """Entry 14: observer + controller cascade of auv2019, eq. (31): ``T_z <= T1 + T2`` when
    the observer converges within ``T1`` (entry 12) and the controller within ``T2``
    (entry 13) from the state reached at ``T1``.

    Caveat (catalogue entry 14): the paper's bound is not tight **and incomplete** — it omits
    the finite-time reaching of the sliding variable ``s`` (at most ``|u_n(T1)| / eta_s``).
    Pass that reaching time as ``reaching`` to include it; otherwise ``details["reaching"]``
    is ``nan`` to mark the omission. ``T1`` and ``T2`` may be floats or :class:`BoundResult`;
    a non-applicable input makes the cascade non-applicable.
    """
    parts = []
    for name, t in (("T1", T1), ("T2", T2)):
        if isinstance(t, BoundResult):
            if not t.applicable:
                return _na(f"{name} (entry {t.entry}) is {t.reason}", 14, _SRC[14])
            t = t.value
        t = _real(name, t, allow_inf=True)
        if t < 0:
            raise ValueError(f"{name}={t!r}: a settling time must be >= 0")
        if math.isinf(t):
            return _na(f"{name} is infinite", 14, _SRC[14])
        parts.append(t)
    if reaching is None:
        reach = math.nan
        total = parts[0] + parts[1]
        cond = "T1, T2 finite (the reaching time of s is NOT included)"
    else:
        reach = _real("reaching", reaching)
        if reach < 0:
            raise ValueError(f"reaching={reaching!r}: a reaching time must be >= 0")
        total = parts[0] + parts[1] + reach
        cond = "T1, T2, reaching finite"
    return _ok(total, 14, _SRC[14], cond, T1=parts[0], T2=parts[1], reaching=reach)


def homogeneous_norm(x, r, p: float = 2.0) -> float:
    """Homogeneous norm ``||x||_{r,p} = (sum_i |x_i|^(p/r_i))^(1/p)`` for weights ``r_i > 0``;
    it satisfies ``||Lambda_lambda x|| = lambda ||x||`` for the dilation
    ``(Lambda_lambda x)_i = lambda^(r_i) x_i`` (Bhat & Bernstein, MCSS 17 (2005))."""
    x = np.asarray(x, dtype=float)
    r = np.broadcast_to(np.asarray(r, dtype=float), x.shape)
    if np.any(r <= 0):
        raise ValueError(f"r={r.tolist()}: every weight must be > 0")
    if not p > 0:
        raise ValueError(f"p={p!r}: must be > 0")
    return float(np.sum(np.abs(x) ** (p / r)) ** (1 / p))


def homogeneous_projection(x, r, p: float = 2.0) -> np.ndarray:
    """Projection ``x_hat = Lambda_{1/||x||_r} x`` of ``x != 0`` onto the homogeneous unit
    sphere ``||x_hat||_r = 1`` (entry 15)."""
    x = np.asarray(x, dtype=float)
    nrm = homogeneous_norm(x, r, p)
    if nrm == 0:
        raise ValueError("x = 0 has no projection onto the homogeneous unit sphere")
    r = np.broadcast_to(np.asarray(r, dtype=float), x.shape)
    return x / nrm**r


def homogeneous_scaling_bound(T_unit: float, x0, r, kappa: float, p: float = 2.0) -> BoundResult:
    """Entry 15: for an asymptotically stable vector field homogeneous of degree ``kappa``
    with weights ``r`` (``f(Lambda_l x) = l^kappa Lambda_l f(x)``), trajectories scale as
    ``x(t; Lambda_l x0) = Lambda_l x(l^kappa t; x0)``, so
    ``T(x0) = T(x_hat) ||x0||_r^(-kappa)`` (Bhat & Bernstein, MCSS 17 (2005), Prop. 8.1;
    Andrieu, Praly, Astolfi, SICON 47 (2008)).

    ``T_unit`` is the settling time of the projection ``x_hat`` (or its supremum over the
    unit sphere, computed numerically, which makes the result a bound for every ``x0`` with
    the same ``||x0||_r``). Finite time needs ``kappa < 0``; ``kappa >= 0`` is not
    applicable (degree 0 is exponential; positive degree does not converge in finite time
    from small ``x0``). Bi-limit homogeneity (degree < 0 at 0, > 0 at infinity) gives fixed
    time, which this scaling alone does not bound.
    """
    T_unit, kappa = _real("T_unit", T_unit), _real("kappa", kappa)
    if T_unit < 0:
        raise ValueError(f"T_unit={T_unit!r}: a settling time must be >= 0")
    nrm = homogeneous_norm(x0, r, p)
    if not kappa < 0:
        return _na(f"kappa = {kappa} is not < 0 (homogeneous finite-time stability needs negative degree)", 15, _SRC[15])
    return _ok(T_unit * nrm ** (-kappa), 15, _SRC[15], "homogeneous of degree kappa < 0, asymptotically stable", norm=nrm)
