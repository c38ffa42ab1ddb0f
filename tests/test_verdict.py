"""The one verdict rule of verify and falsify (timebound.verify.verdict): one case built to hit
every row of the README's exit-code table, checked through the library and the CLI."""

from __future__ import annotations


import numpy as np
import pytest

from timebound.controllers.base import AbstractController
from timebound.signals import Constant
from timebound.sim import ClosedLoop, SimConfig
from timebound.verify import Campaign, FalsifySettings, VerifySpec, run_falsify, run_verify
from timebound.verify.known_answer import PlantedSignLaw, SingleIntegrators, get_known_answer, power_law_settling
from timebound.verify.verdict import EXIT_INCONCLUSIVE, EXIT_VACUOUS, Verdict, judge, worst_exit_code


class CubicBlowUp(AbstractController):
    """``u = y^3`` on ``x' = u``: ``x(t) = x0 / sqrt(1 - 2 x0^2 t)`` blows up at ``t = 1 / (2 x0^2)``."""

    ref_order = 0

    def control(self, t, s, y, ref, d_hat):
        return y**3


def _corner1(**spec_changes) -> Campaign:
    c = get_known_answer("corner-1d").build()
    return Campaign(c.spec.with_(runs=8, chunk_size=8, **spec_changes), c.base_system, c.nominal_x0, c.config)


def test_exit_codes_of_the_table():
    assert [v.exit_code for v in Verdict] == [0, 1, 1, EXIT_VACUOUS, EXIT_INCONCLUSIVE]
    assert (EXIT_VACUOUS, EXIT_INCONCLUSIVE) == (4, 5)
    from timebound import cli

    assert (cli.EXIT_VACUOUS, cli.EXIT_INCONCLUSIVE) == (EXIT_VACUOUS, EXIT_INCONCLUSIVE)
    assert worst_exit_code([0, 5, 1, 4]) == 1 and worst_exit_code([0, 5, 4]) == 4 and worst_exit_code([0, 5]) == 5
    assert worst_exit_code([0, 0]) == 0 and worst_exit_code([]) == EXIT_VACUOUS


def test_held_every_checked_run_within_its_bound(tmp_path):
    # x' = -sig(x)^0.5 from |x0| <= 1 settles by 2 sqrt(1) - 2 sqrt(1e-3) = 1.94 s < constant bound 2.5 s
    df = run_verify(_corner1(bound={"kind": "constant", "value": 2.5}), tmp_path, progress=False).summary
    assert np.all(df["settling"] <= power_law_settling(df[["x0_0"]].to_numpy(), 1e-3, 1.0, 0.5) + 1e-3 + 1e-12)
    v = judge(df)
    assert v.verdict is Verdict.HELD and v.exit_code == 0 and v.checked == 8


def _sign_1d(band: float, corner: float = 2.0) -> Campaign:
    """``x' = -sign(x)`` (one :class:`PlantedSignLaw` channel, claim 2 s) from ``x0`` in
    ``[-1, 1]``, ``dt = Ts = 1 ms``; gain 0.1 where ``x0 > corner``."""
    ctrl = PlantedSignLaw(1.0, 1.0, 2.0, 0.0, corner=corner, planted=(0,))
    system = ClosedLoop(plant=SingleIntegrators(1), controller=ctrl, reference=Constant(np.zeros(1)))
    spec = VerifySpec(name="sign-1d", scenario="<python>", runs=8, chunk_size=8, band=band, disturbance={"kind": "none"},
                      initial={"kind": "box", "components": "full", "half_width": 1.0}, bound={"kind": "auto"})
    return Campaign(spec, system, np.zeros(1), SimConfig(t1=3.0, dt=1e-3))


def test_band_below_the_sampling_residual_is_inconclusive(tmp_path):
    """Levant's accuracy of a sampled first-order sliding mode: x_{k+1} = x_k - Ts sign(x_k)
    ends in a 2-cycle {a, a - Ts}, so its residual max|x| lies in [Ts/2, Ts] (1e-3 here, 2.5e-4
    at Ts/4). A band of 1e-4 is below it: no run can settle at this step, the result is
    inconclusive (exit 5), not a violation; the reason names the step that would decide."""
    camp = _sign_1d(1e-4)
    df = run_verify(camp, tmp_path / "v", progress=False).summary
    assert (df["verdict"] == "unresolved").all()
    Ts = 1e-3
    assert ((df["residual"] >= Ts / 2 - 1e-12) & (df["residual"] <= Ts + 1e-12)).all()
    assert ((df["residual_fine"] >= Ts / 8 - 1e-12) & (df["residual_fine"] <= Ts / 4 + 1e-12)).all()
    v = judge(df)
    assert v.verdict is Verdict.INCONCLUSIVE and v.exit_code == EXIT_INCONCLUSIVE
    assert "band 0.0001 is below what the step resolves" in v.reason and "needs Ts <=" in v.reason
    o = run_falsify(camp, tmp_path / "f", FalsifySettings(searcher="uniform", budget=8, batch=8, seed=0))
    assert not o.found and o.verdict.verdict is Verdict.INCONCLUSIVE and o.exit_code == EXIT_INCONCLUSIVE


def test_band_above_the_sampling_residual_is_held(tmp_path):
    """The same law with band 1e-2, ten times its residual Ts = 1e-3: every run settles at
    |x0| - 1e-2 <= 0.99 s (constant speed 1) within the 2 s claim."""
    df = run_verify(_sign_1d(1e-2), tmp_path, progress=False).summary
    exact = np.maximum(np.abs(df["x0_0"].to_numpy()) - 1e-2, 0.0)
    assert np.all(np.abs(df["settling"].to_numpy() - exact) <= 1e-3 + 1e-12)
    v = judge(df)
    assert v.verdict is Verdict.HELD and v.exit_code == 0


def test_a_defect_is_not_hidden_by_an_unresolved_band(tmp_path):
    """Band 1e-4 (unresolved for the healthy runs) and gain 0.1 for x0 > 0.3: those runs move at
    speed 0.1 and are still at x0 - 0.2 > 0.1 after the 2 s bound, at every step (order ~0), so
    they stay violations and the search exits 1, whatever the band."""
    camp = _sign_1d(1e-4, corner=0.3)
    df = run_verify(camp, tmp_path / "v", progress=False).summary
    planted = df["x0_0"].to_numpy() > 0.3
    assert planted.any() and (~planted).any()
    assert (df.loc[planted, "verdict"] == "violation").all() and (df.loc[~planted, "verdict"] == "unresolved").all()
    assert np.allclose(df.loc[planted, "residual"], df.loc[planted, "x0_0"] - 0.1 * 2.0, atol=2e-3)
    assert judge(df).verdict is Verdict.VIOLATED and judge(df).exit_code == 1
    o = run_falsify(camp, tmp_path / "f", FalsifySettings(searcher="uniform", budget=8, batch=8, seed=0))
    assert o.found and o.verdict.verdict is Verdict.VIOLATED and o.exit_code == 1


def test_failed_run_outside_the_bound_region(tmp_path):
    system = ClosedLoop(plant=SingleIntegrators(1), controller=CubicBlowUp(), reference=Constant(np.zeros(1)))
    spec = VerifySpec(name="blow-up", scenario="<python>", runs=4, chunk_size=4, band=1e-3, disturbance={"kind": "none"},
                      initial={"kind": "box", "components": "full", "half_width": 1.0, "center": [2.0]}, bound={"kind": "none"})
    # x0 in [1, 3]: blow-up before t = 1 / (2 x0^2) <= 0.5 s < horizon 1 s
    df = run_verify(Campaign(spec, system, np.zeros(1), SimConfig(t1=1.0, dt=1e-3)), tmp_path, progress=False).summary
    assert (df["verdict"] == "failed").all() and (df["status"] != "ok").all()
    v = judge(df)
    assert v.verdict is Verdict.FAILED and v.exit_code == 1


def test_vacuous_search_names_the_hypothesis_and_does_not_exit_0(tmp_path):
    # the planted claim holds only without a disturbance: a bias of up to 0.1 breaks it everywhere
    camp = _corner1(disturbance={"kind": "constant", "amplitude": 0.1})
    o = run_falsify(camp, tmp_path, FalsifySettings(searcher="portfolio", budget=16, batch=8, seed=0))
    assert not o.found and o.verdict.checked == 0 and o.verdict.total == 16
    assert o.verdict.verdict is Verdict.VACUOUS and o.exit_code == EXIT_VACUOUS
    assert "no disturbance" in o.verdict.reason and "fails" not in o.verdict.reason.split(":")[0]
    text = (tmp_path / "report.md").read_text()
    assert "Candidates with an applicable bound: 0 of 16" in text and "**Verdict: vacuous** (exit 4)" in text


def test_inconclusive_bound_beyond_the_horizon(tmp_path):
    """Horizon 1 s, claim 1.95 s: runs from |x0| > 0.27 (T(x0) = 2 sqrt|x0| - 2 sqrt(1e-3) > 1 s)
    are undecided; none violates."""
    c = get_known_answer("corner-1d").build()
    camp = Campaign(c.spec.with_(runs=16, chunk_size=16), c.base_system, c.nominal_x0, SimConfig(t1=1.0, dt=1e-3))
    df = run_verify(camp, tmp_path, progress=False).summary
    T = power_law_settling(df[["x0_0"]].to_numpy(), 1e-3, 1.0, 0.5)
    assert ((df["verdict"] == "inconclusive").to_numpy() == (T > 1.0)).all() and (T > 1.0).any() and (T < 1.0).any()
    v = judge(df)
    assert v.verdict is Verdict.INCONCLUSIVE and v.exit_code == EXIT_INCONCLUSIVE


def test_largest_ratio_counts_unsettled_runs_as_inf(tmp_path):
    """Constant bound 0.5 s, horizon 1 s: a run with T(x0) = 2 sqrt|x0| - 2 sqrt(1e-3) > 1 s never
    settles, a violation whose ratio is inf (not the largest finite ratio)."""
    c = get_known_answer("corner-1d").build()
    camp = Campaign(c.spec.with_(runs=16, chunk_size=16, bound={"kind": "constant", "value": 0.5}), c.base_system, c.nominal_x0,
                    SimConfig(t1=1.0, dt=1e-3))
    df = run_verify(camp, tmp_path, progress=False).summary
    T = power_law_settling(df[["x0_0"]].to_numpy(), 1e-3, 1.0, 0.5)
    assert (T > 1.0).any() and not np.isfinite(df["settling"].to_numpy()[T > 1.0]).any()
    text = (tmp_path / "report.md").read_text()
    assert "Largest settling/bound ratio: inf" in text and f"count as inf: {int((T > 1.0).sum())})" in text
    assert "verdict: violated (exit 1)" in text


def test_cli_falsify_rows(tmp_path, capsys):
    from timebound.cli import main

    base = ["--budget", "16", "--batch", "8", "--out", str(tmp_path), "--no-progress"]
    assert main(["falsify", "fixed-time", *base]) == 0  # Polyakov's bound holds
    assert main(["falsify", "corner-1d", *base]) == 1
    out = capsys.readouterr().out
    assert "verdict: held (exit 0)" in out and "verdict: violated (exit 1)" in out
    assert "replay: timebound falsify corner-1d --searcher portfolio --seed 0 --out" in out.replace("\n", "")
    rc = main(["falsify", "corner-1d", "--assume", "no such hypothesis", *base])
    err = capsys.readouterr().err
    assert rc == 2 and "matches no hypothesis" in err and "'no disturbance'" in err


@pytest.mark.slow
def test_cli_falsify_panda_rftsc_is_vacuous(tmp_path, capsys):
    """Issue 25: every candidate of panda-rftsc is no_bound ((A3) is not checked away from the set-point)."""
    from timebound.cli import main

    rc = main(["falsify", "panda-rftsc", "--budget", "16", "--out", str(tmp_path), "--no-progress"])
    out = capsys.readouterr().out.replace("\n", " ")
    assert rc == EXIT_VACUOUS and "0 with an applicable bound" in out and "(A3) covers the model error" in out


def test_cli_verify_scenario_samples_the_nominal_ball_and_pd_is_vacuous(tmp_path, capsys):
    """verify on a scenario: the ball of its nominal error (1 for verify/double_integrator_pd,
    x0 = [1, 0], set-point 0), no runs outside it; PD states no theorem, so nothing is checked
    and the exit code is 4 (not 0)."""
    import pandas as pd

    from timebound.cli import main

    rc = main(["verify", "verify/double_integrator_pd", "--runs", "8", "--chunk-size", "8", "--out", str(tmp_path), "--no-progress"])
    out = capsys.readouterr().out.replace("\n", " ")
    assert rc == EXIT_VACUOUS and "verdict: vacuous (exit 4)" in out and "PD states no settling-time theorem" in out
    df = pd.read_parquet(tmp_path / "double_integrator_pd" / "summary.parquet")
    assert len(df) == 8 and (df["x0_err_norm"] <= 1.0 + 1e-12).all() and (df["x0_err_norm"] > 0).all()
    assert "Initial states: ball" in (tmp_path / "double_integrator_pd" / "report.md").read_text()


def test_the_command_and_the_verdict_rule_share_their_exit_codes():
    from timebound.cli import EXIT_INCONCLUSIVE, EXIT_VACUOUS
    from timebound.verify import verdict

    assert (EXIT_VACUOUS, EXIT_INCONCLUSIVE) == (verdict.EXIT_VACUOUS, verdict.EXIT_INCONCLUSIVE) == (4, 5)
    assert [verdict.Verdict(v).exit_code for v in ("held", "violated", "failed", "vacuous", "inconclusive")] == [0, 1, 1, 4, 5]
