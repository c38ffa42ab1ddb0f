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
