"""Windowed metrics at every tick (SimConfig.windows; issue 15 item 11).

The references are independent of the simulator: the exact sampled-data recursion of a
double integrator under PD (RK4 is exact for ``x'' = u`` with ``u`` held over a step, so the
simulation equals the recursion to rounding), and ``metrics.settling_time`` on the full
every-tick grid. Both backends (XLA and the generated C) are checked against them.
"""

from __future__ import annotations

import numpy as np
import jax.numpy as jnp
import pytest

import timebound as tb
from timebound import metrics
from timebound.plants import IntegratorChain
from timebound.scenarios import ScenarioError, load_scenario, parse_scenario
from timebound.signals import FunctionReference
from timebound.sim import native

KP, KD, H = 400.0, 40.0, 1e-4
PULSE = (0.01045, 0.01065)  # a reference pulse held by exactly two ticks (t = 0.0105, 0.0106 s)
BACKENDS = ["xla", pytest.param("native", marks=pytest.mark.skipif(not native.native_available(), reason="no C compiler"))]


def _pulse(t):
    return jnp.where((t >= PULSE[0]) & (t < PULSE[1]), 1.0, 0.0)


def _pulse_loop():
    return tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(KP, KD, False), reference=FunctionReference(_pulse))


def _recursion(n_ticks: int, x0=(0.0, 0.0)):
    """Exact ZOH recursion of ``x'' = u``, ``u_k = -kp (x_k - r_k) - kd v_k``: (t, e, u) per tick."""
    x, v = x0
    t = np.arange(n_ticks + 1) * H
    r = ((t >= PULSE[0]) & (t < PULSE[1])).astype(float)
    e, u = np.empty(n_ticks + 1), np.empty(n_ticks + 1)
    for k in range(n_ticks + 1):
        e[k] = x - r[k]
        u[k] = -KP * e[k] - KD * v
        x, v = x + H * v + 0.5 * H * H * u[k], v + H * u[k]
    return t, e, u


def _window_reference(t, e, u, ks: range, bands):
    """Peaks and settling (tick after the last tick outside; first tick if never; inf if outside
    at the last tick) over the ticks ``ks``."""
    idx = np.asarray(ks)
    out = []
    for band in bands:
        outside = idx[np.abs(e[idx]) > band]
        if outside.size == 0:
            out.append(t[idx[0]])
        elif outside[-1] == idx[-1]:
            out.append(np.inf)
        else:
            out.append(t[outside[-1] + 1])
    return np.max(np.abs(u[idx])), np.max(np.abs(e[idx])), np.asarray(out)


N = 3000  # 0.3 s
WINDOWS = ((0.0, 0.02), (0.02, np.inf), (0.1, 0.2), (0.2, np.inf), (-np.inf, np.inf))
TICKS = (range(0, 200), range(200, N + 1), range(1000, 2000), range(2000, N + 1), range(0, N + 1))  # by hand: t = k * 1e-4
BANDS = (1e-3, 2e-4)


CFG = tb.SimConfig(t1=N * H, dt=H, save_every=100, bands=BANDS, windows=WINDOWS)


@pytest.fixture(scope="module")
def xla_run():
    return tb.simulate(_pulse_loop(), [0.0, 0.0], CFG, backend="xla")


@pytest.mark.parametrize("backend", BACKENDS)
def test_window_peaks_and_settling_equal_the_exact_recursion_between_saved_points(backend, xla_run):
    res = xla_run if backend == "xla" else tb.simulate(_pulse_loop(), [0.0, 0.0], CFG, backend=backend)
    assert res.attrs["backend"] == backend and res.status == "ok"
    t, e, u = _recursion(N)
    np.testing.assert_allclose(res["u"][:, 0], u[::100], rtol=1e-12, atol=1e-12)  # the recursion is the run
    for w, (window, ks) in enumerate(zip(WINDOWS, TICKS)):
        u_ref, e_ref, s_ref = _window_reference(t, e, u, ks, BANDS)
        got = res.in_window(*window)
        np.testing.assert_allclose(got["u_peak"], [u_ref], rtol=1e-12, err_msg=str(window))
        np.testing.assert_allclose(got["e_peak"], [e_ref], rtol=1e-12, err_msg=str(window))
        np.testing.assert_allclose(got["settling"][:, 0], s_ref, rtol=0, atol=1e-12, err_msg=str(window))
    # the two pulse ticks: u = kp exactly (x = v = 0 there), which the 10 ms saved grid never sees
    pre = res.in_window(0.0, 0.02)
    assert pre["u_peak"][0] == KP and pre["e_peak"][0] == 1.0 and res.u_peak[0] == KP
    assert np.max(np.abs(res["u"][res.time < 0.02])) == 0.0
    # the three kinds of windowed settling: settled inside, still outside at the end (inf),
    # never outside (the window's first tick); |e| peaks at 1.47e-3 near t = 0.06 s
    mid, late = res.in_window(0.1, 0.2)["settling"][:, 0], res.in_window(0.2, np.inf)["settling"][:, 0]
    assert 0.1 < mid[0] < 0.2 and mid[1] == np.inf
    assert late[0] == pytest.approx(0.2, abs=1e-15) and 0.2 < late[1] < 0.3


def test_backends_agree_and_a_batch_equals_single_runs():
    cfg = tb.SimConfig(t1=0.2, dt=H, save_every=50, bands=BANDS, windows=WINDOWS[:4])
    x0s = np.array([[0.0, 0.0], [0.01, 0.0], [-0.002, 0.3]])
    batch = tb.simulate_batch(_pulse_loop(), x0s, cfg, backend="xla")
    for i, x0 in enumerate(x0s):
        single = tb.simulate(_pulse_loop(), x0, cfg, backend="xla")
        for k in ("u_peak", "e_peak", "settling"):
            np.testing.assert_array_equal(batch[i].windowed[k], single.windowed[k])
    np.testing.assert_array_equal(batch.in_window(0.0, 0.02)["u_peak"][:, 0], [b.in_window(0.0, 0.02)["u_peak"][0] for b in batch_iter(batch)])
    if native.native_available():
        nb = tb.simulate_batch(_pulse_loop(), x0s, cfg, backend="native")
        for k in ("u_peak", "e_peak", "settling"):
            np.testing.assert_allclose(nb.windowed[k], batch.windowed[k], rtol=1e-12, atol=1e-15)


def batch_iter(batch):
    return [batch[i] for i in range(len(batch))]


def test_window_settling_equals_settling_time_on_the_every_tick_grid():
    """PD from x0 = 1 (no pulse: the reference stays 0 after 0.0107 s): windowed settling
    against ``metrics.settling_time(..., interpolate=False)`` on the saved every-tick run."""
    loop = tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(25.0, 6.0, False), reference=tb.signals.Constant([0.0]))
    windows = ((0.0, 0.5), (0.5, 1.0), (0.25, np.inf))
    dec = tb.simulate(loop, [1.0, 0.0], tb.SimConfig(t1=2.0, dt=1e-3, save_every=100, bands=(0.05, 0.01), windows=windows), backend="xla")
    full = tb.simulate(loop, [1.0, 0.0], tb.SimConfig(t1=2.0, dt=1e-3, bands=(0.05, 0.01)), backend="xla")
    for a, b in windows:
        m = (full.time >= a - 1e-12) & (full.time < b - 1e-12)
        t, e, u = full.time[m], full["e"][m, 0], full["u"][m, 0]
        got = dec.in_window(a, b)
        assert got["u_peak"][0] == np.max(np.abs(u)) and got["e_peak"][0] == np.max(np.abs(e))
        for j, band in enumerate((0.05, 0.01)):
            ref = metrics.settling_time(t, e, band, interpolate=False)
            assert got["settling"][j, 0] == pytest.approx(ref, abs=1e-12), (a, b, band)


def test_a_failed_run_has_nan_for_unfinished_windows_and_its_settling():
    """PD with kp = -400 grows like cosh(20 t) and is `diverged` near t = 0.3 s (|x| > 200)."""
    loop = tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(-400.0, 0.0, False), reference=tb.signals.Constant([0.0]))
    cfg = tb.SimConfig(t1=1.0, dt=1e-3, save_every=10, bands=(0.1,), windows=((0.0, 0.1), (0.1, 0.5), (0.6, 1.0)))
    res = tb.simulate(loop, [1.0, 0.0], cfg, backend="xla")
    assert res.status == "diverged" and 0.2 < res.t_fail < 0.4
    early = res.in_window(0.0, 0.1)
    # complete before the failure: max |e| = cosh(20 t) at the last tick t = 0.099 (ZOH: within 1 %)
    assert early["e_peak"][0] == pytest.approx(np.cosh(20 * 0.099), rel=1e-2)
    assert early["u_peak"][0] == pytest.approx(400 * early["e_peak"][0], rel=1e-12)
    assert np.isnan(early["settling"]).all()  # a failed run is never settled
    for window in ((0.1, 0.5), (0.6, 1.0)):  # the failure falls in / before them
        got = res.in_window(*window)
        assert np.isnan(got["u_peak"]).all() and np.isnan(got["e_peak"]).all() and np.isnan(got["settling"]).all()


def test_window_errors_name_the_field_the_value_and_the_rule():
    base = dict(t1=1.0, dt=1e-3)
    for windows, rule in [
        (((0.0, float("nan")),), r"windows\[0\].*not NaN"),
        (((0.5, 0.5),), r"windows\[0\].*t_start < t_end"),
        (((0.0, 0.2), (0.3,)), r"windows\[1\].*pair"),
        (((True, 0.5),), r"windows\[0\].*real number"),
        ((0.5,), r"windows.*pair"),
    ]:
        with pytest.raises(ValueError, match=rule):
            tb.SimConfig(**base, windows=windows)
    assert tb.SimConfig(**base, windows=[[0, 0.5]]).windows == ((0.0, 0.5),)  # lists and ints are fine
    res = tb.simulate(_pulse_loop(), [0.0, 0.0], tb.SimConfig(t1=0.01, dt=H, windows=((0.0, 0.005), (0.1, 0.2))), backend="xla")
    with pytest.raises(KeyError, match=r"no window \(0.0, 0.006\).*\(0.0, 0.005\)"):
        res.in_window(0.0, 0.006)
    assert res.in_window(0.0, 0.005)["e_peak"][0] == 0.0
    assert all(np.isnan(v).all() for v in res.in_window(0.1, 0.2).values())  # past t1: holds no tick, NaN


def test_scenario_files_take_windows_and_report_a_bad_one(tmp_path):
    data = load_scenario("verify/double_integrator_pd").model_dump()
    data["simulation"]["windows"] = [[0.0, 0.5], [0.5, float("inf")]]
    assert parse_scenario(data).build()[2].windows == ((0.0, 0.5), (0.5, np.inf))
    data["simulation"]["windows"] = [[0.5, 0.1]]
    with pytest.raises(ScenarioError, match=r"simulation\.windows\[0\].*t_start < t_end"):
        parse_scenario(data).build()
    data["simulation"]["windows"] = [[0.0, "1"]]
    with pytest.raises(ScenarioError, match=r"simulation\.windows\.0\.1"):
        parse_scenario(data)


def test_windowed_metrics_survive_netcdf(tmp_path, xla_run):
    res = xla_run
    back = tb.Result.load(res.save(tmp_path / "w.nc"))
    for k in ("u_peak", "e_peak", "settling"):
        np.testing.assert_array_equal(back.windowed[k], res.windowed[k])
    assert back.in_window(0.02, np.inf)["settling"].shape == (2, 1)



def test_batch_netcdf_keeps_the_windowed_metrics(tmp_path):
    cfg = tb.SimConfig(t1=0.05, dt=H, save_every=10, bands=BANDS, windows=WINDOWS[:2])
    batch = tb.simulate_batch(_pulse_loop(), np.array([[0.0, 0.0], [0.01, 0.0]]), cfg, backend="xla")
    back = tb.BatchResult.load(batch.save(tmp_path / "b.nc"))
    for k in ("u_peak", "e_peak", "settling"):
        np.testing.assert_array_equal(back.windowed[k], batch.windowed[k])
    assert back.in_window(0.0, 0.02)["u_peak"][0, 0] == KP
