"""The predefined-time lemma (ptsmc2025, Lemma 3 / (7); docs/papers/ptsmc2025.md §1), checked against
independent quadrature (scipy), the catalogue routine, the spec's printed values and an
independent ODE integration."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.optimize

from timebound import predefined as pt


def _quad_inverse_phi(phi, V0=math.inf):
    # independent oracle: int_0^V0 dV / phi(V) with V = W^(2/p)-free substitution V = exp(s)
    f = lambda s: math.exp(s) / phi(math.exp(s))  # noqa: E731
    hi = math.log(V0) if math.isfinite(V0) else 200.0
    val, _ = scipy.integrate.quad(f, -200.0, hi, limit=400, epsabs=1e-13, epsrel=1e-12)
    return val


@pytest.mark.parametrize("p, T", [(0.5, 0.5), (0.5, 1.0), (0.2, 2.0), (0.9, 0.3)])
def test_normalisation_equals_T(p, T):
    # docs/papers/ptsmc2025.md §1 review: quadrature gives exactly T for these four pairs
    phi = lambda V: float(pt.lemma_phi(V, p, T))  # noqa: E731
    assert _quad_inverse_phi(phi) == pytest.approx(T, rel=1e-7)


@pytest.mark.parametrize("p, T", [(0.5, 1.0), (0.3, 2.0)])
def test_catalogue_quadrature_cross_check(p, T):
    assert pt.quadrature_settling_time(p, T) == pytest.approx(T, rel=1e-8)
    for V0 in (1e-4, 1.0, 1e4):
        assert pt.quadrature_settling_time(p, T, V0) == pytest.approx(float(pt.comparison_settling_time(V0, p, T)), rel=1e-7)


def test_comparison_times_printed_in_spec():
    # docs/papers/ptsmc2025.md §1: p = 0.5, T = 1, x0 = 0.1, 1, 10, 1e4 (V = x^2): 0.195, 0.500, 0.805, 0.994 s
    x0 = np.array([0.1, 1.0, 10.0, 1e4])
    t = np.asarray(pt.comparison_settling_time(x0**2, 0.5, 1.0))
    np.testing.assert_allclose(t, [0.195, 0.500, 0.805, 0.994], atol=6e-4)
    assert float(pt.comparison_settling_time(math.inf, 0.5, 1.0)) == pytest.approx(1.0)
    assert np.all(t < 1.0)


def test_scalar_field_reaches_zero_at_closed_form_time():
    # independent integration (scipy LSODA) of x' = -(pi/(2pT))(sig^(1-p) x + sig^(1+p) x)
    p, T, x0, x_end = 0.5, 0.8, 30.0, 1e-6
    ev = lambda t, x: abs(x[0]) - x_end  # noqa: E731
    ev.terminal = True
    sol = scipy.integrate.solve_ivp(lambda t, x: [float(pt.scalar_predefined_field(x[0], p, T))], (0, 2 * T), [x0],
                                    events=ev, rtol=1e-11, atol=1e-14, method="LSODA")
    t_hit = sol.t_events[0][0]
    # comparison equation from V0 = x0^2 down to V = x_end^2
    expect = float(pt.comparison_settling_time(x0**2, p, T) - pt.comparison_settling_time(x_end**2, p, T))
    assert t_hit == pytest.approx(expect, rel=1e-6)
    assert t_hit < T


def test_practical_neighbourhood_set_and_time():
    p, T, delta, theta = 0.5, 0.5, 4.5e-4, 0.5
    pn = pt.practical_neighbourhood(delta, p, T, theta)
    c = math.pi / (p * T)
    # worked bound of docs/papers/ptsmc2025.md §5: V* = 2.97e-6
    assert pn.V_star == pytest.approx(2.97e-6, rel=5e-3)
    assert pn.reach_time == pytest.approx(T / (1 - theta))
    # on the boundary the decrease beats delta (invariance): theta c (V^(1-p/2) + V^(1+p/2)) >= delta
    assert theta * c * (pn.V_star ** (1 - p / 2) + pn.V_star ** (1 + p / 2)) >= delta * (1 - 1e-12)
    # the set contains the exact root of theta c (...) = delta
    root = scipy.optimize.brentq(lambda V: theta * c * (V ** (1 - p / 2) + V ** (1 + p / 2)) - delta, 0, 1)
    assert pn.V_star >= root
    # V' = -Phi(V) + delta from a huge V0 enters {V <= V*} by T/(1-theta) and stays
    rhs = lambda t, V: [-c * (max(V[0], 0) ** (1 - p / 2) + max(V[0], 0) ** (1 + p / 2)) + delta]  # noqa: E731
    sol = scipy.integrate.solve_ivp(rhs, (0, 3 * T), [1e8], rtol=1e-10, atol=1e-16, method="LSODA", dense_output=True)
    tt = np.linspace(pn.reach_time, 3 * T, 2000)
    assert np.all(sol.sol(tt)[0] <= pn.V_star * (1 + 1e-6))


def test_time_scaling_general_criterion():
    # entry 6/9: Phi = V^(1/2) + V^(3/2) has int_0^inf dV/Phi = pi; scaled to T_c = 0.7
    phi = lambda V: V**0.5 + V**1.5  # noqa: E731
    scaled = pt.time_scaled(phi, 0.7, T_f=math.pi)
    assert _quad_inverse_phi(scaled) == pytest.approx(0.7, rel=1e-8)
    auto = pt.time_scaled(phi, 0.7)  # T_f by the catalogue quadrature
    assert _quad_inverse_phi(auto) == pytest.approx(0.7, rel=1e-7)


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: pt.lemma_gain(1.0, 1.0), "p=1.0"),
        (lambda: pt.lemma_gain(0.5, 0.0), "T=0.0"),
        (lambda: pt.practical_neighbourhood(-1.0, 0.5, 1.0), "delta=-1.0"),
        (lambda: pt.practical_neighbourhood(0.1, 0.5, 1.0, theta=1.0), "theta=1.0"),
        (lambda: pt.comparison_settling_time(-1.0, 0.5, 1.0), "V0="),
        (lambda: pt.time_scaled(lambda V: V, -1.0, 1.0), "T_c=-1.0"),
    ],
)
def test_bad_input_names_field(call, field):
    with pytest.raises(ValueError, match=field.replace("(", r"\(")):
        call()


# ------------------------------------------------------------- general criterion (catalogue entry 9)
def test_lemma_is_an_instance_of_the_general_criterion():
    # Lemma 3 as V' <= -Phi1(V)/T with int_0^inf dz/Phi1 = 1 (independent quadrature), and
    # Phi1(V)/T equals the lemma's right-hand side
    for p in (0.2, 0.5, 0.9):
        phi1 = pt.normalised_lemma_phi(p)
        assert _quad_inverse_phi(phi1) == pytest.approx(1.0, rel=1e-8)
        for V in (1e-6, 0.3, 7.0, 1e5):
            assert phi1(V) / 0.8 == pytest.approx(float(pt.lemma_phi(V, p, 0.8)), rel=1e-12)
    res = pt.general_criterion(pt.normalised_lemma_phi(0.5), 0.7)
    assert res.applicable and res.value == 0.7 and res.entry == 9


def test_general_criterion_covers_the_exp_form_and_rejects_the_rest():
    # entry 7 normalised: Phi1(z) = exp(z^p) z^(1-p) / p has int_0^inf dz/Phi1 = int p z^(p-1) e^(-z^p) dz = 1
    p = 0.6
    exp_form = lambda z: math.exp(z**p) * z ** (1 - p) / p  # noqa: E731  (OverflowError for huge z counts as 1/Phi = 0)
    assert pt.general_criterion(exp_form, 1.3).value == 1.3
    # not normalised: int dz/(z^(1/2) + z^(3/2)) = pi -> not applicable, with the integral reported
    res = pt.general_criterion(lambda z: z**0.5 + z**1.5, 1.0)
    assert not res.applicable and "3.14159" in res.reason
    # exponential (Phi = z): not finite-time, integral diverges
    assert not pt.general_criterion(lambda z: z, 1.0).applicable
    # time_scaled makes it applicable with the least bound T_c
    scaled = pt.time_scaled(lambda z: z**0.5 + z**1.5, 1.0, T_f=math.pi)
    assert pt.general_criterion(scaled, 1.0).applicable
