import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import double_integrator_pd, pd_closed_form

import timebound as tb
from timebound import metrics
from timebound.actuators import ActuatorFault
from timebound.controllers import AbstractController
from timebound.observers import AbstractObserver
from timebound.plants import IntegratorChain
from timebound.sensors import AbstractSensor
from timebound.signals import BandLimitedNoise, Constant

KP, KD = 4.0, 1.0  # underdamped: x'' + x' + 4x = 0
X0 = np.array([1.0, -0.5])


def _err(dt, mode="continuous", Ts=None, t1=2.0):
    res = tb.simulate(double_integrator_pd(KP, KD), X0, tb.SimConfig(t1=t1, dt=dt, Ts=Ts, mode=mode))
    exact = pd_closed_form(KP, KD, *X0, res.time)
    return np.max(np.abs(res["x"] - exact))


def test_pd_double_integrator_matches_closed_form():
    assert _err(1e-3) < 1e-11


def test_rk4_converges_at_order_four():
    e1, e2 = _err(0.04), _err(0.02)
    np.testing.assert_allclose(np.log2(e1 / e2), 4.0, atol=0.25)


def test_euler_converges_at_order_one():
    def err(dt):
        res = tb.simulate(double_integrator_pd(KP, KD), X0, tb.SimConfig(t1=2.0, dt=dt, mode="continuous", solver="euler"))
        return np.max(np.abs(res["x"] - pd_closed_form(KP, KD, *X0, res.time)))

    np.testing.assert_allclose(np.log2(err(0.002) / err(0.001)), 1.0, atol=0.1)


def test_sampled_mode_converges_to_continuous_as_Ts_shrinks():
    dt = 1e-3
    cont = tb.simulate(double_integrator_pd(KP, KD), X0, tb.SimConfig(t1=2.0, dt=dt, mode="continuous"))
    errs = []
    for Ts in (0.04, 0.02, 0.01):
        samp = tb.simulate(double_integrator_pd(KP, KD), X0, tb.SimConfig(t1=2.0, dt=dt, Ts=Ts))
        cont_at = cont["x"][:: round(Ts / dt)]
        errs.append(np.max(np.abs(samp["x"] - cont_at)))
    # zero-order hold: error O(Ts)
    assert errs[0] > errs[1] > errs[2]
    np.testing.assert_allclose(np.log2(errs[0] / errs[1]), 1.0, atol=0.2)
    np.testing.assert_allclose(np.log2(errs[1] / errs[2]), 1.0, atol=0.2)


def test_batch_equals_loop_of_simulate():
    system = double_integrator_pd(KP, KD)
    cfg = tb.SimConfig(t1=1.0, dt=1e-3, save_every=10, bands=(0.05,))
    x0s = np.random.default_rng(0).normal(size=(5, 2))
    batch = tb.simulate_batch(system, x0s, cfg)
    for i in range(5):
        single = tb.simulate(system, x0s[i], cfg)
        np.testing.assert_allclose(batch[i]["x"], single["x"], rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(batch[i].u_peak, single.u_peak, rtol=1e-14)
        np.testing.assert_array_equal(batch[i].settling_online, single.settling_online)


def test_batch_over_gains_and_chunking():
    systems = [double_integrator_pd(kp, 2.0) for kp in (1.0, 4.0, 9.0)]
    stacked = tb.stack_systems(systems)
    cfg = tb.SimConfig(t1=1.0, dt=1e-3, save_every=100, mode="continuous")
    x0s = np.tile(X0, (3, 1))
    batch = tb.simulate_batch(stacked, x0s, cfg, vary_system=True)
    chunked = tb.simulate_batch(stacked, x0s, cfg, vary_system=True, chunk_size=2)
    for i, kp in enumerate((1.0, 4.0, 9.0)):
        exact = pd_closed_form(kp, 2.0, *X0, batch.time)
        np.testing.assert_allclose(batch[i]["x"], exact, atol=1e-10)
        np.testing.assert_array_equal(chunked[i]["x"], batch[i]["x"])
    with pytest.raises(ValueError, match="leading axis"):
        tb.simulate_batch(stacked, np.tile(X0, (4, 1)), cfg, vary_system=True)


def test_same_seed_same_bits():
    noise = BandLimitedNoise(jax.random.PRNGKey(3), std=0.1, bandwidth=20.0)
    system = eqx.tree_at(lambda s: s.disturbance, double_integrator_pd(KP, KD), noise, is_leaf=lambda x: x is None)
    cfg = tb.SimConfig(t1=1.0, dt=1e-3)
    a = tb.simulate(system, X0, cfg, seed=3)
    noise_b = BandLimitedNoise(jax.random.PRNGKey(3), std=0.1, bandwidth=20.0)
    system_b = eqx.tree_at(lambda s: s.disturbance, double_integrator_pd(KP, KD), noise_b, is_leaf=lambda x: x is None)
    b = tb.simulate(system_b, X0, cfg, seed=3)
    np.testing.assert_array_equal(a["x"], b["x"])
    assert a.attrs["seed"] == 3
    assert np.any(a["d"] != 0)


def test_bad_runs_are_marked_not_fatal():
    # x'' = u + log(1 + x): runs that reach x <= -1 produce NaN; negative kp diverges
    plant = IntegratorChain(2, f=lambda t, x: jnp.log1p(x[0]))
    systems = [tb.ClosedLoop(plant=plant, controller=tb.PD(kp, 2.0), reference=Constant([0.0])) for kp in (4.0, 4.0, -400.0)]
    x0s = np.array([[0.5, 0.0], [-0.5, -20.0], [0.1, 0.0]])
    batch = tb.simulate_batch(tb.stack_systems(systems), x0s, tb.SimConfig(t1=3.0, dt=1e-3, save_every=10), vary_system=True)
    assert batch.status_names == ["ok", "non_finite", "diverged"]
    assert np.all(np.isfinite(batch[0]["x"]))
    assert abs(batch[0]["x"][-1, 0]) < 0.05
    assert 0 < batch.t_fail[1] < 3.0 and 0 < batch.t_fail[2] < 3.0
    assert np.isnan(batch[1]["x"][-1]).all()
    summary = batch.summary()
    assert list(summary["status"]) == ["ok", "non_finite", "diverged"]


class _OffsetSensor(AbstractSensor):
    def __call__(self, t, x):
        return x + jnp.array([t, 0.0])


class _EchoObserver(AbstractObserver):
    """d_hat = y[0]; state integrates the commanded u."""

    def init(self, y0):
        return jnp.zeros(1)

    def estimate(self, s, y):
        return y[:1]

    def deriv(self, t, s, y, u):
        return u

    def signals(self, t, s, y, u):
        return {"u_integral": s}


class _UseEstimate(AbstractController):
    ref_order = 0

    def control(self, t, s, y, ref, d_hat):
        return -3.0 * d_hat

    def signals(self, t, s, y, ref, d_hat):
        return {"y_seen": y}


@pytest.mark.parametrize("mode", ["sampled", "continuous"])
def test_evaluation_order(mode):
    system = tb.ClosedLoop(
        plant=IntegratorChain(2),
        controller=_UseEstimate(),
        reference=Constant([0.0]),
        observer=_EchoObserver(),
        actuator=ActuatorFault(0.5),
        sensor=_OffsetSensor(),
    )
    res = tb.simulate(system, np.array([1.0, 0.0]), tb.SimConfig(t1=1.0, dt=1e-3, mode=mode))
    x, t = res["x"], res.time
    # measure -> estimate -> control, all at the same tick
    np.testing.assert_allclose(res["y_seen"][:, 0], x[:, 0] + t, rtol=1e-14)
    np.testing.assert_allclose(res["d_hat"][:, 0], x[:, 0] + t, rtol=1e-14)
    np.testing.assert_allclose(res["u"][:, 0], -3.0 * (x[:, 0] + t), rtol=1e-14)
    np.testing.assert_allclose(res["u_applied"], 0.5 * res["u"], rtol=1e-14)
    # the observer integrates the commanded u, the plant the applied u: x' = 0.5 * integral(u)
    np.testing.assert_allclose(0.5 * res["u_integral"][:, 0], x[:, 1], atol=1e-12)


def test_decimated_saving_and_online_metrics():
    system = double_integrator_pd(KP, KD)
    full = tb.simulate(system, X0, tb.SimConfig(t1=4.0, dt=1e-3, bands=(0.05, 0.01)))
    dec = tb.simulate(system, X0, tb.SimConfig(t1=4.0, dt=1e-3, save_every=50, bands=(0.05, 0.01)))
    np.testing.assert_array_equal(dec["x"], full["x"][::50])
    np.testing.assert_array_equal(dec.time, full.time[::50])
    np.testing.assert_array_equal(dec.u_peak, full.u_peak)
    np.testing.assert_allclose(full.u_peak, np.max(np.abs(full["u"]), axis=0))
    for b, band in enumerate((0.05, 0.01)):
        offline = metrics.settling_time(full.time, full["e"][:, 0], band, interpolate=False)
        assert dec.settling_online[b, 0] == pytest.approx(offline, abs=1e-12)


def test_config_errors_name_the_field():
    with pytest.raises(ValueError, match=r"SimConfig.Ts=0.0015.*integer multiple of dt"):
        tb.SimConfig(t1=1.0, dt=1e-3, Ts=1.5e-3)
    with pytest.raises(ValueError, match=r"SimConfig.Ts.*continuous"):
        tb.SimConfig(t1=1.0, dt=1e-3, Ts=2e-3, mode="continuous")
    with pytest.raises(ValueError, match=r"SimConfig.save_every"):
        tb.SimConfig(t1=1.0, dt=1e-3, save_every=3)
    with pytest.raises(ValueError, match=r"SimConfig.dt"):
        tb.SimConfig(t1=1.0, dt=-1.0)
    with pytest.raises(ValueError, match=r"SimConfig.solver"):
        tb.SimConfig(t1=1.0, dt=1e-3, solver="dopri5")
    with pytest.raises(ValueError, match=r"x0 has shape \(3,\)"):
        tb.simulate(double_integrator_pd(1.0, 1.0), np.zeros(3), tb.SimConfig(t1=1.0, dt=1e-3))


def test_result_netcdf_roundtrip(tmp_path):
    res = tb.simulate(double_integrator_pd(KP, KD), X0, tb.SimConfig(t1=0.5, dt=1e-3, bands=(0.1,)), seed=11)
    path = res.save(tmp_path / "run.nc")
    back = tb.Result.load(path)
    assert sorted(back.signals) == sorted(res.signals)
    for k in res.signals:
        np.testing.assert_array_equal(back[k], res[k])
    np.testing.assert_array_equal(back.time, res.time)
    assert back.status == "ok" and back.attrs["seed"] == 11 and back.attrs["mode"] == "sampled"
    np.testing.assert_array_equal(back.u_peak, res.u_peak)
    assert "dt" in back.attrs["config"] and back.attrs["timebound_version"] == tb.__version__
    assert not list(tmp_path.glob(".*tmp"))  # atomic write leaves no temporary file
    fig = res.plot(("x", "u"))
    assert len(fig.axes) == 2
