import numpy as np
import pytest

from timebound import metrics

T = np.linspace(0.0, 10.0, 100_001)


def test_settling_time_exponential_last_exit():
    e = np.exp(-T)
    # e^{-t} leaves the 2 % band for the last time at ln 50
    assert metrics.settling_time(T, e, 0.02) == pytest.approx(np.log(50.0), abs=1e-8)
    assert metrics.settling_time(T, e, 0.02, relative_to=1.0) == pytest.approx(np.log(50.0), abs=1e-8)
    assert metrics.settling_time(T, 2 * e, 0.02, relative_to=2.0) == pytest.approx(np.log(50.0), abs=1e-8)
    # without interpolation: the first sample inside after the last exit
    assert metrics.settling_time(T, e, 0.02, interpolate=False) == pytest.approx(np.log(50.0), abs=1e-4)


def test_settling_time_is_last_exit_not_first_entry():
    e = np.exp(-0.3 * T) * np.cos(3 * T)  # enters and leaves the band repeatedly
    ts = metrics.settling_time(T, e, 0.05)
    first_entry = T[np.argmax(np.abs(e) <= 0.05)]
    assert ts > first_entry
    assert np.all(np.abs(e[T > ts + 1e-4]) <= 0.05)
    assert np.abs(e[T < ts]).max() > 0.05


def test_settling_time_edge_cases_and_components():
    assert metrics.settling_time(T, np.zeros_like(T), 0.1) == 0.0
    assert metrics.settling_time(T, np.ones_like(T), 0.1) == np.inf
    E = np.stack([np.exp(-T), np.exp(-2 * T)], axis=1)
    np.testing.assert_allclose(metrics.settling_time(T, E, 0.02), [np.log(50), np.log(50) / 2], atol=1e-8)


def test_integral_metrics_closed_forms():
    e = np.exp(-T)
    assert metrics.iae(T, e) == pytest.approx(1 - np.exp(-10), rel=1e-8)
    assert metrics.ise(T, e) == pytest.approx((1 - np.exp(-20)) / 2, rel=1e-8)
    # ∫ t e^{-t} dt on [0, 10] = 1 - 11 e^{-10}
    assert metrics.itae(T, e) == pytest.approx(1 - 11 * np.exp(-10), rel=1e-8)
    s = np.sin(T)
    # mean |sin| over whole periods is 2/pi; RMS is 1/sqrt(2)
    t2 = np.linspace(0, 20 * np.pi, 400_001)
    assert metrics.mean_abs(t2, np.sin(t2)) == pytest.approx(2 / np.pi, rel=1e-7)
    assert metrics.rms(t2, np.sin(t2)) == pytest.approx(1 / np.sqrt(2), rel=1e-7)
    assert metrics.control_energy(T, s, 0, 2 * np.pi) == pytest.approx(np.pi, rel=1e-6)
    assert metrics.max_abs(T, s) == pytest.approx(1.0, abs=1e-8)
    assert metrics.iae(T, e, t_start=5.0) == pytest.approx(np.exp(-5) - np.exp(-10), rel=1e-6)


def test_chattering_index_total_variation():
    t = np.linspace(0, 2 * np.pi, 200_001)
    # total variation of sin over one period is 4
    assert metrics.chattering_index(t, np.sin(t)) == pytest.approx(4 / (2 * np.pi), rel=1e-8)
    square = np.sign(np.sin(2 * np.pi * 5 * np.linspace(0, 1, 10_001) + 1e-9))
    assert metrics.chattering_index(np.linspace(0, 1, 10_001), square) == pytest.approx(2 * 9 + 1 * 2, abs=2.01)


def test_estimation_error():
    d = np.sin(T)
    est = d + 0.1 * np.exp(-T)
    out = metrics.estimation_error(T, est, d, t_start=5.0)
    assert out["max"] == pytest.approx(0.1 * np.exp(-5), rel=1e-6)
    assert out["final"] == pytest.approx(0.1 * np.exp(-10), rel=1e-6)
