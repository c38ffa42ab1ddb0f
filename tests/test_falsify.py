"""timebound falsify on the known-answer suite: planted violations whose location is known in
closed form, a fixed-time bound that holds, resume/replay, the executors, and the
statistical statement (Clopper-Pearson against scipy.stats.binomtest and closed forms)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import scipy.stats

from timebound.guarantee import Guarantee, Hypothesis
from timebound.verify import VerifyError
from timebound.verify.falsify import FalsifySettings, SearchSpace, replay_candidate, run_falsify, score_table
from timebound.verify.known_answer import get_known_answer, power_law_settling
from timebound.verify.runner import chunk_path
from timebound.verify.stats import clopper_pearson, violation_statement, zero_violation_bound

BAND = 1e-3


@pytest.fixture(scope="module")
def corner2():
    return get_known_answer("corner-2d").build()


@pytest.fixture(scope="module")
def corner4():
    return get_known_answer("corner-4d").build()


# ------------------------------------------------------------------ statistics


@pytest.mark.parametrize("k,n", [(1, 10), (3, 100), (17, 1000), (50, 50), (0, 200), (199, 200)])
@pytest.mark.parametrize("delta", [0.01, 0.05])
def test_clopper_pearson_matches_binomtest(k, n, delta):
    lo, hi = clopper_pearson(k, n, delta)
    ci = scipy.stats.binomtest(k, n).proportion_ci(confidence_level=1 - delta, method="exact")
    assert lo == pytest.approx(ci.low, rel=1e-9, abs=1e-15) and hi == pytest.approx(ci.high, rel=1e-9)


def test_clopper_pearson_closed_forms():
    # k = 0: upper limit solves (1 - p)^n = delta/2; k = n: lower limit solves p^n = delta/2
    n, d = 40, 0.01
    assert clopper_pearson(0, n, d) == (0.0, pytest.approx(1 - (d / 2) ** (1 / n), rel=1e-12))
    assert clopper_pearson(n, n, d) == (pytest.approx((d / 2) ** (1 / n), rel=1e-12), 1.0)
    # k = 1, n = 2: the upper limit solves P(X <= 1) = 1 - p^2 = d/2, the lower P(X >= 1) = 1 - (1 - p)^2 = d/2
    lo, hi = clopper_pearson(1, 2, d)
    assert hi == pytest.approx(math.sqrt(1 - d / 2), rel=1e-12)
    assert lo == pytest.approx(1 - math.sqrt(1 - d / 2), rel=1e-12)


def test_zero_violation_bound_is_the_relaxed_exact_bound():
    for n in (10, 1000, 10**6):
        b = zero_violation_bound(n, 0.01)
        assert b == pytest.approx(math.log(100) / n, rel=1e-15)
        assert (1 - b) ** n <= 0.01  # at p = bound, 0 violations in n runs has probability <= delta
        assert b >= 1 - 0.01 ** (1 / n)  # never below the exact one-sided limit
    st = violation_statement(1000, 0, "the box", 0.01)
    assert "4.61e-03" in st.text() or "0.00461" in st.text()
    assert "the box" in st.text() and "99 %" in st.text()
    for bad in [(0, 0, 0.01), (10, 11, 0.01), (10, 1, 1.5)]:
        with pytest.raises(ValueError, match="n = 0|k = 11|delta = 1.5"):
            violation_statement(bad[0], bad[1], "x", bad[2])


def test_verify_report_has_the_statistical_line(tmp_path):
    from timebound.verify import run_verify

    camp = get_known_answer("corner-1d").build()
    camp = type(camp)(camp.spec.with_(runs=60, chunk_size=60, explain_max=0), camp.base_system, camp.nominal_x0, camp.config)
    out = run_verify(camp, tmp_path, progress=False)
    k = int((out.summary["verdict"] == "violation").sum())
    text = (tmp_path / "report.md").read_text()
    # the planted corner |x0| > 0.97 is 3 % of the box: k of 60 runs, exact interval from scipy
    ci = scipy.stats.binomtest(k, 60).proportion_ci(confidence_level=0.99, method="exact")
    if k:
        assert f"[{ci.low:.3g}, {ci.high:.3g}]" in text
    else:
        assert f"{math.log(100) / 60:.3g}" in text
    assert "verify's sampling distribution of campaign 'corner-1d'" in text and "uniform in the box" in text
    # the violations are exactly the runs in the planted corner (closed form, up to one tick)
    x0 = out.summary[["x0_0"]].to_numpy()
    T = power_law_settling(x0, BAND, 1.0, 0.5)
    claim = float(power_law_settling([[0.97]], BAND, 1.0, 0.5)[0])
    viol = out.summary["verdict"].eq("violation").to_numpy()
    assert np.all(T[viol] > claim - 2e-3) and np.all(T[~viol] <= claim + 2e-3)


# ------------------------------------------------------------------ the guarantee a claim skips


def test_guarantee_assuming_drops_only_the_named_hypotheses():
    h1 = Hypothesis.check("(A3) covers the model error", False, "rho = 1.5 > 1.04", 3)
    h2 = Hypothesis.check("set-point", [True, False, True], "ok", 3)
    g = Guarantee.evaluate([1.0, 2.0, 3.0], [h1, h2], signal="e", theorem="T2")
    assert not g.applicable.any() and np.all(np.isinf(g.bound))
    a = g.assuming(["(A3)"])
    np.testing.assert_array_equal(a.applicable, [True, False, True])
    np.testing.assert_array_equal(a.bound, [1.0, np.inf, 3.0])
    assert a.select([2]).assuming(["(A3)"]).bound[0] == 3.0
    assert Guarantee.concatenate([g, g]).assuming(["(A3)"]).bound.tolist() == [1.0, np.inf, 3.0] * 2
    with pytest.raises(ValueError, match="assume = 'eta > L'"):
        g.assuming(["eta > L"])


# ------------------------------------------------------------------ the search space and score


def test_space_decodes_to_verify_geometry_and_the_score_is_settling_over_bound(corner2):
    space = SearchSpace(corner2)
    assert space.names == ("x0[0]", "x0[1]") and space.dim == 2
    s = space.sample([0.0, 1.0], 7, 11)
    np.testing.assert_array_equal(s.x0, [-1.0, 1.0])
    assert (s.run, s.seed) == (7, 11)
    from timebound.verify.falsify import CandidateBatch

    U = np.array([[0.5, 1.0], [1.0, 1.0], [0.9, 0.2], [0.0, 0.75]])
    cand = CandidateBatch(corner2, [space.sample(u, i, i) for i, u in enumerate(U)])
    df = cand.run_chunk(0)
    x0 = 2 * U - 1
    T = power_law_settling(x0, BAND, 1.0, 0.5)
    np.testing.assert_allclose(df["settling"], T, atol=2e-3)  # closed form, to the 1 ms tick
    claim = float(power_law_settling([[0.97, 0.97]], BAND, 1.0, 0.5)[0])
    np.testing.assert_allclose(score_table(corner2, df), df["settling"] / claim, rtol=1e-12)
    assert df["verdict"].tolist() == ["ok", "violation", "ok", "ok"]  # only the corner (1, 1) is beyond 0.97 sqrt 2


def test_space_of_multisine_and_gains_respects_the_campaign_bounds(corner2):
    spec = corner2.spec.with_(
        initial={"kind": "log_radii", "components": "full", "radius_min": 0.1, "radius_max": 10.0, "relative": False},
        disturbance={"kind": "multisine", "amplitude": 0.6, "rate": 6.0, "n_tones": 4, "omega_min": 0.2, "omega_max": 20.0},
        gains=[{"path": "controller.k1", "low": 0.5, "high": 2.0}],
    )
    camp = type(corner2)(spec, corner2.base_system, corner2.nominal_x0, corner2.config)
    space = SearchSpace(camp)
    assert space.names[:3] == ("radius", "direction[0]", "direction[1]") and space.names[-1] == "gain:controller.k1"
    assert sum(n.startswith("omega") for n in space.names) == 2 * 4 and space.dim == 3 + 3 * 8 + 1
    f = [space.sample(u, 0, 0).gain_factors[0] for u in ([0.0] * space.dim, [1.0] * space.dim, [0.5] * space.dim)]
    np.testing.assert_allclose(f, [0.5, 2.0, 1.0], rtol=1e-12)  # log-uniform: the centre is the geometric mean
    rng = np.random.default_rng(3)
    for u in rng.uniform(0, 1, (20, space.dim)):
        s = space.sample(u, 0, 0)
        d = s.disturbance
        amp = np.abs(d["amplitudes"]).sum(1)
        rate = (np.abs(d["amplitudes"]) * d["omegas"]).sum(1)
        assert np.all(amp <= 0.6 * (1 + 1e-12)) and np.all(rate <= 6.0 * (1 + 1e-12))
        assert np.all(np.isclose(amp, 0.6) | np.isclose(rate, 6.0))  # the tighter bound is reached, as verify samples
        assert np.all((d["omegas"] >= 0.2 * (1 - 1e-12)) & (d["omegas"] <= 20.0 * (1 + 1e-12)))
        r = np.linalg.norm(s.x0 - camp.center)
        assert 0.1 * (1 - 1e-12) <= r <= 10.0 * (1 + 1e-12)


def test_bad_settings_name_field_and_rule():
    import pydantic

    with pytest.raises(pydantic.ValidationError, match="batch"):
        FalsifySettings(batch=1)
    with pytest.raises(pydantic.ValidationError, match="searcher"):
        FalsifySettings(searcher="annealing")
    c = get_known_answer("corner-1d").build()
    with pytest.raises(VerifyError, match="samples nothing"):
        SearchSpace(type(c)(c.spec.with_(initial={"kind": "nominal"}), c.base_system, c.nominal_x0, c.config))


# ------------------------------------------------------------------ the known-answer suite


# corner-4d (about 7 s) is in the slow run; 1-d and 2-d check the same search in the default one
@pytest.mark.parametrize("name", ["corner-1d", "corner-2d", pytest.param("corner-4d", marks=pytest.mark.slow)])
def test_cmaes_finds_the_planted_corner(name, tmp_path):
    ka = get_known_answer(name)
    camp = ka.build()
    o = run_falsify(camp, tmp_path, FalsifySettings(searcher="cmaes", budget=160, batch=8, seed=0))
    assert o.found, f"{name}: no violation in {o.sims_used} simulations (best {o.best['score']})"
    ce = o.counterexample
    n = camp.base_system.plant.n
    x0 = np.array([[ce[f"x0_{i}"] for i in range(n)]])
    # the counterexample lies in the planted violating set (closed form), its score below the true worst case
    claim = float(power_law_settling(0.97 * np.ones((1, n)), BAND, 1.0, 0.5)[0])
    assert power_law_settling(x0, BAND, 1.0, 0.5)[0] > claim
    assert np.linalg.norm(x0) > 0.97 * math.sqrt(n) * (1 - 1e-3)
    assert 1.0 < ce["score"] <= ka.worst_score + 2e-3 / claim
    assert ce["cause"] == "counterexample" and "exact law" in ce["explanation"]
    report = (tmp_path / "report.md").read_text()
    assert "**Counterexample**" in report and "(a diagnosis, not a pass): **counterexample**" in report
    assert "**Verdict: violated** (exit 1)" in report and o.exit_code == 1
    assert (tmp_path / "convergence.png").exists()
    rep = replay_candidate(camp, tmp_path, int(ce["candidate"]), plot=False)  # from its stored parameters, alone
    assert rep.settling == pytest.approx(ce["settling"], abs=1e-12) and rep.bound.bound[0] == pytest.approx(ce["bound"], rel=1e-12)
    assert (tmp_path / f"replay_{int(ce['candidate'])}.nc").exists()
    with pytest.raises(ValueError, match="candidate 99999"):
        replay_candidate(camp, tmp_path, 99999)


def test_fixed_time_bound_holds_and_the_worst_case_is_approached(tmp_path):
    ka = get_known_answer("fixed-time")
    o = run_falsify(ka.build(), tmp_path, FalsifySettings(searcher="cmaes", budget=48, batch=8, seed=0))
    assert not o.found and o.sims_used == 48
    # true sup over |x0| <= 1e3: T(1e3) / 4 = 0.7538 (closed form); the measured settling is at 1 ms ticks
    assert o.best["score"] <= ka.worst_score + 1e-3 / 4
    assert o.best["score"] > 0.99 * ka.worst_score
    assert "No counterexample" in (tmp_path / "report.md").read_text()


def test_gradient_ascent_finds_the_planted_corner(tmp_path, corner2):
    o = run_falsify(corner2, tmp_path, FalsifySettings(searcher="gradient", budget=96, batch=8, seed=0))
    assert o.found and o.counterexample["cause"] == "counterexample"
    g = o.results[[c for c in o.results.columns if c.startswith("grad_")]].to_numpy()
    assert np.isfinite(g).mean() > 0.9
    # the surrogate's gradient points outward (settling grows with ||x0||) at interior points
    u = o.results[["u_0", "u_1"]].to_numpy()
    inner = np.all((u > 0.05) & (u < 0.95), axis=1) & np.all(np.isfinite(g), axis=1)
    assert inner.any() and np.mean(np.sum(g[inner] * (u[inner] - 0.5), axis=1) > 0) > 0.9


def test_uniform_report_states_probability_over_the_cube(tmp_path, corner4):
    o = run_falsify(corner4, tmp_path, FalsifySettings(searcher="uniform", budget=64, batch=32, seed=1, stop_on_violation=False))
    k = int((o.results["verdict"] == "violation").sum())
    text = (tmp_path / "report.md").read_text()
    assert "uniform distribution on the search cube" in text
    if k == 0:  # the planted corner is 9.6e-6 of the box: 64 draws almost surely miss it
        assert f"{math.log(100) / 64:.3g}" in text


# ------------------------------------------------------------------ resume, replay, executors


def test_resume_reuses_generations_and_equals_an_uninterrupted_search(tmp_path, corner4):
    s = FalsifySettings(searcher="cmaes", budget=40, batch=8, seed=2, stop_on_violation=False, explain=False)
    full = run_falsify(corner4, tmp_path / "full", s)
    assert run_falsify(corner4, tmp_path / "part", s, max_generations=3) is None
    # tamper with generation 1: it and every later one are recomputed
    p = chunk_path(tmp_path / "part", 1)
    p.write_bytes(b"")
    again = run_falsify(corner4, tmp_path / "part", s)
    assert again.generations_reused == 1 and again.generations_computed == 4
    cols = [c for c in full.results.columns if c != "explanation"]
    pd.testing.assert_frame_equal(full.results[cols], again.results[cols])
    with pytest.raises(VerifyError, match="different campaign or search"):
        run_falsify(corner4, tmp_path / "part", s.model_copy(update={"seed": 3}))


@pytest.mark.slow
@pytest.mark.requires_ray
def test_ray_executor_gives_the_in_process_search(tmp_path, corner2):
    from timebound.verify import RayExecutor

    s = FalsifySettings(searcher="cmaes", budget=32, batch=8, seed=4, stop_on_violation=False, explain=False)
    local = run_falsify(corner2, tmp_path / "local", s)
    ex = RayExecutor(num_cpus=2)
    try:
        remote = run_falsify(corner2, tmp_path / "ray", s, executor=ex)
    finally:
        ex.close()
    pd.testing.assert_frame_equal(local.results, remote.results)


def test_cli_list_and_run(tmp_path, capsys):
    from timebound.cli import main

    assert main(["falsify", "--list"]) == 0
    out = capsys.readouterr().out
    assert "corner-4d (known answer: planted violation" in out and "zhao2010-ftsc (packaged verify campaign)" in out
    rc = main(["falsify", "corner-1d", "--budget", "64", "--batch", "8", "--out", str(tmp_path), "--no-progress"])
    assert rc == 1  # a counterexample
    assert (tmp_path / "corner-1d" / "portfolio" / "report.md").exists()  # the default searcher
    assert main(["falsify", "no-such-problem-or-scenario", "--out", str(tmp_path)]) == 2


# ------------------------------------------------------------------ the seeds' documented violations (slow: real loops)


@pytest.mark.slow
def test_seed002_bound_12_fails_only_where_eta_is_below_sup_dprime(tmp_path):
    ka = get_known_answer("seed-002-eta")
    camp = ka.build()
    o = run_falsify(camp, tmp_path / "a", FalsifySettings(searcher="cmaes", budget=64, batch=16, seed=0, assume=ka.assume))
    assert o.found
    ce = o.counterexample
    assert ce["dist_amplitude"] > 6.0  # the documented cause: sup |D'| > eta = 6 (Lemma 3 needs eta > L)
    assert ce["bound"] == pytest.approx(1.1756464, abs=1e-6)  # (12) at L = 0, catalogue entry 12
    assert "eta > sup |D'|" in ce["explanation"] and ce["cause"] == "counterexample"
    # with sup |D'| <= 0.9 eta (the hypothesis holds) no counterexample remains: what the search
    # finds there is the sign law's chattering at dt = 1e-4, which a finer step removes
    held = type(camp)(camp.spec.with_(disturbance=dict(camp.spec.disturbance.model_dump(), amplitude=5.4)), camp.base_system,
                      camp.nominal_x0, camp.config)
    h = run_falsify(held, tmp_path / "b", FalsifySettings(searcher="cmaes", budget=32, batch=16, seed=0))
    assert not h.found or h.counterexample["cause"] == "discretisation", h.counterexample["explanation"]


@pytest.mark.slow
def test_seed003_barrier_edge_leaves_the_admissible_set(tmp_path):
    ka = get_known_answer("seed-003-barrier")
    o = run_falsify(ka.build(), tmp_path, FalsifySettings(searcher="cmaes", budget=96, batch=16, seed=0))
    assert o.found
    ce = o.counterexample
    assert ce["status"] == "left_domain" and "left_domain" in ce["explanation"]
    assert ce["bound_applicable"]  # it started inside |s(0)| < k_b (the bound applied) and left it


@pytest.mark.slow
def test_seed004_a3_at_the_set_point_is_named(tmp_path):
    ka = get_known_answer("seed-004-a3")
    o = run_falsify(ka.build(), tmp_path, FalsifySettings(searcher="cmaes", budget=8, batch=8, seed=0, assume=ka.assume))
    assert o.found
    ce = o.counterexample
    assert ce["cause"] == "counterexample" and "(A3) covers the model error" in ce["explanation"] and "1.502" in ce["explanation"]
    # the error stops at a floor instead of reaching zero: about 3e-5 rad (docs/papers/zhao2010.md finding 4)
    assert 1e-5 < ce["final_err"] < 1e-4
