"""Reproduction of Wang et al. (2024) (paper id ``wang2024``; docs/papers/wang2024.md): the plant against
spec §3, the tip-force disturbance, the scenarios, the claims C1–C10 (fast subset by
default, the full protocol in a slow test) and the observer + controller, unchanged, on the
Feng–Yu–Man arm of zhao2010.

Numbers labelled RECON-SIM come from the spec's independent simulation of the same
reconstruction (a second implementation), not from the paper.
"""

from __future__ import annotations

import re

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from spec_vectors import SV
from timebound import metrics
from timebound.controllers import IntegralFTSM
from timebound.observers import FTDO
from timebound.papers.registry import run_paper
from timebound.papers.wang2024 import lumped_disturbance
from timebound.disturbances import TipForceDisturbance
from timebound.math import ratio
from timebound.plants import feng_yu_man_arm, vertical_arm
from timebound.scenarios import ScenarioError, load_scenario
from timebound.signals import SinusoidalDisturbance, Sinusoid
from timebound.sim import ClosedLoop, Result, SimConfig, simulate

HALF_PI = math.pi / 2


def paper_disturbance(arm):
    f = SinusoidalDisturbance([0.3, 0.3], 1.0, [0.0, HALF_PI])
    te = SinusoidalDisturbance([0.1, 0.1], 1.0, [0.0, HALF_PI])
    return TipForceDisturbance(arm, f, te)


# --- plant and disturbance (docs/papers/wang2024.md §3) -------------------------------------------------------
def test_vertical_arm_matches_spec_sanity_numbers():
    arm = vertical_arm()
    q = jnp.array([0.0, 0.14])
    assert np.asarray(arm.gravity(q)) == pytest.approx([7.632, 1.280], abs=5e-4)
    assert float(jnp.linalg.cond(arm.mass_matrix(q))) == pytest.approx(64.6, abs=0.05)
    assert (float(arm.lc1), float(arm.lc2), float(arm.g)) == (0.175, 0.155, 9.81)


def test_tip_jacobian_is_the_derivative_of_the_tip_position():
    arm = vertical_arm()

    def tip(q):
        return jnp.array([arm.l1 * jnp.cos(q[0]) + arm.l2 * jnp.cos(q[0] + q[1]),
                          arm.l1 * jnp.sin(q[0]) + arm.l2 * jnp.sin(q[0] + q[1])])

    for q in (jnp.array([0.3, -0.7]), jnp.array([-1.2, 2.1])):
        assert np.asarray(arm.tip_jacobian(q)) == pytest.approx(np.asarray(jax.jacfwd(tip)(q)), abs=1e-14)


def test_disturbance_is_minus_jacobian_transpose_force_plus_torque():
    arm = vertical_arm()
    dist = paper_disturbance(arm)
    t, q = 0.7, np.array([0.2, -0.4])
    x = jnp.array([*q, 0.1, 0.2])
    s1, c1, s12, c12 = math.sin(q[0]), math.cos(q[0]), math.sin(q.sum()), math.cos(q.sum())
    J = np.array([[-0.35 * s1 - 0.31 * s12, -0.31 * s12], [0.35 * c1 + 0.31 * c12, 0.31 * c12]])
    f = 0.3 * np.array([math.sin(t), math.cos(t)])
    te = 0.1 * np.array([math.sin(t), math.cos(t)])
    assert np.asarray(dist(t, x)) == pytest.approx(-(J.T @ f + te), abs=1e-14)
    M = np.asarray(arm.mass_matrix(jnp.asarray(q)))
    assert np.asarray(dist.lumped_acceleration(t, x)) == pytest.approx(-np.linalg.solve(M, J.T @ f + te), rel=1e-12)


def test_lumped_disturbance_peak_along_the_reference_matches_spec():
    """docs/papers/wang2024.md §3.3 (independent check): along the reference, max|varpi| = [7.01, 31.90] rad/s^2."""
    arm = vertical_arm()
    dist = paper_disturbance(arm)
    ts = jnp.linspace(0.0, 4 * math.pi * 2, 40001)

    def varpi(t):
        q = jnp.array([0.14 * jnp.sin(0.5 * t), 0.14 * jnp.cos(0.5 * t)])
        return dist.lumped_acceleration(t, jnp.concatenate([q, jnp.zeros(2)]))

    peak = np.max(np.abs(np.asarray(jax.vmap(varpi)(ts))), axis=0)
    assert peak == pytest.approx([7.01, 31.90], abs=0.01)


# --- scenarios ---------------------------------------------------------------------------------
def test_scenarios_flag_every_reconstructed_value():
    scen = load_scenario("wang2024/tracking")
    tags = {f.item: f.tag for f in scen.flags}
    assert tags["plant.params.lc1, lc2"] == "RECONSTRUCTED"
    assert tags["plant.params.g"] == "RECONSTRUCTED"
    assert tags["initial_state (main figures)"] == "RECONSTRUCTED"
    assert [c.id for c in scen.claims] == [f"C{i}" for i in range(1, 11)]
    assert {c.id for c in scen.claims if c.expect == "not_reproducible"} == {"C3", "C5"}
    assert scen.case_names() == ["ic1", "ic2", "ic3"]
    ics = [scen.case(c).initial_state for c in scen.case_names()]
    assert ics == [[0.05, 0.1, 0.0, 0.0], [0.1, 0.2, 0.0, 0.0], [0.14, 0.0, 0.0, 0.0]]
    system, _, _ = scen.case("ic1").build()
    assert float(system.controller.r_low) == 7 / 9 and float(system.controller.p_high) == 5 / 3
    assert any(f.tag == "RECONSTRUCTED" and "placeholder" in f.note for f in load_scenario("wang2024/ref30_placeholder").flags)


def test_ratio_strings_and_bad_values():
    assert ratio("7/9") == 7 / 9 and ratio(1.5) == 1.5
    with pytest.raises(ValueError, match="7/x"):
        ratio("7/x")
    scen = load_scenario("wang2024/tracking")
    data = scen.model_dump()
    data["controller"]["params"]["r_low"] = "9/7"
    from timebound.scenarios import parse_scenario

    with pytest.raises(ScenarioError, match="r_low"):
        parse_scenario(data).build()


# --- the claims ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fast_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("wang2024_fast")
    return run_paper("wang2024", out, fast=True), out


def _metric(report, run, controller, col):
    df = report.metrics
    return float(df[(df.run == run) & (df.controller == controller)][col].iloc[0])


def test_fast_reproduction_claims(fast_report):
    """C1, C2, C4, C8, C9, C10 pass with the spec's tolerances, and their numbers agree with
    the spec's RECON-SIM values; C3 and C5 are reported as not reproducible."""
    report, out = fast_report
    verdicts = {c.id: c.verdict for c in report.claims}
    assert set(verdicts) == {f"C{i}" for i in range(1, 11)}
    for cid in ("C1", "C2", "C4", "C8", "C9", "C10"):
        assert verdicts[cid] == "pass", (cid, next(c.measured for c in report.claims if c.id == cid))
    assert verdicts["C3"] == verdicts["C5"] == "not_reproducible"
    assert not report.regressions
    # C2 (RECON-SIM 0.72, 1.08, 1.64 s) and C9 (RECON-SIM 0.72, 1.04, 1.22 s)
    main = ("ic1 (main)", "proposed")
    assert _metric(report, *main, "t_c(0.01)") == pytest.approx(0.719, abs=2e-3)
    assert _metric(report, *main, "t_c(0.001)") == pytest.approx(1.081, abs=2e-3)
    assert _metric(report, *main, "t_c(0.0002)") == pytest.approx(1.642, abs=2e-3)
    tcs = [_metric(report, f"{c} (dt=0.001)", "proposed", "t_c(0.01)") for c in ("ic1", "ic2", "ic3")]
    assert tcs == pytest.approx([0.72, 1.04, 1.22], abs=0.01)
    assert max(tcs) <= 1.5 and max(tcs) - min(tcs) <= 0.7
    # C4 (RECON-SIM 9.4e-6 and 1.5e-4 rad) and C1
    e1 = _metric(report, *main, "max|e1_1| [5,end]")
    e2 = _metric(report, *main, "max|e1_2| [5,end]")
    assert (e1, e2) == pytest.approx((9.4e-6, 1.5e-4), rel=0.03)
    assert 3e-5 <= max(e1, e2) <= 3e-4
    assert max(_metric(report, "ic1 (main)", "ref30 placeholder", f"max|e1_{j}| [5,end]") for j in (1, 2)) < 1e-3
    # C8 (RECON-SIM 0.12 and 0.65 rad/s^2, about 2 %)
    rel = [_metric(report, *main, f"FTDO rel err_{j}") for j in (1, 2)]
    assert max(rel) <= 0.05
    assert _metric(report, *main, "FTDO err_2 t>2") == pytest.approx(0.65, abs=0.05)
    # C10 (RECON-SIM law (28): 0.078, 0.101, 0.111 s) below T1 = 0.3188 s
    reach = [_metric(report, f"reaching law28_s{s}", "proposed", "t_reach(|S|<1e-6)") for s in ("0.1", "1", "10")]
    assert reach == pytest.approx([0.078, 0.101, 0.111], abs=2e-3)
    quad = [_metric(report, f"reaching law28_s{s}", "proposed", "t_reach quadrature") for s in ("0.1", "1", "10")]
    assert reach == pytest.approx(quad, abs=3e-4)
    assert max(reach) <= 0.3188
    # C10, sliding phase (docs/papers/wang2024.md §6.1, RECON-SIM: 1.5 s at |e(0)| = 0.14, 5.31 s at 1e6): it saturates
    slide = {r: _metric(report, f"sliding phase |e(0)|={r}", "proposed", "t_slide(1e-2)") for r in ("0.14", "100", "1e+06")}
    assert slide["0.14"] < slide["100"] < slide["1e+06"] == pytest.approx(5.3, abs=0.1)
    # outputs
    assert (out / "report.md").is_file() and (out / "claims.csv").is_file()
    assert {p.name for p in report.figures} >= {f"fig{i}_{n}.png" for i, n in
                                                 ((2, "tracking"), (3, "disturbance"), (4, "errors"), (5, "torques"), (6, "surface"), (7, "initial_states"))}
    res = Result.load(out / "proposed_ic1.nc")
    assert res["varpi"].shape == res["varpi_hat"].shape == (res.time.size, 2)


def test_fast_reproduction_reports_the_placeholder_comparison(fast_report):
    """C3 (docs/papers/wang2024.md §11): against the [30] placeholder the reconstruction's own
    simulation gives 1 - t_prop/t_30 = -5.7 and (t_30 - t_prop)/t_prop = -0.85, from
    t_c(1e-2) = 0.719 s (proposed) and 0.107 s (placeholder, §10).

    Tolerances: t_c is a last exit from a band, resolved to the 1 ms step of the fast run, and
    the printed times carry +-0.5 ms rounding, so |dt_30| <= 1.5 ms. Since
    d(1 - t_p/t_30)/dt_30 = t_p/t_30^2 = 63 1/s, that is +-0.1 on the first ratio, plus 0.05 for
    the printed -5.7 (two digits): abs 0.15. The second ratio moves by dt_30/t_p = 0.002, plus
    0.005 printed rounding: abs 0.01."""
    report, _ = fast_report
    v = SV["wang2024"]["C3_placeholder_ratios"]
    tp = _metric(report, "ic1 (main)", "proposed", "t_c(0.01)")
    t30 = _metric(report, "ic1 (main)", "ref30 placeholder", "t_c(0.01)")
    assert t30 == pytest.approx(v["t_c_placeholder"], abs=1.5e-3)
    r1, r2 = 1 - tp / t30, (t30 - tp) / tp
    assert r1 == pytest.approx(v["one_minus_tprop_over_t30"], abs=0.15)
    assert r2 == pytest.approx(v["t30_minus_tprop_over_tprop"], abs=0.01)
    c3 = next(c for c in report.claims if c.id == "C3")
    assert "placeholder" in c3.measured
    shown = [float(x) for x in re.findall(r"=\s*(-?\d+\.\d+)(?!\s*s)", c3.measured)]
    assert any(abs(x - r1) <= 5e-4 for x in shown) and any(abs(x - r2) <= 5e-4 for x in shown), c3.measured


# --- the same observer and controller on the Feng-Yu-Man arm (zhao2010) ------------------------
def test_observer_and_controller_track_on_the_feng_yu_man_arm():
    arm = feng_yu_man_arm()  # zhao2010's arm, printed gravity form
    scen = load_scenario("wang2024/tracking")
    cp = dict(scen.controller.params)
    op = dict(scen.observer.params)
    ctrl = IntegralFTSM(arm, cp["alpha1"], cp["alpha2"], cp["beta1"], cp["beta2"], ratio(cp["r_low"]), ratio(cp["r_high"]),
                        cp["k1"], ratio(cp["p_high"]), cp["k2"], ratio(cp["p_low"]), cp["k3"], cp["k4"], cp["lambda3"])
    obs = FTDO(arm, op["mu1"], op["mu2"], op["mu3"], op["mu4"], op["lambda1"], op["lambda2"], op["lambda3"])
    ref = Sinusoid([0.14, 0.14], 0.5, [0.0, HALF_PI])
    system = ClosedLoop(arm, ctrl, ref, observer=obs, disturbance=paper_disturbance(arm))
    res = simulate(system, np.array([0.05, 0.1, 0.0, 0.0]), SimConfig(t1=8.0, dt=1e-3, mode="continuous", bands=(1e-2,)))
    assert res.ok
    assert float(np.max(res.settling_online[0])) <= 1.5
    assert np.all(metrics.max_abs(res.time, res["e"], 4.0) < 1e-3)
    # the FTDO residual meets its practical bound sup|varpi'| / kappa_min on this arm too
    varpi = lumped_disturbance(system, res)
    m = res.time > 1.0
    rate = np.max(np.abs(np.diff(varpi[m], axis=0) / np.diff(res.time[m])[:, None]), axis=0)
    err = metrics.max_abs(res.time, res["varpi_hat"] - varpi, 2.0)
    assert np.all(err <= obs.practical_error_bound(rate))


# --- the full protocol (dt = 1e-4, 40 s) ----------------------------------------------------------
@pytest.mark.slow
def test_full_reproduction_matches_recon_sim(tmp_path):
    report = run_paper("wang2024", tmp_path, fast=False)
    verdicts = {c.id: c.verdict for c in report.claims}
    for cid in ("C1", "C2", "C4", "C6", "C7", "C8", "C9", "C10"):
        assert verdicts[cid] == "pass", cid
    main, cmp_ = ("ic1 (main)", "proposed"), ("ic1 (main)", "ref30 placeholder")
    assert _metric(report, *main, "dt") == 1e-4
    # docs/papers/wang2024.md §10: max|e1| on [5, 40] s = 9.4e-6 / 1.5e-4; comparator 2.3e-6 / 2.4e-6 rad
    assert [_metric(report, *main, f"max|e1_{j}| [5,end]") for j in (1, 2)] == pytest.approx([9.43e-6, 1.50e-4], rel=0.02)
    assert [_metric(report, *cmp_, f"max|e1_{j}| [5,end]") for j in (1, 2)] == pytest.approx([2.3e-6, 2.4e-6], rel=0.06)
    # C5 (RMS on [5, 40] s): proposed 5.9e-6 / 9.5e-5, comparator 7.5e-7 / 6.0e-7 rad
    assert [_metric(report, *main, f"rms e1_{j} [5,end]") for j in (1, 2)] == pytest.approx([5.9e-6, 9.5e-5], rel=0.03)
    # C6: max|tau'| 0.38 / 0.25 against 6.9e3 / 1.8e3 N m/s at dt = 1e-4
    assert [_metric(report, *main, f"max|tau'_{j}| t>2") for j in (1, 2)] == pytest.approx([0.383, 0.251], rel=0.03)
    assert [_metric(report, *cmp_, f"max|tau'_{j}| t>2") for j in (1, 2)] == pytest.approx([6.9e3, 1.8e3], rel=0.05)
    # C7: TV(S) on [2, 40] s 0.021 / 0.171 against 4.1 / 8.4
    assert [_metric(report, *main, f"TV(S_{j}) [2,end]") for j in (1, 2)] == pytest.approx([0.021, 0.171], rel=0.05)
    assert [_metric(report, *cmp_, f"TV(S_{j}) [2,end]") for j in (1, 2)] == pytest.approx([4.1, 8.4], rel=0.1)
    # C10 sliding phase, 24 directions per radius: docs/papers/wang2024.md §6.1 gives 1.5, 2.8, 4.2, 4.9, 5.25, 5.31 s
    slide = [_metric(report, f"sliding phase |e(0)|={r}", "proposed", "t_slide(1e-2)") for r in ("0.14", "1", "10", "100", "10000", "1e+06")]
    assert slide == pytest.approx([1.5, 2.8, 4.2, 4.9, 5.25, 5.31], abs=0.06)
    # Fig. 7 at the spec's dt = 1e-4 (C9, RECON-SIM 0.72, 1.04, 1.22 s); IC 1 is the main run
    tcs = [_metric(report, f"{c} (dt=0.0001)", "proposed", "t_c(0.01)") for c in ("ic1", "ic2", "ic3")]
    assert tcs == pytest.approx([0.72, 1.04, 1.22], abs=0.01)
    assert _metric(report, "ic2 (dt=0.0001)", "ref30 placeholder", "dt") == 1e-4
