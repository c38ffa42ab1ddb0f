"""``BatchResult``: repr, save/load, the shared ``joint`` dimension, plots, band names.

The batch: two decoupled double integrators (two "joints") under ``u = r'' - kp e - kd e'``
with the gains varied per run. With ``kp = w^2``, ``kd = 2 w`` each joint's error is the
closed form ``e(t) = (1 + w t) exp(-w t) e0``; with ``kp = -4``, ``kd = 0`` it is
``e0 cosh(2 t)``, which leaves the divergence rule's bound at a time known in closed form.
Continuous mode (RK4 on the closed loop) keeps the run within 1e-9 of the closed forms.
"""

from __future__ import annotations

import json
import math

import jax.numpy as jnp
import matplotlib
import numpy as np
import pytest

import timebound as tb
from timebound.plants import AbstractPlant
from timebound.signals import Constant
from timebound.sim.result import band_label

matplotlib.use("Agg")


class TwoAxes(AbstractPlant):
    """``q'' = u + w`` on two independent axes; state ``(q1, q2, q1', q2')``."""

    @property
    def n_states(self) -> int:
        return 4

    @property
    def n_inputs(self) -> int:
        return 2

    def dynamics(self, t, x, u, w):
        return jnp.concatenate([x[2:], u + w])

    def position(self, x):
        return x[:2]

    def signals(self, x):
        return {"q": x[:2], "qd": x[2:], "x": x}

    def units(self):
        return {"q": "m", "qd": "m/s", "x": "", "u": "N", "d": "N"}


REF = np.array([0.5, -0.25])
E0 = np.array([[1.0, -0.5], [0.2, 0.4], [-1.0, 1.0]])  # e(0) per run (q'(0) = 0)
W = np.array([2.0, 3.0, np.nan])  # run 2 is the unstable one
BANDS = (0.05, 0.01)
CFG = tb.SimConfig(t1=5.0, dt=1e-3, mode="continuous", save_every=20, bands=BANDS)


def _closed_form(run: int, t):
    if np.isnan(W[run]):
        return np.cosh(2.0 * t)[:, None] * E0[run]
    w = W[run]
    return ((1.0 + w * t) * np.exp(-w * t))[:, None] * E0[run]


@pytest.fixture(scope="module")
def batch() -> tb.BatchResult:
    loops = []
    for w in W:
        ctrl = tb.PD([-4.0, -4.0], [0.0, 0.0]) if np.isnan(w) else tb.PD([w * w] * 2, [2 * w] * 2)
        loops.append(tb.ClosedLoop(plant=TwoAxes(), controller=ctrl, reference=Constant(REF)))
    x0s = np.concatenate([E0 + REF, np.zeros((3, 2))], axis=1)
    return tb.simulate_batch(tb.stack_systems(loops), x0s, CFG, vary_system=True, seeds=[11, 12, 13], name="pd")


def _t_diverged():
    """First time ``max|q| > 100 (max|x0| + max|r| + 1)`` for the cosh run (closed form)."""
    x0 = np.concatenate([E0[2] + REF, [0.0, 0.0]])
    bound = 100.0 * (np.max(np.abs(x0)) + np.max(np.abs(REF)) + 1.0)
    # |q_j(t)| = |r_j + e0_j cosh(2t)|; joint 1 (e0 = 1, r = -0.25) reaches it first
    return min(math.acosh((bound - r * np.sign(e)) / abs(e)) / 2.0 for r, e in zip(REF, E0[2]))


def test_the_batch_follows_the_closed_forms(batch):
    for run in (0, 1):
        assert np.max(np.abs(batch.signals["e"][run] - _closed_form(run, batch.time))) < 1e-9
    assert batch.status_names == ["ok", "ok", "diverged"]
    assert abs(batch.t_fail[2] - _t_diverged()) <= CFG.tick


def test_repr_says_runs_samples_and_statuses(batch):
    text = repr(batch)
    assert text.startswith("BatchResult('pd', runs=3, T=251 (t = 0 .. 5 s)")
    assert "status: ok 2, diverged 1" in text and "'q'" in text
    assert batch.status_counts() == {"ok": 2, "diverged": 1}


def test_to_xarray_shares_one_joint_dimension_and_names_the_bands(batch):
    ds = batch.to_xarray()
    for key in ("q", "qd", "e", "ref", "u", "d", "d_hat"):
        assert ds[key].dims == ("run", "time", "joint"), key
    assert ds["x"].dims == ("run", "time", "state")
    assert ds["settling_online"].dims == ("run", "band", "joint")
    assert ds["u_peak"].dims == ("run", "joint")
    assert list(ds["band"].values) == list(BANDS) and list(ds["joint"].values) == [0, 1]
    assert ds.sizes == {"run": 3, "time": 251, "joint": 2, "state": 4, "band": 2}
    assert ds["status"].attrs["flag_meanings"].split()[int(ds["status"][2])] == "diverged"
    # settling time in the 5 % band of run 0, joint 0, from the closed form (tick resolution)
    t = np.arange(0.0, 5.0 + 1e-12, CFG.tick)
    outside = np.abs(_closed_form(0, t)[:, 0]) > 0.05
    t_settle = t[np.flatnonzero(outside)[-1]] + CFG.tick
    assert abs(float(ds["settling_online"].sel(band=0.05, joint=0)[0]) - t_settle) < 1e-12
    # the single-run export uses the same dimension names
    assert batch[0].to_xarray()["q"].dims == ("time", "joint")


def test_save_load_round_trip(batch, tmp_path):
    path = batch.save(tmp_path / "batch.nc")
    back = tb.BatchResult.load(path)
    assert back.name == "pd" and len(back) == 3 and back.status_names == batch.status_names
    np.testing.assert_array_equal(back.time, batch.time)
    assert sorted(back.signals) == sorted(batch.signals)
    for key, value in batch.signals.items():
        np.testing.assert_array_equal(back.signals[key], value)  # NaN after the failure kept
    for name in ("t_fail", "u_peak", "settling_online", "seeds"):
        np.testing.assert_array_equal(getattr(back, name), getattr(batch, name))
    assert np.isnan(back.settling_online[2]).all() and back.units == batch.units
    assert json.loads(back.attrs["config"]) == json.loads(batch.attrs["config"])
    assert back.attrs["backend"] == batch.attrs["backend"]
    assert back.summary().equals(batch.summary())


def test_summary_band_columns_carry_the_band_value(batch):
    cols = [c for c in batch.summary().columns if c.startswith("settling_")]
    assert cols == ["settling_0.05_0", "settling_0.05_1", "settling_0.01_0", "settling_0.01_1"]
    assert band_label(0.01) == "0.01" and band_label(1 / 3) == repr(1 / 3)


def test_plot_envelope_is_the_min_max_and_median_of_the_ok_runs(batch):
    fig = batch.plot(("q", "u"))
    ax_q, ax_u = fig.axes
    ok = batch.signals["q"][:2]
    median = ax_q.get_lines()[0]
    assert median.get_label() == "joint 1: median"
    np.testing.assert_allclose(median.get_ydata(), np.median(ok[:, :, 0], axis=0))
    band = ax_q.collections[0]  # min..max of joint 1 over the ok runs
    ys = band.get_paths()[0].vertices[:, 1]
    assert np.isclose(ys.max(), ok[:, :, 0].max()) and np.isclose(ys.min(), ok[:, :, 0].min())
    labels = [line.get_label() for line in ax_q.get_lines()]
    assert "reference" in labels and not any("reference" in line.get_label() for line in ax_u.get_lines())
    ref_line = next(line for line in ax_q.get_lines() if line.get_label() == "reference")
    np.testing.assert_array_equal(ref_line.get_ydata(), np.full(batch.time.size, REF[0]))
    assert "joint 0" not in " ".join(labels) and "3 runs (2 ok, 1 diverged)" in fig.axes[0].get_title()


def test_plot_selected_runs(batch):
    fig = batch.plot("e", runs=[1, 2])
    lines = [line for line in fig.axes[0].get_lines()]
    assert [line.get_label() for line in lines] == ["run 1, joint 1", "run 1, joint 2", "run 2, joint 1", "run 2, joint 2"]
    np.testing.assert_array_equal(lines[3].get_ydata(), batch.signals["e"][2, :, 1])
    with pytest.raises(ValueError, match=r"runs=\[7\]"):
        batch.plot("e", runs=[7])
    with pytest.raises(KeyError, match="no signal 'w'"):
        batch.plot("w")
