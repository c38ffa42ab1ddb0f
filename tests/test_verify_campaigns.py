"""timebound verify on the paper designs: the bound providers of wang2024, auv2019, ptsmc2025, zhao2010 against
independent closed forms, the packaged campaigns (finite / fixed / predefined time), the
settling of a recorded signal against the simulator's online tracker, the reviewers'
figure, and a campaign killed half way that resumes with the missing chunks only."""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

from spec_vectors import SV, printed_tol
from timebound import bounds as B
from timebound.scenarios import load_scenario
from timebound.sim import simulate
from timebound.verify import BoundedMultiSine, get_campaign, group_names, run_verify
from timebound.verify.campaign import settling_from_signal
from timebound.controllers import AbstractController
from timebound.verify.providers import loop_guarantee
from scenario_helpers import build_scenario

REPO = Path(__file__).resolve().parents[1]


_build = build_scenario


# ------------------------------------------------------------------ signal settling = online tracker


def test_signal_settling_equals_online_tracker():
    """Last exit computed from every saved tick (verify's ``signal`` path) against the
    simulator's online tracker of ``e`` (a second implementation), on zhao2010 FTSC."""
    system, x0, cfg = _build("zhao2010/case1", "ftsc", {"reference.params.delay": [0.0, 0.2]})
    bands = (0.5, 1e-2, 1e-3)
    cfg = dataclasses.replace(cfg, t1=3.0, dt=1e-3, save_every=1, bands=bands)
    res = simulate(system, x0, cfg)
    online = np.max(res.settling_online, axis=1)  # (bands,)
    offline = settling_from_signal(res.time, np.asarray(res.signals["e"])[None], np.asarray(bands), cfg)[0]
    np.testing.assert_array_equal(offline, online - cfg.t0)
    assert np.all(np.isfinite(online)) and online[0] < online[1] < online[2]


# ------------------------------------------------------------------ zhao2010: finite time


def test_ftsc_campaign_grows_with_x0_and_stays_below_theorem1(tmp_path):
    camp = get_campaign("zhao2010-ftsc", runs=9, chunk_size=9)  # one run per radius, 1e-2..1e2 x nominal
    df = run_verify(camp, tmp_path, progress=False).summary
    assert (df["status"] == "ok").all()
    assert (df["verdict"] == "ok").all(), df[["run", "settling", "bound", "verdict"]]
    assert np.all(df["settling"] < df["bound"])
    # the bound is the controller's own Theorem 1 method on (x1, x2) = (q - qd, q')
    ctrl = camp.base_system.controller
    x = df[[f"x0_{i}" for i in range(4)]].to_numpy()
    np.testing.assert_allclose(df["bound"], np.asarray(ctrl.settling_time_bound(x[:, :2] - 1.0, x[:, 2:])), rtol=1e-12)
    # finite time: settling time and bound grow with the initial error (every decade of ||x0||;
    # within a decade the random direction of (q, q') matters too)
    by_r = df.sort_values("radius_index")
    assert np.all(np.diff(by_r["settling"].to_numpy()[::2]) > 0)
    assert np.all(np.diff(by_r["bound"].to_numpy()[::2]) > 0)
    assert by_r["settling"].iloc[-1] > 10 * by_r["settling"].iloc[0]


def test_ftsc_with_sampled_gains_gets_each_runs_own_bound(tmp_path):
    """Gains sampled per run (K1, K2 x [0.5, 3] log-uniform): every run's bound is Theorem 1 for
    its own gains, written out independently here with catalogue entry 1:
    V2 = (|x1|^2 + |z|^2)/2, z = x2 + K1 sig^alpha(x1), k = 2^gamma min(K1, K2), gamma = (1+alpha)/2."""
    gains = [{"path": "controller.k1", "low": 0.5, "high": 3.0}, {"path": "controller.k2", "low": 0.5, "high": 3.0}]
    camp = get_campaign("zhao2010-ftsc", runs=9, chunk_size=9, gains=gains)
    df = run_verify(camp, tmp_path, progress=False).summary
    assert (df["verdict"] == "ok").all()
    x = df[[f"x0_{i}" for i in range(4)]].to_numpy()
    k1 = 1.8 * df["gain_controller.k1"].to_numpy()
    k2 = 1.8 * df["gain_controller.k2"].to_numpy()
    a, gamma = 0.6, 0.8
    x1, x2 = x[:, :2] - 1.0, x[:, 2:]
    z = x2 + k1[:, None] * np.sign(x1) * np.abs(x1) ** a
    V = 0.5 * (np.sum(x1**2, axis=1) + np.sum(z**2, axis=1))
    expect = [B.finite_time_bound(v, 2**gamma * min(p, q), gamma).value for v, p, q in zip(V, k1, k2)]
    np.testing.assert_allclose(df["bound"], expect, rtol=1e-12)
    assert np.all(df["settling"] < df["bound"])


def test_rftsc_theorem2_provider_hypotheses():
    system, x0, cfg = _build(
        "zhao2010/case2", None,
        {"reference.params.delay": [0.0, 0.0], "controller.params.model.params.m1": 0.5, "controller.params.model.params.m2": 1.5},
    )
    def prov(s, x, t0, t1, band):
        return loop_guarantee(s, x, t0, t1, band)

    x0s = np.array([[0.2, -0.5, 0.1, 0.3], [3.0, 2.0, 0.0, 0.0]])

    def with_w(amp):
        d = BoundedMultiSine(jnp.full((2, 2), amp / 2), jnp.ones((2, 2)), jnp.zeros((2, 2)), jnp.zeros(2))
        return eqx.tree_at(lambda s: s.disturbance, system, d, is_leaf=lambda v: v is None)

    ok = prov(with_w(0.6), x0s, 0.0, 10.0, 1e-3)  # ||w|| <= 0.6 sqrt(2) = 0.85 < b0 = 0.9
    assert ok.applicable.all()
    # equal to Theorem 1's constant on V4 = V2 (Remark 10), computed by the FTSC method
    np.testing.assert_allclose(ok.bound, np.asarray(system.controller.nominal.settling_time_bound(x0s[:, :2] - 1.0, x0s[:, 2:])), rtol=1e-12)
    big = prov(with_w(0.7), x0s, 0.0, 10.0, 1e-3)  # 0.99 > b0
    assert not big.applicable.any() and "is not <= b0 = 0.9" in big.reasons[0]
    inexact, _, _ = _build("zhao2010/case2", None, {"reference.params.delay": [0.0, 0.0]})
    r = prov(inexact, x0s, 0.0, 10.0, 1e-3)
    assert not r.applicable.any() and "model differs" in r.reasons[0]
    step, _, _ = _build("zhao2010/case2", None, {"controller.params.model.params.m1": 0.5, "controller.params.model.params.m2": 1.5})
    r = prov(step, x0s, 0.0, 10.0, 1e-3)  # q2d steps at 0.2 s: not a set-point
    assert not r.applicable.any() and "set-point" in r.reasons[0]


# ------------------------------------------------------------------ wang2024: fixed time


def _lemma1_T1(k1, p_hi, k2, p_lo, n):
    """Lemma 1 (Polyakov, entry 3) for V1 = S'S/2 written out (docs/papers/wang2024.md §6.3)."""
    A = 2 ** ((1 + p_lo) / 2) * k2
    Bc = 2 ** ((1 + p_hi) / 2) * n ** ((1 - p_hi) / 2) * k1
    p, q = (1 + p_lo) / 2, (1 + p_hi) / 2
    return 1 / (A * (1 - p)) + 1 / (Bc * (q - 1))


def test_ftsm_reaching_campaign_is_fixed_time_and_below_T1(tmp_path):
    # for speed: one run per decade of radius (7 radii, 1e-2..1e4 x nominal) and a horizon of
    # 0.25 s instead of 0.5 s (every run settles by 0.12 s)
    base = get_campaign("wang2024-ftsm-reaching").spec
    initial = base.initial.model_copy(update={"n_radii": 7})
    camp = get_campaign("wang2024-ftsm-reaching", runs=7, chunk_size=7, t1=0.25, initial=initial.model_dump())
    df = run_verify(camp, tmp_path, progress=False).summary
    T1 = _lemma1_T1(100.0, 5 / 3, 16.0, 7 / 9, 2)
    # docs/papers/wang2024.md §6.3: T1 <= 9 / (16 2^(8/9)) + 3/200 = 0.3037 + 0.0150 = 0.3188 (printed to 1e-4)
    v = SV["wang2024"]["T1_reaching"]
    assert T1 == pytest.approx(9 / (16 * 2 ** (8 / 9)) + 3 / 200, rel=1e-12)
    assert T1 == pytest.approx(v["value"], abs=printed_tol(v))
    np.testing.assert_allclose(df["bound"], T1, rtol=1e-12)
    assert (df["verdict"] == "ok").all(), df[["run", "x0_err_norm", "settling", "verdict", "explanation"]]
    # radii 1e-2..1e4 x nominal (S(0) = e2(0) up to ~950): the reaching time saturates
    by_r = df.sort_values("radius_index")
    top = by_r["settling"].to_numpy()[-3:]  # the three largest radii (x100 range); measured 0.1126..0.1141 s
    assert top.max() - top.min() < 0.005 and top.max() < T1
    assert np.all(np.diff(by_r["settling"].to_numpy()) > -1e-3)  # nondecreasing up to the tick
    assert camp.spec.signal == "S" and df["x0_err_norm"].max() / camp.nominal_error == pytest.approx(1e4)


def test_ftsm_tracking_bound_is_not_applicable_and_says_why():
    system, x0, cfg = _build("wang2024/reaching")
    r = loop_guarantee(system, x0[None], 0.0, 1.0, 1e-2, "e")
    assert not r.applicable[0] and "T2 has no closed form" in r.reasons[0]
    # Theorem 1's hypotheses: with the scenario's tip-force disturbance T1 does not apply
    tr, x0t, _ = _build("wang2024/tracking")
    r = loop_guarantee(tr, x0t[None], 0.0, 1.0, 1e-6, "S")
    assert not r.applicable[0] and "disturbance" in r.reasons[0]


# ------------------------------------------------------------------ auv2019: fixed time (bounds only)


def test_auv_blocks_expose_their_bounds():
    scen = load_scenario("auv2019/no_deadzone")
    system, x0, cfg = scen.case("B_x001").build()
    # Lemma 4 / entry 13 with the paper's gains: the catalogue's test vector
    e13 = SV["catalogue"]["entry13"][0]
    assert system.controller.chain_time_bound().value == pytest.approx(e13["value"], abs=2 * printed_tol(e13))
    # Lemma 3 / entry 12: the paper's gains fail the condition; the catalogue's gains give 1.1756464
    assert not system.observer.lemma3_bound(0.0).applicable
    obs = eqx.tree_at(lambda o: o.phi1, system.observer, jnp.asarray(9.456))
    e12 = SV["catalogue"]["entry12"][0]
    assert obs.lemma3_bound(0.0).value == pytest.approx(e12["value"], abs=2 * printed_tol(e12))
    r = loop_guarantee(system, x0[None], 0.0, cfg.t1, 1e-3)
    assert not r.applicable[0]
    ft, _, _ = scen.case("B_finite_time_x001").build()
    assert "K = 0" in ft.controller.chain_time_bound().reason
    pr, _, _ = scen.case("B_printed_gamma_x001").build()
    assert "recurrence" in pr.controller.chain_time_bound().reason


# ------------------------------------------------------------------ ptsmc2025: predefined time


def test_ptsmc_provider_admissible_set_band_and_user_time():
    system, x0, cfg = _build("ptsmc2025/example_a", "case2", {"controller.params.k_b": 20.0})
    def prov(s, x, t0, t1, band):
        return loop_guarantee(s, x, t0, t1, band)

    ctrl, obs = system.controller, system.observer
    x0s = np.array([[0.5, 0.0], [1.9, 1.0], [2.9, 1.0], [-3.0, -2.0]])
    r = prov(system, x0s, 0.0, 3.0, 0.02)
    # s(0) = e' + kappa_s (sig^(1-p) e + sig^(1+p) e) + gamma e with kappa_s = pi / (2 p T_s); ref(0) = (0, 1)
    e, ed = x0s[:, 0], x0s[:, 1] - 1.0
    k = math.pi / (2 * 0.5 * 1.0)
    s0 = ed + k * (np.sign(e) * np.abs(e) ** 0.5 + np.sign(e) * np.abs(e) ** 1.5) + e
    np.testing.assert_array_equal(r.applicable, np.abs(s0) < 20.0)
    assert r.applicable[:2].all() and not r.applicable[2:].any()
    # T_o b_min / b + T_c + T_s with b = m0 / m = 2 / 2.6 (case 2: mass +30 %)
    np.testing.assert_allclose(r.bound[:2], 0.5 * 2.6 / 2.0 + 0.5 + 1.0, rtol=1e-12)
    assert "admissible set" in r.reasons[2]
    below = prov(system, x0s, 0.0, 3.0, 1e-3)
    assert not below.applicable.any() and "surface precision eps = 0.02" in below.reasons[0]
    assert float(obs.T_o) == 0.5 and ctrl.surface.eps == 0.02


# ------------------------------------------------------------------ the packaged set


def test_packaged_campaigns_and_reviewers_group():
    groups = group_names()
    assert set(groups["reviewers"]) == {"zhao2010-ftsc", "wang2024-ftsm-reaching", "wang2024-ftsm-sliding", "ptsmc2025-blf"}
    sliding = get_campaign("wang2024-ftsm-sliding")
    assert sliding.radii.max() / sliding.nominal_error == pytest.approx(1e6)
    for name in groups["reviewers"] + ("zhao2010-rftsc",):
        camp = get_campaign(name)
        # the controller states its own theorem (not the protocol's "no theorem" default)
        assert type(camp.block).settling_guarantee is not AbstractController.settling_guarantee, name
        assert camp.nominal_guarantee.theorem != "no theorem", name


@pytest.mark.slow
def test_ptsmc_campaign_settles_by_user_time_inside_admissible_set(tmp_path):
    camp = get_campaign("ptsmc2025-blf")
    df = run_verify(camp, tmp_path, progress=False).summary
    adm = df[df["bound_applicable"]]
    assert len(adm) > 0.7 * len(df)
    assert (adm["verdict"] == "ok").all() and (adm["settling"] <= adm["bound"]).all()
    assert df["dist_amplitude"].max() <= 3.0 + 1e-12 and df["dist_rate"].max() <= 30.0 + 1e-9
    out = df[~df["bound_applicable"]]
    assert out["bound_reason"].str.contains("admissible set").all()


@pytest.mark.slow
def test_rftsc_campaign_under_bounded_disturbances(tmp_path):
    df = run_verify(get_campaign("zhao2010-rftsc", runs=45, chunk_size=45), tmp_path, progress=False).summary
    assert df["bound_applicable"].all()
    assert (df["verdict"] == "ok").all(), df.loc[df["verdict"] != "ok", ["run", "settling", "bound", "explanation"]]


@pytest.mark.slow
def test_ftsm_sliding_settling_stays_bounded_up_to_1e6(tmp_path):
    camp = get_campaign("wang2024-ftsm-sliding", runs=13, chunk_size=13)
    df = run_verify(camp, tmp_path, progress=False).summary.sort_values("radius_index")
    assert (df["status"] == "ok").all()
    st = df["settling"].to_numpy()
    assert np.all(np.isfinite(st))
    # radii 10^(2/3) apart: the increments of the settling time shrink geometrically as the
    # radius grows to 1e6 x nominal (measured 4.64, 4.81, 4.91, 4.96, 4.98 s: +0.17, +0.10,
    # +0.05, +0.03), so it saturates (fixed time) well inside the 8 s horizon
    inc = np.diff(st[-5:])
    assert np.all(inc > 0) and np.all(inc[1:] < 0.75 * inc[:-1]) and inc[-1] < 0.05
    assert st[-1] + inc[-1] * 3 < camp.config.t1 - camp.config.t0  # geometric tail (ratio <= 0.75) bounded by 3 x last step


# ------------------------------------------------------------------ CLI: figure and kill / resume


@pytest.mark.slow
def test_cli_reviewers_figure(tmp_path):
    from timebound.cli import main

    rc = main(["verify", "reviewers", "--runs", "13", "--chunk-size", "13", "--out", str(tmp_path), "--no-progress"])
    # one verdict rule (issue 25): ptsmc2025-blf has runs outside its barrier set that fail
    # (status not ok: exit 1), wang2024-ftsm-sliding checks nothing (no closed-form T2: vacuous);
    # the group exits with the worst code, 1 (it exited 0 before)
    assert rc == 1
    blf = pd.read_parquet(tmp_path / "ptsmc2025-blf" / "summary.parquet")
    assert ((blf["verdict"] == "failed") == (~blf["bound_applicable"] & (blf["status"] != "ok"))).all()
    assert (pd.read_parquet(tmp_path / "wang2024-ftsm-sliding" / "summary.parquet")["verdict"] == "no_bound").all()
    assert (tmp_path / "settling_vs_x0.png").stat().st_size > 10_000
    for name in group_names()["reviewers"]:
        assert len(pd.read_parquet(tmp_path / name / "summary.parquet")) == 13


@pytest.mark.slow
def test_killed_verify_resumes_with_missing_chunks_only(tmp_path):
    """A real interruption: the CLI is killed (SIGKILL) once a few chunks are on disk; the
    rerun computes only the missing chunks, and its summary equals a one-go run byte for byte."""
    exe = [str(Path(sys.executable).parent / "timebound")]
    args = ["verify", "pd-double-integrator", "--runs", "1300", "--chunk-size", "65", "--no-progress"]
    env = dict(os.environ)
    killed = tmp_path / "killed"
    proc = subprocess.Popen(exe + args + ["--out", str(killed)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    chunks = killed / "pd-double-integrator" / "chunks"
    t0 = time.time()
    while time.time() - t0 < 240:
        if chunks.exists() and len(list(chunks.glob("chunk_*.parquet"))) >= 3:
            break
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = sorted(chunks.glob("chunk_*.parquet"))
    assert 3 <= len(done) < 20, len(done)
    assert not (killed / "pd-double-integrator" / "summary.parquet").exists()
    from timebound.verify import get_campaign as gc

    camp = gc("pd-double-integrator", runs=1300, chunk_size=65)
    resumed = run_verify(camp, killed / "pd-double-integrator", progress=False)
    assert len(resumed.chunks_reused) == len(done)
    assert sorted(resumed.chunks_reused + resumed.chunks_computed) == list(range(20))
    one_go = run_verify(camp, tmp_path / "one-go", progress=False)
    assert (killed / "pd-double-integrator" / "summary.parquet").read_bytes() == (tmp_path / "one-go" / "summary.parquet").read_bytes()
    pd.testing.assert_frame_equal(resumed.summary, one_go.summary, check_exact=True)


@pytest.mark.slow
def test_replay_of_a_signal_campaign_matches_its_row(tmp_path):
    from timebound.verify import replay_run

    camp = get_campaign("wang2024-ftsm-reaching", runs=13, chunk_size=13)
    df = run_verify(camp, tmp_path, progress=False).summary
    rep = replay_run(camp, 11, tmp_path, plot=False)
    row = df.loc[11]
    assert rep.seed == row["seed"]
    assert rep.settling == pytest.approx(row["settling"], abs=1e-12)
    assert rep.bound.bound[0] == pytest.approx(row["bound"], rel=1e-12)
    assert (tmp_path / "replay_11.nc").exists()


@pytest.mark.slow
def test_violation_causes_on_rftsc_exact_law_and_boundary_layer(tmp_path):
    """Band 1e-7 at dt = 1e-3: the unit-vector law (17) chatters in a residual that shrinks
    with the step (measured 1e-4 -> 1e-5 with dt/4), far above the band: a run that never
    settles is ``unresolved`` (the band is below what the step resolves, timebound.verify.resolution;
    measured: 3 of 4); one that settles after its bound shows the step resolves the band and
    stays a violation (measured: run 3 at 11.8 s, cause discretisation: dt/16 settles it at
    0.512 s <= 0.593 s). The boundary layer (25) with eps = 0.5 keeps its floor (a violation,
    regularisation, measured 1e-4 with dt/4 and dt/16)."""
    base = get_campaign("zhao2010-rftsc").spec
    exact = run_verify(get_campaign("zhao2010-rftsc", runs=4, chunk_size=4, band=1e-7), tmp_path / "exact", progress=False).summary
    never = ~np.isfinite(exact["settling"].to_numpy())
    assert never.any() and (~never).any()
    assert (exact.loc[never, "verdict"] == "unresolved").all(), exact[["verdict", "residual", "residual_fine"]].to_string()
    assert (exact.loc[never, "residual"] > 1e-7).all() and (exact.loc[never, "residual_order"] >= 0.5).all()
    assert all("band 1e-07 is below what the step resolves" in t for t in exact.loc[never, "resolution"])
    settled_late = exact[~never]
    assert (settled_late["verdict"] == "violation").all() and (settled_late["settling"] > settled_late["bound"]).all()
    assert set(settled_late["cause"]) <= {"discretisation", "not_established"}
    layer = get_campaign("zhao2010-rftsc", runs=4, chunk_size=4, band=1e-7, overrides={**base.overrides, "controller.params.eps": 0.5})
    df = run_verify(layer, tmp_path / "layer", progress=False).summary
    assert (df["verdict"] == "violation").all() and (df["cause"] == "regularisation").all(), df["explanation"].tolist()
    assert "eps=0.5" in df["explanation"].iloc[0] and "nor with dt/16" in df["explanation"].iloc[0]


def test_each_varying_run_states_its_own_bound():
    """zhao2010-rftsc samples a multisine per run: a run's recorded statement is the one its own
    guarantee gives when computed alone (a second path), not run 0's."""
    from timebound.verify import get_campaign

    camp = get_campaign("zhao2010-rftsc")
    samples = [camp.sample(k) for k in range(8)]  # run 5 has its own sup ||w|| (0.827, the others 0.849)
    x0s = np.stack([s.x0 for s in samples])
    together = camp.bounds_for(samples, x0s).reasons
    alone = [camp.bounds_for([s], s.x0[None]).reasons[0] for s in samples]
    assert list(together) == alone
    assert len(set(alone)) > 1  # the runs' sampled disturbance bounds differ


def test_a_campaign_registered_in_a_fresh_catalogue_is_gone_after():
    from timebound.verify.campaigns import CampaignCatalogue, campaign_names, register_campaign, use_campaign_catalogue

    base = get_campaign("zhao2010-ftsc").spec
    with use_campaign_catalogue(CampaignCatalogue()):
        register_campaign(base.with_(name="only-in-this-block"))
        assert "only-in-this-block" in campaign_names() and "zhao2010-ftsc" in campaign_names()
    assert "only-in-this-block" not in campaign_names()
