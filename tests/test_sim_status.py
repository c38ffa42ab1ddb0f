"""Statuses that mean what they say, failed runs never settled, loop sizes checked before
tracing, strict simulation settings (issues 13, 14 and 15)."""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from helpers import double_integrator_pd

import timebound as tb
from timebound.observers import NoObserver
from timebound.plants import feng_yu_man_arm
from timebound.scenarios import load_scenario
from timebound.signals import Constant, SinusoidalDisturbance, Zero
from timebound.sim import STATUS_NAMES, LoopShapeError, Status

# ----------------------------------------------------------------------------- statuses


def test_status_enumeration_and_labels():
    assert STATUS_NAMES == ("ok", "non_finite", "diverged", "left_domain")
    assert [int(s) for s in Status] == [0, 1, 2, 3]
    assert Status.LEFT_DOMAIN.label == "left_domain" and Status.from_label("diverged") is Status.DIVERGED
    with pytest.raises(ValueError, match="status='fine'"):
        Status.from_label("fine")


def _first_crossing(kp, kd, x0, bound, dt, t1):
    """First grid time ``j dt`` at which the position ``|x|`` of the exact solution of
    ``x'' + kd x' + kp x = 0`` exceeds ``bound`` (matrix exponential, independent of the
    simulator)."""
    A = np.array([[0.0, 1.0], [-kp, -kd]])
    step = scipy.linalg.expm(A * dt)
    x = np.asarray(x0, dtype=float)
    for j in range(1, round(t1 / dt) + 1):
        x = step @ x
        if abs(x[0]) > bound:
            return j * dt
    return math.inf


def test_relative_divergence_rule_on_a_batch_of_unstable_pd_loops():
    # x'' = u, u = -kp x - kd x' with kp < 0: exponential growth at rate 1.66 .. 3.21 1/s; the
    # absolute 1e8 threshold needs > 5 s, the relative rule 100 (max|x0| + max|r| + 1) = 200
    # fires near 3 s. The stable run (kp = 16, critically damped: x = (1 + 4t) exp(-4t))
    # settles in the 0.05 band; every failed run has NaN settling.
    gains = (16.0, -16.0, -25.0, -36.0)
    kd = 8.0
    systems = tb.stack_systems([double_integrator_pd(kp, kd) for kp in gains])
    x0s = np.tile([1.0, 0.0], (len(gains), 1))
    cfg = tb.SimConfig(t1=5.0, dt=1e-3, save_every=100, bands=(0.05,))
    batch = tb.simulate_batch(systems, x0s, cfg, vary_system=True)
    assert batch.status_names == ["ok", "diverged", "diverged", "diverged"]
    for i, kp in enumerate(gains[1:], start=1):
        assert batch.t_fail[i] == pytest.approx(_first_crossing(kp, kd, x0s[i], 200.0, 1e-3, 5.0), abs=1.01e-3)
        assert batch.t_fail[i] < 3.5
    # failed runs: settling NaN (never "settled"), the stable one: PD closed form settles
    assert np.isnan(batch.settling_online[1:]).all()
    t_grid = np.arange(5001) * 1e-3
    outside = np.flatnonzero(np.abs((1 + 4 * t_grid) * np.exp(-4 * t_grid)) > 0.05)
    assert batch.settling_online[0, 0, 0] == pytest.approx(t_grid[outside[-1] + 1], abs=1e-12)
    summary = batch.summary()
    col = summary["settling_0.05_0"]
    assert col.isna().tolist() == [False, True, True, True]
    settled = (summary["status"] == "ok") & col.notna() & np.isfinite(col)
    assert settled.tolist() == [True, False, False, False]
    # with only the absolute threshold, the same runs end "ok": the rule is what catches them
    old = tb.simulate_batch(systems, x0s, dataclasses.replace(cfg, divergence_factor=None), vary_system=True)
    assert old.status_names == ["ok"] * 4


def test_non_finite_run_has_nan_settling_and_result_roundtrip(tmp_path):
    plant = tb.plants.IntegratorChain(2, f=lambda t, x: jnp.log1p(x[0]))
    loop = tb.ClosedLoop(plant=plant, controller=tb.PD(4.0, 2.0), reference=Constant([0.0]))
    res = tb.simulate(loop, np.array([-0.5, -20.0]), tb.SimConfig(t1=2.0, dt=1e-3, bands=(0.05, 0.01)))
    assert res.status == "non_finite" and np.isnan(res.settling_online).all()
    back = tb.Result.load(res.save(tmp_path / "r.nc"))
    assert back.status == "non_finite" and np.isnan(back.settling_online).all()


class _SuperTwisting(tb.AbstractController):
    """A user's super-twisting law on ``s = e' + c e`` per joint:
    ``u = -k1 |s|^(1/2) sign(s) + v``, ``v' = -k2 sign(s)``."""

    k1: float
    k2: float
    c: float = 2.0
    ref_order = 1

    def init(self, y0, ref0):
        return jnp.zeros(2)

    def _s(self, y, ref):
        return y[2:] - ref[1] + self.c * (y[:2] - ref[0])

    def control(self, t, v, y, ref, d_hat):
        s = self._s(y, ref)
        return -self.k1 * jnp.sqrt(jnp.abs(s)) * jnp.sign(s) + v

    def deriv(self, t, v, y, ref, d_hat):
        return -self.k2 * jnp.sign(self._s(y, ref))


ARM = feng_yu_man_arm(0.5, 1.5, gravity_form="physical")


def _first_outside(res_free, factor, x0, ref):
    """From a run with only the absolute threshold: the first saved time at which
    ``max|q| > factor (max|x0| + max|ref| + 1)`` (numpy, on the saved trajectory)."""
    bound = factor * (np.max(np.abs(x0)) + np.max(np.abs(ref)) + 1.0)
    k = np.flatnonzero(np.max(np.abs(res_free["q"]), axis=1) > bound)
    return res_free.time[k[0]] if k.size else math.inf


@pytest.mark.parametrize("name", ["wrong_sign_super_twisting", "pd_kp_minus_16"])
def test_unstable_laws_on_the_two_link_arm_are_diverged(name):
    ref = np.array([0.5, -0.5])
    if name == "wrong_sign_super_twisting":
        ctrl = _SuperTwisting(k1=-20.0, k2=-10.0)
    else:
        ctrl = tb.ComputedTorquePD(feng_yu_man_arm(0.4, 1.2, gravity_form="physical"), kp=[-16.0, -16.0], kd=[10.0, 10.0])
    loop = tb.ClosedLoop(plant=ARM, controller=ctrl, reference=Constant(ref))
    x0 = np.zeros(4)
    cfg = tb.SimConfig(t1=5.0, dt=1e-3)
    res = tb.simulate(loop, x0, cfg)
    assert res.status == "diverged"
    free = tb.simulate(loop, x0, dataclasses.replace(cfg, divergence_factor=None))
    assert free.status == "ok"  # the old absolute rule (1e8) lets it through
    assert res.t_fail == pytest.approx(_first_outside(free, 100.0, x0, ref), abs=1.01e-3)
    assert np.nanmax(np.abs(free["q"])) > 200.0


def test_barrier_controller_outside_its_set_is_left_domain():
    # ptsmc2025 (ptsmc2025 Example A, case 2) with k_b = 5: x(0) = 2 gives |s(0)| >= k_b (the
    # BLF is undefined there); x(0) = 0.2 is inside and runs "ok".
    system, _, cfg = load_scenario("ptsmc2025/example_a").case("case2").build()
    system = eqx.tree_at(lambda s: s.controller.k_b, system, jnp.array([5.0]))
    x0s = np.array([[0.2, 0.0], [2.0, 0.0]])
    ref0 = system.reference.derivatives(jnp.asarray(0.0), 2)
    s0 = np.array([np.asarray(system.controller.sliding_variable(jnp.asarray(x), ref0)) for x in x0s])
    np.testing.assert_array_equal(system.controller.admissible(s0)[:, 0], [True, False])
    cfg = dataclasses.replace(cfg, t1=0.05, dt=5e-5, Ts=None, save_every=10, bands=(0.02,))
    batch = tb.simulate_batch(system, x0s, cfg)
    assert batch.status_names == ["ok", "left_domain"]
    assert batch.t_fail[1] == 0.0 and np.isinf(batch.t_fail[0])
    assert np.isnan(batch.settling_online[1]).all() and np.isnan(batch[1]["u"][1:]).all()
    assert batch.u_peak[1, 0] == 0.0  # the undefined law's output never counts


@pytest.mark.parametrize("scenario", ["demo/computed_torque", "verify/double_integrator_pd", "gao2021/s3_large_gains", "zhao2010/fig9"])
def test_packaged_scenarios_stay_ok(scenario):
    system, x0, cfg = load_scenario(scenario).build()
    res = tb.simulate(system, x0, dataclasses.replace(cfg, save_every=cfg.n_ticks), backend="auto")
    assert res.status == "ok"


# ----------------------------------------------------------------------------- sizes


def _loop(controller, reference, **kw):
    return tb.ClosedLoop(plant=ARM, controller=controller, reference=reference, **kw)


def test_pd_with_scalar_reference_on_two_joint_arm_is_refused():
    loop = _loop(tb.PD(16.0, 8.0), Constant(0.0))
    with pytest.raises(LoopShapeError, match=r"ClosedLoop.reference = Constant: .* shape \(3, 1\): must be \(3, 2\)") as exc:
        tb.simulate(loop, np.zeros(4), tb.SimConfig(t1=0.01, dt=1e-3))
    assert exc.value.field == "reference"


def test_three_entry_reference_on_two_joint_arm_is_refused():
    model = feng_yu_man_arm(0.4, 1.2, gravity_form="physical")
    loop = _loop(tb.ComputedTorquePD(model, [25.0, 25.0], [10.0, 10.0]), Constant([1.0, 1.0, 1.0]))
    with pytest.raises(LoopShapeError, match=r"must be \(3, 2\)") as exc:
        tb.simulate_batch(loop, np.zeros((3, 4)), tb.SimConfig(t1=0.01, dt=1e-3))
    assert exc.value.field == "reference"


def test_wrong_length_gain_and_wrong_u_size_name_the_controller():
    with pytest.raises(LoopShapeError, match=r"ClosedLoop.controller = PD: .*control") as exc:
        _loop(tb.PD([1.0, 2.0, 3.0], [1.0, 1.0]), Constant([0.0, 0.0])).check(np.zeros(4))
    assert exc.value.field == "controller"
    _loop(_SuperTwisting(1.0, 1.0), Constant([0.0, 0.0])).check(np.zeros(4))  # sizes fit
    with pytest.raises(LoopShapeError, match=r"ClosedLoop.controller = _OneTorque: u = control.* shape \(1,\): must be \(2,\)"):
        _loop(_OneTorque(), Constant([0.0, 0.0])).check(np.zeros(4))


class _OneTorque(tb.AbstractController):
    """Commands joint 1 only: ``u`` has one entry for a two-input plant."""

    def control(self, t, s, y, ref, d_hat):
        return -(y[:1] - ref[0, :1])


def test_disturbance_size_and_a_fitting_loop():
    good = _loop(tb.PD([16.0, 16.0], [8.0, 8.0]), Constant([0.0, 0.0]))
    good.check(np.zeros(4))
    bad = eqx.tree_at(lambda s: s.disturbance, good, SinusoidalDisturbance([1.0, 1.0, 1.0]), is_leaf=lambda x: x is None)
    with pytest.raises(LoopShapeError, match=r"ClosedLoop.disturbance = SinusoidalDisturbance: .*\(3,\)") as exc:
        bad.check(np.zeros(4))
    assert exc.value.field == "disturbance"


def test_none_is_the_one_spelling_of_no_observer_and_no_disturbance():
    loop = _loop(tb.PD([16.0, 16.0], [8.0, 8.0]), Constant([0.0, 0.0]), observer=NoObserver(2), disturbance=Zero(2))
    assert loop.observer is None and loop.disturbance is None
    plain = _loop(tb.PD([16.0, 16.0], [8.0, 8.0]), Constant([0.0, 0.0]))
    cfg = tb.SimConfig(t1=0.1, dt=1e-3)
    x0 = np.array([0.1, -0.2, 0.0, 0.0])
    np.testing.assert_array_equal(tb.simulate(loop, x0, cfg)["q"], tb.simulate(plain, x0, cfg)["q"])


# ----------------------------------------------------------------------------- settings


@pytest.mark.parametrize(
    "kw, field, rule",
    [
        ({"t1": math.inf}, "t1", "finite"),
        ({"t1": math.nan}, "t1", "finite"),
        ({"dt": math.inf}, "dt", "finite"),
        ({"dt": math.nan}, "dt", "finite"),
        ({"Ts": math.inf}, "Ts", "finite"),
        ({"Ts": math.nan}, "Ts", "finite"),
        ({"t0": -math.inf}, "t0", "finite"),
        ({"t0": math.nan}, "t0", "finite"),
        ({"t1": 1e-300}, "t1", "no tick"),
        ({"dt": 1e300}, "t1", "no tick"),
        ({"t1": 1e300}, "t1", "max_ticks"),
        ({"t1": True}, "t1", "real number"),
        ({"dt": "1e-3"}, "dt", "real number"),
        ({"save_every": True}, "save_every", "integer"),
        ({"save_every": 2.0}, "save_every", "integer"),
        ({"divergence_factor": 0.0}, "divergence_factor", "> 0"),
        ({"divergence_factor": math.inf}, "divergence_factor", "finite"),
        ({"bands": (0.1, math.nan)}, "bands", "finite"),
    ],
)
def test_bad_settings_are_refused_with_field_and_rule(kw, field, rule):
    args = {"t1": 1.0, "dt": 1e-3} | kw
    with pytest.raises(ValueError, match=rf"SimConfig\.{field}=.*{rule}"):
        tb.SimConfig(**args)


def test_saved_points_cap_gives_the_memory():
    with pytest.raises(ValueError, match=r"SimConfig\.save_every=1: 100000001 saved points exceed max_saved=10000000 \(0\.8 GB"):
        tb.SimConfig(t1=100.0, dt=1e-6)
    cfg = tb.SimConfig(t1=100.0, dt=1e-6, save_every=1000)  # 1e5 + 1 points: fine
    assert cfg.n_saved == 100001 and cfg.output_bytes(10, runs=2) == 2 * 100001 * 10 * 8
    with pytest.raises(ValueError, match=r"SimConfig\.t1=.*max_ticks=1000"):
        tb.SimConfig(t1=2.0, dt=1e-3, max_ticks=1000)


def test_numpy_scalars_are_accepted():
    cfg = tb.SimConfig(t1=np.float64(1.0), dt=np.float32(1e-3), save_every=np.int64(10), bands=(np.float32(0.05),))
    assert cfg.dt == 1e-3 and type(cfg.dt) is float and cfg.save_every == 10 and type(cfg.save_every) is int
    assert cfg.n_ticks == 1000 and cfg.n_saved == 101 and cfg.bands == (0.05,)
    assert cfg == tb.SimConfig(t1=1.0, dt=1e-3, save_every=10, bands=(0.05,))


def test_scenario_with_a_three_entry_reference_is_a_scenario_error():
    from timebound.scenarios import ScenarioError, parse_scenario

    data = load_scenario("demo/computed_torque").model_dump()
    data["reference"]["params"] = {"amplitude": [1.0, 1.0, 1.0], "delay": 0.0}
    data["cases"], data["claims"] = [], []
    with pytest.raises(ScenarioError, match=r"^reference = 'Step': .*must be \(3, 2\)") as exc:
        parse_scenario(data).build()
    assert exc.value.field == "reference"
