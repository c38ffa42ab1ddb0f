import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from timebound.actuators import ActuatorFault, Chain, DeadZone, Saturation
from timebound.signals import (
    BandLimitedNoise,
    Quintic,
    Sinusoid,
    SinusoidalDisturbance,
    Step,
    SumDisturbance,
    Windowed,
    Zero,
)


def test_sinusoid_derivatives_by_autodiff():
    r = Sinusoid([0.14, 0.14], omega=0.5, phase=[0.0, np.pi / 2])
    t = 1.3
    d = r.derivatives(t, 3)
    w = 0.5
    np.testing.assert_allclose(d[0], [0.14 * np.sin(w * t), 0.14 * np.cos(w * t)], rtol=1e-14)
    np.testing.assert_allclose(d[1], [0.07 * np.cos(w * t), -0.07 * np.sin(w * t)], rtol=1e-14)
    np.testing.assert_allclose(d[2], [-0.035 * np.sin(w * t), -0.035 * np.cos(w * t)], rtol=1e-14)
    np.testing.assert_allclose(d[3], [-0.0175 * np.cos(w * t), 0.0175 * np.sin(w * t)], rtol=1e-14)


def test_step_with_delays():
    r = Step([1.0, 1.0], delay=[0.0, 0.2])
    np.testing.assert_array_equal(r(0.0), [1.0, 0.0])
    np.testing.assert_array_equal(r(0.2), [1.0, 1.0])
    np.testing.assert_array_equal(r.derivatives(0.5, 2)[1:], np.zeros((2, 2)))


def test_quintic_boundary_conditions():
    r = Quintic([0.0, 1.0], [2.0, -1.0], duration=2.0, t0=1.0)
    for t, pos in ((1.0, [0.0, 1.0]), (3.0, [2.0, -1.0]), (2.0, [1.0, 0.0])):
        np.testing.assert_allclose(r(t), pos, atol=1e-14)
    for t in (1.0, 3.0):
        np.testing.assert_allclose(r.derivatives(t, 2)[1:], 0.0, atol=1e-12)
    # peak velocity of the quintic blend: 15/8 * distance / duration at the midpoint
    np.testing.assert_allclose(r.derivatives(2.0, 1)[1], [15 / 8 * 2 / 2, -15 / 8 * 2 / 2], rtol=1e-12)
    with pytest.raises(ValueError, match="duration"):
        Quintic([0.0], [1.0], duration=0.0)


def test_windowed_burst():
    d = Windowed(SinusoidalDisturbance([10.0, 10.0], omega=100.0), 3.5, 5.0)
    x = jnp.zeros(4)
    np.testing.assert_array_equal(d(3.4, x), [0.0, 0.0])
    np.testing.assert_allclose(d(4.0, x), 10 * np.sin(400.0) * np.ones(2), rtol=1e-14)
    np.testing.assert_array_equal(d(5.1, x), [0.0, 0.0])
    total = SumDisturbance((d, SinusoidalDisturbance([0.0, 0.0], offset=[1.0, 2.0])))
    np.testing.assert_allclose(total(1.0, x), [1.0, 2.0])


def test_band_limited_noise_statistics_and_determinism():
    key = jax.random.PRNGKey(7)
    n1 = BandLimitedNoise(key, std=[0.5, 2.0], bandwidth=50.0, n=2, n_tones=256)
    n2 = BandLimitedNoise(key, std=[0.5, 2.0], bandwidth=50.0, n=2, n_tones=256)
    ts = jnp.linspace(0.0, 200.0, 40001)
    s1 = jax.vmap(lambda t: n1(t, None))(ts)
    s2 = jax.vmap(lambda t: n2(t, None))(ts)
    np.testing.assert_array_equal(s1, s2)
    std = np.asarray(s1).std(axis=0)
    np.testing.assert_allclose(std, [0.5, 2.0], rtol=0.15)
    other = BandLimitedNoise(jax.random.PRNGKey(8), std=0.5, bandwidth=50.0)
    assert not np.allclose(jax.vmap(lambda t: other(t, None))(ts[:100])[:, 0], s1[:100, 0])


def test_actuators():
    dz = DeadZone(1.0, b_right=6.0, b_left=-5.0)
    np.testing.assert_allclose(dz(0.0, jnp.array([10.0, 3.0, -2.0, -9.0])), [4.0, 0.0, 0.0, -4.0])
    sat = Saturation(2.0)
    np.testing.assert_allclose(sat(0.0, jnp.array([-3.0, 1.0, 5.0])), [-2.0, 1.0, 2.0])
    fault = ActuatorFault([0.7, 1.0], bias=[0.5, 0.0], t_fault=2.0)
    u = jnp.array([1.0, 1.0])
    np.testing.assert_allclose(fault(1.0, u), [1.0, 1.0])
    np.testing.assert_allclose(fault(2.0, u), [1.2, 1.0])
    np.testing.assert_allclose(Chain((fault, sat))(3.0, jnp.array([4.0, 4.0])), [2.0, 2.0])
    with pytest.raises(ValueError, match="effectiveness"):
        ActuatorFault(1.5)
    with pytest.raises(ValueError, match="b_left"):
        DeadZone(1.0, b_right=-1.0, b_left=1.0)
    with pytest.raises(ValueError, match="limit"):
        Saturation(-1.0)


# ------------------------------------------------------------------ closed-form bounds of disturbances (issue 25)


def _sampled_sup(w, t1: float = 20.0, n: int = 200_001, x=None):
    """``max_t |w_i(t)|`` and ``max_t |w_i'(t)|`` on a dense grid (the derivative by forward-mode
    autodiff, independent of the closed forms)."""
    import jax

    from timebound.signals import AbstractDisturbance

    assert isinstance(w, AbstractDisturbance)
    x = jnp.zeros(4) if x is None else x
    ts = jnp.linspace(0.0, t1, n)
    vals = jax.vmap(lambda t: w(t, x))(ts)
    rates = jax.vmap(lambda t: jax.jacfwd(lambda s: w(s, x))(t))(ts)
    return np.max(np.abs(np.asarray(vals)), axis=0), np.max(np.abs(np.asarray(rates)), axis=0)


def test_sinusoid_bounds_are_reached_and_not_exceeded():
    from timebound.signals import SinusoidalDisturbance

    w = SinusoidalDisturbance([0.1, 2.0], [3.0, 0.5], [0.2, 1.0], [0.0, -0.5])
    amp, rate = _sampled_sup(w)
    np.testing.assert_allclose(w.amplitude_bound(), [0.1, 2.5], rtol=0, atol=0)
    np.testing.assert_allclose(w.rate_bound(), [0.3, 1.0], rtol=1e-15, atol=0)
    np.testing.assert_allclose(amp, w.amplitude_bound(), rtol=1e-6)  # the grid reaches the peaks
    np.testing.assert_allclose(rate, w.rate_bound(), rtol=1e-6)
    bias = SinusoidalDisturbance(1.0, 0.0, math.pi / 6, 0.2)  # omega = 0: the constant 0.2 + sin(pi/6)
    assert bias.amplitude_bound() == pytest.approx([0.7], rel=1e-15) and bias.rate_bound()[0] == 0.0


def test_sum_scaled_and_windowed_bounds():
    from timebound.signals import ScaledDisturbance, SinusoidalDisturbance, SumDisturbance, Windowed

    a = SinusoidalDisturbance([0.3], [2.0], [0.0], [0.0])
    b = SinusoidalDisturbance([0.4], [2.0], [0.0], [0.1])  # in phase with a: the sum reaches 0.3 + 0.4 + 0.1
    s = SumDisturbance((a, b))
    amp, rate = _sampled_sup(s)
    assert s.amplitude_bound() == pytest.approx([0.8]) and amp == pytest.approx([0.8], rel=1e-6)
    assert s.rate_bound() == pytest.approx([1.4]) and rate == pytest.approx([1.4], rel=1e-6)
    g = ScaledDisturbance(a, jnp.asarray([-2.0]))
    assert g.amplitude_bound() == pytest.approx([0.6]) and g.rate_bound() == pytest.approx([1.2])
    win = Windowed(a, 3.5, 5.0)
    assert win.amplitude_bound() == pytest.approx([0.3])
    assert win.rate_bound() is None  # switched on with a jump
    assert Windowed(Zero(2), 1.0, 2.0).rate_bound().tolist() == [0.0, 0.0]
    assert Zero(3).amplitude_bound().tolist() == [0.0, 0.0, 0.0]


def test_noise_bounds_cover_every_value_drawn():
    import jax

    from timebound.signals import BandLimitedNoise, HeldGaussianNoise

    n = BandLimitedNoise(jax.random.PRNGKey(0), [0.5, 1.0], 20.0, n=2, n_tones=16)
    amp, rate = _sampled_sup(n, t1=50.0)
    assert np.all(amp <= n.amplitude_bound()) and np.all(rate <= n.rate_bound())
    # sum of |a_k| with a_k = std sqrt(2 / 16): the triangle inequality's value
    np.testing.assert_allclose(n.amplitude_bound(), np.array([0.5, 1.0]) * 16 * math.sqrt(2 / 16), rtol=1e-14)
    h = HeldGaussianNoise(jax.random.PRNGKey(1), [0.2], hold=0.01, t_max=2.0)
    held, _ = _sampled_sup(h, t1=2.0, n=20_001)
    assert h.amplitude_bound() == pytest.approx(held, rel=0, abs=0)  # the grid visits every interval
    assert h.rate_bound() is None


def test_state_dependent_disturbances_have_no_closed_form_bound():
    from timebound.disturbances import ViscousLoad
    from timebound.signals import FunctionDisturbance, SumDisturbance, SinusoidalDisturbance

    assert ViscousLoad([0.5]).amplitude_bound() is None and ViscousLoad([0.5]).rate_bound() is None
    assert FunctionDisturbance(lambda t, x: t).amplitude_bound() is None
    assert SumDisturbance((SinusoidalDisturbance(1.0), ViscousLoad([0.5]))).amplitude_bound() is None


def test_held_noise_refuses_a_table_beyond_the_size_limit():
    import jax

    from timebound.signals import HELD_NOISE_MAX_VALUES, HeldGaussianNoise

    with pytest.raises(ValueError, match=r"HeldGaussianNoise.hold=1e-09: t_max / hold = 1e\+18 intervals .* at most 1e\+07"):
        HeldGaussianNoise(jax.random.PRNGKey(0), [0.1], hold=1e-9, t_max=1e9)
    HeldGaussianNoise(jax.random.PRNGKey(0), [0.1], hold=1.0, t_max=HELD_NOISE_MAX_VALUES - 1.0)  # at the limit: accepted
