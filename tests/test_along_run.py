"""Hypotheses decided along the run (timebound.verify.along_run): (A3) of zhao2010 Theorem 2 on
the recorded trajectory of the RFTSC campaign, under a disturbance whose bound is not known in
closed form (so (A3) cannot be decided before the run)."""

from __future__ import annotations

import math
import re

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from timebound.signals import AbstractDisturbance
from timebound.verify import Campaign, FalsifySettings, get_campaign, run_falsify, run_verify
from timebound.verify.verdict import EXIT_VACUOUS, Verdict


class SineOnJointOne(AbstractDisturbance):
    """``w(t) = (a sin t, 0)``; no closed-form bound is declared (``amplitude_bound`` is None)."""

    a: float = eqx.field(static=True)

    def __call__(self, t, x):
        return jnp.stack([self.a * jnp.sin(t), 0.0 * t])


def _rftsc(a: float, runs: int = 4) -> Campaign:
    """zhao2010-rftsc (exact model) with b = (0.9, 0, 0): (A3) is then ``||rho(t)|| <= 0.9``,
    and with the exact model ``rho = w`` (eq. (2)), so it holds along a run iff ``|a sin t| <= 0.9``
    at every saved sample."""
    c = get_campaign("zhao2010-rftsc", runs=runs, chunk_size=runs, disturbance={"kind": "scenario"})
    system = eqx.tree_at(lambda s: s.disturbance, c.base_system, SineOnJointOne(a), is_leaf=lambda x: x is None)
    system = eqx.tree_at(lambda s: s.controller.b, system, jnp.asarray([0.9, 0.0, 0.0]))
    return Campaign(c.spec, system, c.nominal_x0, c.config)


def test_a3_is_pending_before_the_run_and_holds_along_it(tmp_path):
    camp = _rftsc(0.5)
    g = camp.guarantee(camp.template, camp.nominal_x0[None, :])
    (a3,) = [h for h in g.hypotheses if h.name == "(A3) sup ||w|| <= b0"]
    assert a3.along_run and not a3.holds[0] and g.pending_along_run[0] and not g.applicable[0]
    df = run_verify(camp, tmp_path, progress=False).summary
    # sup |0.5 sin t| = 0.5 <= 0.9: (A3) holds along every run, so every run is checked
    assert df["bound_applicable"].all() and not df["bound_reason"].str.contains("not applicable").any()
    assert np.allclose(df["bound"], camp.guarantee(camp.template, df[[f"x0_{i}" for i in range(4)]].to_numpy()).value)


def test_a3_failing_along_the_run_reports_when(tmp_path):
    """a = 1.2: ||rho(t)|| = 1.2 |sin t| first exceeds 0.9 at t = asin(0.75) = 0.84806 s (within
    one saved sample, 3 ms), and its largest excess over the run is 1.2 - 0.9 = 0.3."""
    camp = _rftsc(1.2)
    o = run_falsify(camp, tmp_path, FalsifySettings(searcher="uniform", budget=4, batch=4, seed=0))
    assert o.verdict.verdict is Verdict.VACUOUS and o.exit_code == EXIT_VACUOUS and o.verdict.checked == 0
    reasons = o.results["bound_reason"].tolist()
    for text in reasons:
        t = float(re.search(r"fails along the run from t = ([0-9.e+-]+) s", text).group(1))
        assert math.asin(0.75) <= t <= math.asin(0.75) + 3e-3 + 1e-12, text
        excess = float(re.search(r"over the run ([0-9.e+-]+)\)", text).group(1))
        assert abs(excess - 0.3) <= 1e-3, text
    assert "fails along the run" in o.verdict.reason


def test_a_run_check_decides_only_the_hypotheses_that_wait_for_the_run():
    """Three runs, theorem constant 2 s: an a-priori hypothesis (fails on run 2) and one on the
    trajectory (pending on runs 0 and 2, held before the run on run 1). After the runs -- the
    trajectory hypothesis holds on run 0, fails on run 2 -- the bound applies to runs 0 and 1
    only; run 2 keeps its a-priori failure first."""
    from timebound.guarantee import Guarantee, Hypothesis

    prior = Hypothesis.check("gain condition", [True, True, False], ["ok", "ok", "k = 0.5 < 1"], 3)
    along = Hypothesis.check("(A3) covers the model error", [False, True, False], "decided along the run", 3, along_run=True)
    g = Guarantee.evaluate(2.0, [prior, along], signal="e", theorem="test")
    assert g.applicable.tolist() == [False, True, False] and g.pending_along_run.tolist() == [True, False, False]
    run = Hypothesis.check("(A3) covers the model error", [True, False, False], ["holds along", "fails at t = 1", "fails at t = 2"], 3,
                           along_run=True)
    after = g.with_run_checks([run])
    assert after.applicable.tolist() == [True, True, False] and after.bound.tolist() == [2.0, 2.0, np.inf]
    assert after.hypotheses[1].detail == ("holds along", "decided along the run", "fails at t = 2")
    assert after.reasons[2] == "not applicable, because k = 0.5 < 1"
    assert after.assuming(["gain condition"]).applicable.tolist() == [True, True, False]
