"""What a campaign of ``N`` runs with ``k`` violations says about the probability of a
violation, and over which distribution.

* ``k = 0``: with ``N`` i.i.d. runs and no violation, ``P(violation) <= ln(1/delta) / N`` at
  confidence ``1 - delta``. This is the exact one-sided bound ``1 - delta^(1/N)`` (the
  Clopper--Pearson upper limit for ``k = 0``) relaxed by ``1 - e^(-x) <= x``; the "rule of
  three" is ``delta = 0.05``.
* ``k > 0``: the exact two-sided Clopper--Pearson interval at level ``1 - delta``:
  ``[Beta(delta/2; k, N-k+1), Beta(1-delta/2; k+1, N-k)]`` (quantiles of the Beta
  distribution; Clopper and Pearson, Biometrika 26 (1934) 404--413).

The probability is over the distribution the runs were drawn from: verify's sampling
distribution of the campaign (initial states, disturbances, gains as its spec draws them).
A falsifier's optimised candidates are not i.i.d. draws from anything, so only its uniform
baseline evaluations carry such a statement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["zero_violation_bound", "clopper_pearson", "ViolationStatement", "violation_statement", "sampling_distribution"]


def _check(n: int, k: int, delta: float) -> None:
    if not (isinstance(n, int | float) and n == int(n) and n >= 1):
        raise ValueError(f"n = {n!r}: the number of runs must be an integer >= 1")
    if not (k == int(k) and 0 <= k <= n):
        raise ValueError(f"k = {k!r}: the number of violations must be an integer in [0, n = {n}]")
    if not (0.0 < delta < 1.0):
        raise ValueError(f"delta = {delta!r}: must be in (0, 1) (confidence 1 - delta)")


def zero_violation_bound(n: int, delta: float = 0.01) -> float:
    """``ln(1/delta) / n``: the bound on ``P(violation)`` after ``n`` i.i.d. runs without a
    violation, at confidence ``1 - delta``."""
    _check(n, 0, delta)
    return math.log(1.0 / delta) / n


def clopper_pearson(k: int, n: int, delta: float = 0.01) -> tuple[float, float]:
    """The exact two-sided Clopper--Pearson interval for ``P(violation)`` at confidence
    ``1 - delta`` from ``k`` violations in ``n`` i.i.d. runs."""
    from scipy.stats import beta

    _check(n, k, delta)
    lo = 0.0 if k == 0 else float(beta.ppf(delta / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - delta / 2, k + 1, n - k))
    return lo, hi


@dataclass(frozen=True)
class ViolationStatement:
    n: int
    k: int
    delta: float
    low: float
    high: float
    distribution: str

    def text(self) -> str:
        conf = f"{100 * (1 - self.delta):g} %"
        if self.k == 0:
            return (
                f"Statistical statement: {self.n} i.i.d. runs, 0 violations, so P(violation) <= ln(1/delta)/N = "
                f"{self.high:.3g} at confidence {conf} (delta = {self.delta:g}). It holds for a run drawn from {self.distribution}, "
                f"and for no other distribution (it says nothing about inputs that distribution rarely draws)."
            )
        return (
            f"Statistical statement: {self.n} i.i.d. runs, {self.k} violations, so P(violation) is in "
            f"[{self.low:.3g}, {self.high:.3g}] (exact Clopper-Pearson interval, confidence {conf}, delta = {self.delta:g}). "
            f"It holds for a run drawn from {self.distribution}."
        )


def violation_statement(n: int, k: int, distribution: str, delta: float = 0.01) -> ViolationStatement:
    """The statement for ``k`` violations in ``n`` i.i.d. runs drawn from ``distribution``
    (a description, written into the report)."""
    _check(n, k, delta)
    if k == 0:
        return ViolationStatement(int(n), 0, delta, 0.0, zero_violation_bound(int(n), delta), distribution)
    lo, hi = clopper_pearson(int(k), int(n), delta)
    return ViolationStatement(int(n), int(k), delta, lo, hi, distribution)


def sampling_distribution(spec) -> str:
    """How verify draws the runs of campaign ``spec`` (:class:`~timebound.verify.VerifySpec`),
    as the distribution a statistical statement is about."""
    ini = spec.initial
    if ini.kind == "box":
        x = f"x0 uniform in the box center +/- {ini.half_width} on components {ini.components}"
    elif ini.kind == "ball":
        x = f"x0 uniform in the ball of radius {ini.radius:g} on components {ini.components}"
    elif ini.kind == "log_radii":
        x = (
            f"x0 at one of {ini.n_radii} log-spaced radii {ini.radius_min:g}..{ini.radius_max:g}"
            f"{' x the nominal error' if ini.relative else ''} (run k takes radius k mod {ini.n_radii}; for 0 violations the bound "
            f"holds for the equal mixture over the radii when N is a multiple of {ini.n_radii}, by concavity of log(1-p)), "
            f"direction uniform on the sphere"
        )
    else:
        x = "x0 the scenario's nominal initial state"
    d = spec.disturbance
    if d.kind == "multisine":
        w = (
            f"bounded multisines ({d.n_tones} tones, log-uniform frequencies in [{d.omega_min:g}, {d.omega_max:g}] rad/s, "
            f"uniform phases and weights, |w| <= {d.amplitude}, |w'| <= {d.rate})"
        )
    elif d.kind == "constant":
        w = f"a constant bias uniform in +/- {d.amplitude}"
    elif d.kind == "none":
        w = "no disturbance"
    else:
        w = "the scenario's own disturbance"
    g = ", ".join(f"{s.path} x {'log-' if s.log else ''}uniform[{s.low:g}, {s.high:g}]" for s in spec.gains) or "nominal gains"
    return f"verify's sampling distribution of campaign '{spec.name}' ({x}; {w}; {g})"
