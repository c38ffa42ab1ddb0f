"""Reproduction of ptsmc2025 (IJARS 2025; docs/papers/ptsmc2025.md): predefined-time PTNDO + BLF sliding-mode
tracking on the linear motor (Example A) and the two-link arm (Example B).

Default run: scenario files (claims P1–P10 once, every value flagged), the plants against
the spec's formulas, the seeded noise, the actuator fault in the loop, and a fast subset of
the reproduction (Example A cases 1–3 on t <= 0.6 s: settling times and control peaks of
the spec's RECON-SIM table). Slow: the full ``reproduce`` with every claim's verdict and its
numbers, the >= 1000-state P7 batch, the barrier-edge runs of docs/papers/ptsmc2025.md §5 and very large
initial errors.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from spec_vectors import citation_record
from timebound.actuators import ActuatorFault
from timebound.controllers.predefined import PredefinedTimeBLFController
from timebound.observers.ptndo import PTNDO
from timebound.papers import get_paper
from timebound.papers import ptsmc2025 as P
from timebound.plants.linear_motor import LinearMotor, pmlm_stage
from timebound.scenarios import load_scenario
from timebound.signals import HeldGaussianNoise

CLAIMS = [f"P{i}" for i in range(1, 11)]


def test_scenario_files_carry_every_claim_once_and_flag_the_reconstructions():
    ids = []
    for f in ("example_a", "example_b"):
        scen = load_scenario(f"ptsmc2025/{f}")
        assert scen.paper == "ptsmc2025" and scen.equations
        for field in citation_record("ptsmc2025"):  # year and DOI (docs/papers/ptsmc2025.md)
            assert field in scen.citation, (f, field)
        ids += [c.id for c in scen.claims]
        assert scen.flags and all(fl.tag in ("RECONSTRUCTED", "DEVIATION") for fl in scen.flags)
    assert sorted(ids, key=lambda s: int(s[1:])) == CLAIMS
    assert load_scenario("ptsmc2025/example_a").case_names() == ["case1", "case2", "case3"]
    assert load_scenario("ptsmc2025/example_b").case_names() == ["case1", "case2"]
    paper = get_paper("ptsmc2025")
    assert paper.id == "ptsmc2025" and all(field in paper.citation for field in citation_record("ptsmc2025"))
    with pytest.raises(KeyError, match="'ptsmc2025'"):  # get_paper raises for an unknown id, naming the known ones
        get_paper("ptsmc2024")


def test_every_case_builds_with_the_spec_parameters():
    ref_s0 = {"example_a": [2.83], "example_b": [2.04, -3.83]}  # docs/papers/ptsmc2025.md §6: s(0) < k_b = 5
    for f in ("example_a", "example_b"):
        scen = load_scenario(f"ptsmc2025/{f}")
        for case in scen.case_names():
            system, x0, cfg = scen.case(case).build()
            ctrl, obs = system.controller, system.observer
            assert isinstance(ctrl, PredefinedTimeBLFController) and isinstance(obs, PTNDO)
            assert (float(obs.T_o), ctrl.T_c, ctrl.surface.T_s) == (0.5, 0.5, 1.0)
            assert obs.variant == "layer" and cfg.dt == 5e-5 and cfg.t1 == 10.0 and cfg.mode == "continuous"
            ref0 = system.reference.derivatives(jnp.asarray(0.0), 2)
            s0 = np.asarray(ctrl.sliding_variable(jnp.asarray(x0), ref0))
            np.testing.assert_allclose(s0, ref_s0[f], atol=5e-3)
            assert np.all(ctrl.admissible(s0))
            assert isinstance(system.actuator, ActuatorFault)
    a3, _, _ = load_scenario("ptsmc2025/example_a").case("case3").build()
    assert float(a3.plant.mass) == 2.6 and float(a3.actuator.effectiveness[0]) == 0.8 and float(a3.actuator.t_fault) == 4.0
    b1, _, _ = load_scenario("ptsmc2025/example_b").case("case1").build()
    np.testing.assert_allclose(np.asarray(b1.actuator.effectiveness), [0.75, 0.85])
    assert float(b1.controller.model.m1) == pytest.approx(0.4) and float(b1.plant.m2) == pytest.approx(1.5)


def test_linear_motor_against_its_equation():
    m = pmlm_stage(mass=2.6, viscous=13.0, coulomb=7.5)
    x, v, u = 0.013, -0.004, 3.0
    acc = float(m.forward_dynamics(jnp.array([x]), jnp.array([v]), jnp.array([u]))[0])
    expect = (u - 13.0 * v - 7.5 * math.tanh(v / 0.01) + 2.0 * math.sin(2 * math.pi * x / 0.06)) / 2.6
    assert acc == pytest.approx(expect, rel=1e-13)
    assert float(m.inverse_dynamics(jnp.array([x]), jnp.array([v]), jnp.array([acc]))[0]) == pytest.approx(u, rel=1e-12)
    with pytest.raises(ValueError, match="mass"):
        LinearMotor(0.0)


def test_two_link_arm_against_the_spec_formulas():
    arm, _, _ = load_scenario("ptsmc2025/example_b").case("case1").build()
    plant = arm.plant
    q, qd = jnp.array([0.3, -0.7]), jnp.array([0.4, 1.1])
    m1, m2, r1, r2, J, g = 0.5, 1.5, 1.0, 0.8, 5.0, 9.8
    c2, s2 = math.cos(-0.7), math.sin(-0.7)
    M = np.array([[(m1 + m2) * r1**2 + m2 * r2**2 + 2 * m2 * r1 * r2 * c2 + J, m2 * r2**2 + m2 * r1 * r2 * c2],
                  [m2 * r2**2 + m2 * r1 * r2 * c2, m2 * r2**2 + J]])
    Cqd = np.array([-m2 * r1 * r2 * s2 * (2 * 0.4 * 1.1 + 1.1**2), m2 * r1 * r2 * s2 * 0.4**2])
    G = np.array([(m1 + m2) * r1 * g * math.cos(0.3) + m2 * r2 * g * math.cos(0.3 - 0.7), m2 * r2 * g * math.cos(0.3 - 0.7)])
    np.testing.assert_allclose(np.asarray(plant.mass_matrix(q)), M, rtol=1e-13)
    np.testing.assert_allclose(np.asarray(plant.coriolis_matrix(q, qd) @ qd), Cqd, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(plant.gravity(q)), G, rtol=1e-13)


def test_held_noise_is_seeded_held_and_standard_normal():
    a = HeldGaussianNoise(jax.random.PRNGKey(3), 1.0, 0.01, 10.0, n=2)
    b = HeldGaussianNoise(jax.random.PRNGKey(3), 1.0, 0.01, 10.0, n=2)
    c = HeldGaussianNoise(jax.random.PRNGKey(4), 1.0, 0.01, 10.0, n=2)
    x = jnp.zeros(4)
    np.testing.assert_array_equal(np.asarray(a.table), np.asarray(b.table))
    assert not np.array_equal(np.asarray(a.table), np.asarray(c.table))
    # constant over each 10 ms interval, new value at the next
    assert np.array_equal(np.asarray(a(jnp.asarray(0.0301), x)), np.asarray(a(jnp.asarray(0.0399), x)))
    assert not np.array_equal(np.asarray(a(jnp.asarray(0.0399), x)), np.asarray(a(jnp.asarray(0.0401), x)))
    tab = np.asarray(a.table)
    assert tab.shape == (1001, 2)
    assert abs(tab.mean()) < 4 / math.sqrt(tab.size) and abs(tab.std() - 1.0) < 0.05
    with pytest.raises(ValueError, match="hold"):
        HeldGaussianNoise(jax.random.PRNGKey(0), 1.0, 0.0, 1.0)


def test_fast_subset_of_the_reproduction():
    # Example A cases 1-3 on t <= 0.6 s at dt = 1e-4 s (one batched compile). docs/papers/ptsmc2025.md §7
    # RECON-SIM (dt = 5e-5): |e| < 0.02 for good at 0.32 s, < 1e-3 at 0.42 s in every case;
    # max|u| 56.7 / 74.0 / 74.8 N (the case-3 peak depends on the noise realisation, which
    # the spec does not give). P5 pass rule: <= T_o + T_c + T_s = 2 s.
    runs = P.run_cases("ptsmc2025/example_a", dt=1e-4, t1=0.6)
    rows = {n: P.case_metrics(r) for n, r in runs.items()}
    for n, m in rows.items():
        assert m["status"] == "ok"
        assert m["settle_0.02"] == pytest.approx(0.32, abs=0.01) and m["settle_0.02"] <= 2.0
        assert m["settle_1e-3"] == pytest.approx(0.42, abs=0.01)
        assert m["max_s_over_kb"] < 1 and m["barrier_guard_hits"] == 0
    assert rows["case1"]["u_peak"] == pytest.approx(56.7, rel=3e-3)
    assert rows["case2"]["u_peak"] == pytest.approx(74.0, rel=3e-3)
    assert rows["case3"]["u_peak"] == pytest.approx(74.8, rel=0.02)
    # the fault has not started (t < 4 s) and the applied control equals the command
    r3 = runs["case3"].result
    np.testing.assert_array_equal(r3["u_applied"], r3["u"])


# --------------------------------------------------------------------------- slow
@pytest.fixture(scope="module")
def full_report(tmp_path_factory):
    from timebound.papers import run_paper

    out = tmp_path_factory.mktemp("ptsmc2025")
    return run_paper("ptsmc2025", out), out  # the report (claims with verdicts), as `timebound reproduce` writes it


@pytest.mark.slow
def test_full_reproduction_claims(full_report):
    report, out = full_report
    verdicts = {c.id: c.verdict for c in report.claims}
    assert set(verdicts) == set(CLAIMS)
    # every claim of docs/papers/ptsmc2025.md §9 holds in the reconstruction (P8 is weak: the bound is very conservative)
    assert all(v == "pass" for v in verdicts.values()), verdicts
    figs = {p.stem for p in report.figures}
    for k in range(2, 18):
        assert any(s.startswith(f"fig{k:02d}_") for s in figs), k
    assert len(list(out.glob("*.nc"))) == 5
    m = report.metrics.set_index(["example", "case"])
    # docs/papers/ptsmc2025.md §7/§8 RECON-SIM tables (dt = 5e-5 s)
    for case in ("case1", "case2", "case3"):
        assert m.loc[("A", case), "settle_0.02"] == pytest.approx(0.32, abs=0.01)
        assert m.loc[("A", case), "max_e_after_2s"] < 1e-6
    # per-step sup |D~| in case 2 sits at the 3 s load step, where D jumps by 2 N / 2.6 kg = 0.769
    # m/s^2 and the continuous estimate cannot follow within a step: bounded by the jump plus the
    # pre-step error. (The spec's 0.58 depends on where its grid falls relative to the step;
    # here t = 3 s is a grid point and the full jump is seen: 0.734.)
    assert 0.5 < m.loc[("A", "case2"), "D_tilde_sup_step"] <= 2.0 / 2.6 + 0.03
    for case in ("case1", "case2"):
        assert m.loc[("B", case), "settle_0.02"] == pytest.approx(0.353, abs=0.005)
        assert m.loc[("B", case), "max_e_after_2s"] < 1e-6
        # spec: 155 / 156 N m from its 1 ms log; u_peak here is the exact peak over every tick
        # (the 1 ms samples of the same run give 155.0 / 154.6 N m)
        assert m.loc[("B", case), "u_peak"] == pytest.approx(155.5, rel=0.015)


@pytest.mark.slow
def test_P7_batch_of_1000_admissible_initial_states():
    x0s = P.sample_admissible_states(1000, k_b=20.0, case="case3")
    df = P.sweep_initial_positions(x0s[:, 0], v0_values=x0s[:, 1], case="case3", k_b=20.0, dt=1e-4, t1=2.5, chunk_size=250)
    assert len(df) == 1000 and df.admissible.all() and (df.status == "ok").all()
    assert np.abs(df.s0).max() < 0.999 * 20.0 and np.abs(df.s0).max() > 0.99 * 20.0  # reaches the barrier's edge
    assert (df.settle_eps <= 2.0).all(), df.settle_eps.max()  # T_o + T_c + T_s
    assert (df.max_s_over_kb < 1).all() and (df.barrier_guard_hits == 0).all()
    assert (df.max_e_after_2s < 0.02).all()


@pytest.mark.slow
def test_barrier_edge_runs_match_the_spec():
    # docs/papers/ptsmc2025.md §5: |s| never exceeds |s(0)|, settling 0.317-0.415 s, peak |u| 69, 74, 72, 95,
    # 194, 994, 9994 N for r = 0.5 ... 0.99999 (k_b = 5, dt = 5e-5 s)
    df = P.barrier_edge_runs()
    assert (df.max_s_over_s0 <= 1 + 1e-12).all() and (df.max_s_over_kb < 1).all()
    assert df["settle_0.02"].between(0.31, 0.42).all()
    np.testing.assert_allclose(df.u_peak, [69, 74, 72, 95, 194, 994, 9994], rtol=0.01)


@pytest.mark.slow
def test_very_large_initial_errors_settle_within_the_predefined_time():
    df = P.large_initial_conditions((10.0, -100.0, 1000.0, -1e4))
    assert (df.status == "ok").all()
    assert (df.settle_eps <= df.bound_ideal).all() and (df.bound_ideal < df.bound_predefined).all()
    assert (df.bound_predefined == 2.0).all() and (df.max_s_over_kb < 1).all()


def test_measurement_noise_from_a_key_through_the_scenario():
    # the seeded held noise also serves as measurement noise (sensor "noisy"): y = x + n(t)
    scen = load_scenario("ptsmc2025/example_a").case("case1").with_overrides({
        "sensor": {"type": "noisy", "params": {"noise": {"type": "held_gaussian_noise",
                                                          "params": {"seed": 11, "std": [1e-4, 1e-3], "hold": 1e-3, "t_max": 10.0, "n": 2}}}}})
    system, x0, _ = scen.build()
    ref = HeldGaussianNoise(jax.random.PRNGKey(11), [1e-4, 1e-3], 1e-3, 10.0, n=2)
    t = jnp.asarray(0.0425)
    np.testing.assert_array_equal(np.asarray(system.sensor(t, jnp.asarray(x0))), np.asarray(x0) + np.asarray(ref(t, x0)))


@pytest.mark.slow
def test_P1_observer_time_in_the_closed_loop():
    # docs/papers/ptsmc2025.md §9 P1: Example A case 2, sigma(0) in {2, 20}, k_b = 50, t < 3 s, every step:
    # last time |D - D_hat| > 0.05 <= T_o = 0.5 s (independent check 0.21 / 0.19 s), max|s| < k_b
    rows = P.observer_settling(dt=5e-5)
    for r, expect in zip(rows, (0.21, 0.19)):
        assert r["status"] == "ok" and r["max_s_over_kb"] < 1
        assert r["t_obs"] <= r["bound_T_o"] == 0.5
        assert r["t_obs"] == pytest.approx(expect, abs=0.01)
