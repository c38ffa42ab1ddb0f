"""The predefined-time stability lemma (ptsmc2025, Lemma 3, inequality (7); docs/papers/ptsmc2025.md §1).

Sánchez-Torres form. Let ``0 < p < 1`` and ``T > 0``. If ``V >= 0`` satisfies

    V' <= -Phi(V),    Phi(V) = (pi / (p T)) (V^(1 - p/2) + V^(1 + p/2))        (7)

then ``V(t) = 0`` for all ``t >= T``, whatever ``V(0)``: ``T`` is the *user-set*
(predefined) time. The proof substitutes ``W = V^(p/2)``, which turns (7) into
``W' <= -(pi / (2T)) (1 + W^2)``; integrating, the comparison equation reaches 0 at

    t*(V0) = (2T / pi) arctan(V0^(p/2)) < T,

so ``T`` is the least upper bound, approached only as ``V0 -> infinity``. This is entry 8
of the settling-time catalogue (``docs/settling-time-bounds.md``) with ``p -> p/2``, and a
special case of the general criterion of entry 9 (Jiménez-Rodríguez et al., IEEE TAC
65(6), 2020): any ``Phi`` with ``Phi(0) = 0``, ``Phi > 0`` on ``(0, inf)`` and
``int_0^inf dz / Phi(z) = T_f`` becomes predefined-time with time ``T_c`` after the
time-scaling ``Phi -> (T_f / T_c) Phi`` (:func:`time_scaled`).

Practical version (Lemma 3', docs/papers/ptsmc2025.md §1, derived there and re-checked here): if
``V' <= -Phi(V) + delta`` with ``delta >= 0`` and ``0 < theta < 1``, then ``V`` enters
and stays in ``{V <= V*}`` within ``T / (1 - theta)``, where

    V* = min( (delta / (theta c))^(2 / (2 - p)), (delta / (theta c))^(2 / (2 + p)) ),
    c  = pi / (p T)

(:func:`practical_neighbourhood`).

General criterion (catalogue entry 9): (7) is ``V' <= -(1/T) Phi1(V)`` with the
normalised ``Phi1(z) = (pi/p)(z^(1-p/2) + z^(1+p/2))``, ``int_0^inf dz/Phi1 = 1``
(:func:`normalised_lemma_phi`); :func:`general_criterion` checks the entry-9 conditions
(``Phi(0) = 0``, ``Phi > 0``, unit integral) for any ``Phi`` through
``timebound.bounds.scaled_predefined_bound``, and returns ``T_c`` or "not applicable".
The quadrature cross-check of the normalisation
(:func:`quadrature_settling_time`) uses the catalogue's generic routine
``timebound.bounds.settling_time_bound``; this module does not duplicate it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike

from . import _config  # noqa: F401
from .math import safe_pow, sig

__all__ = [
    "lemma_gain",
    "lemma_phi",
    "comparison_settling_time",
    "scalar_predefined_field",
    "time_scaled",
    "PracticalNeighbourhood",
    "practical_neighbourhood",
    "quadrature_settling_time",
    "normalised_lemma_phi",
    "general_criterion",
]


def _check_p_T(p: float, T: float, *, p_name: str = "p", T_name: str = "T") -> None:
    if not (isinstance(p, (int, float)) and 0.0 < float(p) < 1.0):
        raise ValueError(f"{p_name}={p!r}: must satisfy 0 < {p_name} < 1")
    if not (isinstance(T, (int, float)) and float(T) > 0.0 and math.isfinite(float(T))):
        raise ValueError(f"{T_name}={T!r}: must be a finite number > 0")


def lemma_gain(p: float, T: float) -> float:
    """``c = pi / (p T)``: the gain of inequality (7) that makes ``T`` the predefined time."""
    _check_p_T(p, T)
    return math.pi / (float(p) * float(T))


def lemma_phi(V: ArrayLike, p: float, T: float) -> Array:
    """``Phi(V) = (pi / (p T)) (V^(1 - p/2) + V^(1 + p/2))``, the right-hand side of (7).

    Elementwise, JAX-traceable, finite (with a finite gradient) at ``V = 0``.
    """
    c = lemma_gain(p, T)
    V = jnp.asarray(V, dtype=float)
    return c * (safe_pow(V, 1.0 - p / 2.0) + safe_pow(V, 1.0 + p / 2.0))


def comparison_settling_time(V0: ArrayLike, p: float, T: float) -> Array:
    """Settling time of the comparison equation ``V' = -Phi(V)`` from ``V(0) = V0``:
    ``(2T / pi) arctan(V0^(p/2))`` (proof of Lemma 3, eqs. (11)–(15)); ``T`` at ``V0 = inf``."""
    _check_p_T(p, T)
    V0 = jnp.asarray(V0, dtype=float)
    if bool(jnp.any(V0 < 0)):
        raise ValueError(f"V0={V0!r}: must be >= 0")
    W0 = jnp.where(jnp.isinf(V0), jnp.inf, safe_pow(jnp.where(jnp.isinf(V0), 1.0, V0), p / 2.0))
    return (2.0 * T / math.pi) * jnp.arctan(W0)


def scalar_predefined_field(x: ArrayLike, p: float, T: float) -> Array:
    """``x' = -(pi / (2 p T)) (sig^(1-p)(x) + sig^(1+p)(x))``: the scalar system whose
    ``V = x^2`` satisfies (7) with equality (docs/papers/ptsmc2025.md §1, scalar check)."""
    _check_p_T(p, T)
    x = jnp.asarray(x, dtype=float)
    return -(math.pi / (2.0 * p * T)) * (sig(x, 1.0 - p) + sig(x, 1.0 + p))


def time_scaled(phi: Callable[[Array], Array], T_c: float, T_f: float | None = None) -> Callable[[Array], Array]:
    """Time-scaling of the general criterion (catalogue entry 9, Jiménez-Rodríguez 2020).

    Given a fixed-time ``Phi`` whose comparison equation ``V' = -Phi(V)`` has the least
    uniform settling bound ``T_f = int_0^inf dz / Phi(z)``, return ``V -> (T_f / T_c) Phi(V)``,
    whose least bound is exactly ``T_c``. Without ``T_f`` it is computed by quadrature
    (:func:`quadrature_settling_time`'s catalogue routine).
    """
    if not (isinstance(T_c, (int, float)) and T_c > 0 and math.isfinite(T_c)):
        raise ValueError(f"T_c={T_c!r}: must be a finite number > 0")
    if T_f is None:
        T_f = _catalogue_bound(phi, math.inf)
    if not (T_f > 0 and math.isfinite(T_f)):
        raise ValueError(f"T_f={T_f!r}: Phi is not fixed-time (int_0^inf dz/Phi must be finite and > 0)")
    factor = float(T_f) / float(T_c)
    return lambda V: factor * phi(V)


@dataclasses.dataclass(frozen=True)
class PracticalNeighbourhood:
    """Outcome of Lemma 3': the ultimate set ``{V <= V_star}`` and the time to reach it."""

    V_star: float
    reach_time: float
    theta: float


def practical_neighbourhood(delta: float, p: float, T: float, theta: float = 0.5) -> PracticalNeighbourhood:
    """Lemma 3' (docs/papers/ptsmc2025.md §1): ``V' <= -c (V^(1-p/2) + V^(1+p/2)) + delta``, ``c = pi/(pT)``.

    ``V`` enters ``{V <= V*}`` within ``T / (1 - theta)`` and stays, with
    ``V* = min((delta/(theta c))^(2/(2-p)), (delta/(theta c))^(2/(2+p)))`` (the minimum is
    right: outside the set either term alone already exceeds ``delta / theta``).
    """
    _check_p_T(p, T)
    if not (isinstance(theta, (int, float)) and 0.0 < theta < 1.0):
        raise ValueError(f"theta={theta!r}: must satisfy 0 < theta < 1")
    if not (isinstance(delta, (int, float)) and delta >= 0 and math.isfinite(delta)):
        raise ValueError(f"delta={delta!r}: must be a finite number >= 0")
    c = lemma_gain(p, T)
    r = float(delta) / (theta * c)
    V_star = min(r ** (2.0 / (2.0 - p)), r ** (2.0 / (2.0 + p))) if r > 0 else 0.0
    return PracticalNeighbourhood(V_star=V_star, reach_time=float(T) / (1.0 - theta), theta=float(theta))


def _catalogue_bound(phi: Callable, V0: float) -> float:
    try:
        from .bounds import settling_time_bound
    except ImportError as exc:  # pragma: no cover - depends on the catalogue module being present
        raise ImportError("timebound.bounds.settling_time_bound (the catalogue quadrature) is not available") from exc
    res = settling_time_bound(lambda V: float(phi(V)), V0=V0)
    value = getattr(res, "value", res)
    if getattr(res, "applicable", True) is False:
        raise ValueError(f"settling_time_bound not applicable: {getattr(res, 'reason', '')}")
    return float(value)


def quadrature_settling_time(p: float, T: float, V0: float = math.inf) -> float:
    """``int_0^V0 dV / Phi(V)`` of Lemma 3 by the catalogue's quadrature
    (``timebound.bounds.settling_time_bound``): equals ``T`` for ``V0 = inf`` and
    :func:`comparison_settling_time` otherwise. Cross-check of the normalisation."""
    c = lemma_gain(p, T)
    return _catalogue_bound(lambda V: c * (V ** (1.0 - p / 2.0) + V ** (1.0 + p / 2.0)), V0)


def normalised_lemma_phi(p: float) -> Callable[[float], float]:
    """``Phi1(z) = (pi / p) (z^(1 - p/2) + z^(1 + p/2))``: Lemma 3 written in the form of the
    general criterion (catalogue entry 9, Jiménez-Rodríguez et al. 2020), ``V' <= -Phi1(V) / T``,
    with ``int_0^inf dz / Phi1(z) = 1``. Plain float function (for quadrature)."""
    _check_p_T(p, 1.0)
    p = float(p)
    return lambda z: (math.pi / p) * (z ** (1.0 - p / 2.0) + z ** (1.0 + p / 2.0))


def general_criterion(Phi: Callable[[float], float], T_c: float, *, rtol: float = 1e-6):
    """Catalogue entry 9 (Jiménez-Rodríguez, Muñoz-Vázquez, Sánchez-Torres, Defoort,
    Loukianov, IEEE TAC 65(6) 2020): ``V' <= -Phi(V) / T_c`` with ``Phi(0) = 0``, ``Phi > 0``
    on ``(0, inf)`` and ``int_0^inf dz / Phi(z) = 1`` is predefined-time stable with
    ``T(x0) <= T_c`` for every ``x0``.

    Returns the catalogue's :class:`timebound.bounds.BoundResult` (``value = T_c`` when the
    conditions hold; otherwise ``applicable = False`` with the failed condition, e.g. an
    integral that is not 1 — rescale with :func:`time_scaled` — or diverges). Lemma 3 is
    the case ``Phi = normalised_lemma_phi(p)``."""
    from .bounds import scaled_predefined_bound

    return scaled_predefined_bound(T_c, Phi, rtol=rtol)
