"""PTNDO (ptsmc2025, eqs. (16)–(22); docs/papers/ptsmc2025.md §3): the estimate against an independent
formula, the predefined observer time T_o against independent (scipy) integrations of the
error equation from many and very large sigma(0), the 1/b scaling of A4, and the lumped
disturbance of eq. (4) against its closed form in a closed-loop run."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate

from timebound.observers.ptndo import PTNDO, lumped_disturbance
from timebound.plants.linear_motor import LinearMotor


def _obs(variant="layer", **kw):
    kw.setdefault("K_o", 30.0)
    return PTNDO(LinearMotor(2.0, 10.0), T_o=0.5, p_o=0.5, eps_o=2e-3, variant=variant, **kw)


def test_estimate_matches_the_formula():
    obs = _obs()
    sig = np.array([-3.0, -1e-4, 0.0, 2e-3, 0.7, 40.0])
    kappa = math.pi / (2 * 0.5 * 0.5)  # pi / (2 p_o T_o)
    expect = kappa * (np.sign(sig) * np.abs(sig) ** 0.5 + np.sign(sig) * np.abs(sig) ** 1.5) + 30.0 * sig / (np.abs(sig) + 2e-3)
    got = [float(obs.estimate(jnp.array([0.0]), jnp.array([0.0, s]))[0]) for s in sig]  # sigma = x2 - xi
    np.testing.assert_allclose(got, expect, rtol=1e-13, atol=1e-15)
    obs_s = _obs("sign")
    got_s = float(obs_s.estimate(jnp.array([0.0]), jnp.array([0.0, -0.2]))[0])
    assert got_s == pytest.approx(-kappa * (0.2**0.5 + 0.2**1.5) - 30.0, rel=1e-13)
    assert obs.kappa_o == pytest.approx(kappa) and _obs(b_min=0.5).kappa_o == pytest.approx(2 * kappa)
    assert obs.required_gain(13.7) == pytest.approx(27.4) and obs_s.required_gain(13.7) == pytest.approx(13.7)


def _error_time(obs, sigma0, D, b=1.0, level=0.0, t_max=2.0):
    """Integrate sigma' = D(t) - b D_hat(sigma) (docs/papers/ptsmc2025.md §3, A4) with scipy; the first time
    |sigma| <= level (0: the first zero crossing), and the trajectory after it."""
    f = jax.jit(lambda s: obs.estimate(jnp.zeros(1), jnp.stack([jnp.zeros(()), s]))[0])
    est = lambda s: float(f(jnp.asarray(s)))  # noqa: E731
    rhs = lambda t, x: [D(t) - b * est(x[0])]  # noqa: E731
    ev = lambda t, x: (abs(x[0]) - level) if level > 0 else x[0]  # noqa: E731
    ev.terminal = True
    sol = scipy.integrate.solve_ivp(rhs, (0, t_max), [sigma0], events=ev, method="LSODA", rtol=1e-9, atol=1e-12, max_step=1e-3)
    return sol.t_events[0][0] if sol.t_events[0].size else math.inf


SIGMA0 = [-1e6, -5.0, 0.1, 20.0, 1e6]


@pytest.mark.parametrize("sigma0", SIGMA0)
def test_sign_variant_reaches_zero_within_T_o_from_any_sigma0(sigma0):
    # ideal variant, K_o >= D_bar: sigma = 0 no later than T_o (eq. (20) = Lemma 3, T = T_o)
    D = lambda t: 8.0 * math.sin(7.0 * t) + 2.0  # noqa: E731  |D| <= 10 <= K_o
    obs = _obs("sign", K_o=10.0)
    t_hit = _error_time(obs, sigma0, D)
    assert t_hit <= 0.5
    # Lemma 3's comparison time (K_o term only helps) bounds it
    assert t_hit <= (2 * 0.5 / math.pi) * math.atan(abs(sigma0) ** 0.5) + 1e-6


@pytest.mark.parametrize("sigma0", SIGMA0)
def test_layer_variant_reaches_the_layer_within_T_o(sigma0):
    # continuous variant, K_o >= 2 D_bar: |sigma| <= eps_o within T_o
    D = lambda t: 8.0 * math.sin(7.0 * t) + 2.0  # noqa: E731
    t_hit = _error_time(_obs("layer", K_o=20.0), sigma0, D, level=2e-3)
    assert t_hit <= 0.5


def test_uncertain_input_gain_scales_the_time_by_one_over_b():
    # docs/papers/ptsmc2025.md §3 review (A4): sigma' = D_a - b D_hat(sigma). With D_a = 0 the time is exactly
    # (time for b = 1) / b (a time rescaling); with |D_a| <= 8 it stays below T_o b_min / b;
    # gains scaled by 1/b_min restore the b = 1 time. (The spec's 0.215 / 0.280 / 0.349 s come
    # from an unstated D_a with |D_a| <= 8; ours, 8 sin 3t, gives 0.217 / 0.291 / 0.381 s.)
    zero = lambda t: 0.0  # noqa: E731
    t1 = _error_time(_obs(K_o=30.0), 1e6, zero, b=1.0, level=2e-3)
    for b in (0.769, 0.615):
        assert _error_time(_obs(K_o=30.0), 1e6, zero, b=b, level=2e-3) == pytest.approx(t1 / b, rel=2e-3)
    D = lambda t: 8.0 * math.sin(3.0 * t)  # noqa: E731
    for b in (1.0, 0.769, 0.615):
        t_b = _error_time(_obs(K_o=30.0), 1e6, D, b=b, level=2e-3)
        assert 0.2 < t_b <= _obs().guaranteed_time(b)
    scaled = _error_time(_obs(K_o=30.0 / 0.615, b_min=0.615), 1e6, zero, b=0.615, level=2e-3)
    assert scaled == pytest.approx(t1, rel=2e-3)
    assert _obs(b_min=0.615).guaranteed_time(0.615) == pytest.approx(0.5)


def test_lumped_disturbance_matches_its_closed_form():
    # Example A case 1 (nominal m, B): D = (-A_f tanh(x'/0.01) + 2 sin(2 pi x/0.06) + 3 sin 2t) / m
    from timebound.papers import ptsmc2025 as P

    run = P.run_cases("ptsmc2025/example_a", cases=["case1"], dt=1e-4, t1=0.3)["case1"]
    r = run.result
    x, v = r["q"][:, 0], r["qd"][:, 0]
    D = (-5.0 * np.tanh(v / 0.01) + 2.0 * np.sin(2 * np.pi * x / 0.06) + 3.0 * np.sin(2 * r.time)) / 2.0
    np.testing.assert_allclose(run.D[:, 0], D, rtol=1e-10, atol=1e-11)
    np.testing.assert_allclose(run.D_tilde[:, 0], D - r["d_hat"][:, 0], rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="PTNDO"):
        lumped_disturbance(type("S", (), {"observer": None})(), r.time, np.zeros((r.time.size, 2)), r["u"])


@pytest.mark.parametrize(
    "kw, field",
    [({"T_o": 0.0}, "T_o"), ({"p_o": 1.0}, "p_o"), ({"b_min": 1.5}, "b_min"), ({"variant": "tanh"}, "variant"),
     ({"K_o": -1.0}, "K_o"), ({"eps_o": 0.0}, "eps_o"), ({"K_o": [1.0, 2.0]}, "K_o")],
)
def test_bad_parameters_name_the_field(kw, field):
    args = dict(T_o=0.5, p_o=0.5, K_o=30.0, eps_o=2e-3)
    args.update(kw)
    variant = args.pop("variant", "layer")
    with pytest.raises(ValueError, match=field):
        PTNDO(LinearMotor(2.0), args.pop("T_o"), variant=variant, **args)
