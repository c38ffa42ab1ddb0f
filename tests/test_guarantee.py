"""The guarantee protocol: one method ``settling_guarantee(x0s, context) -> Guarantee`` on
every block, "not applicable" by default, used by verify with no registration; the
hypotheses name the failing condition with its numbers (checked against the specs'
printed values and closed forms written out here)."""

from __future__ import annotations

import math
import re

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from timebound.controllers.base import AbstractController
from timebound.guarantee import Guarantee, GuaranteeContext, Hypothesis
from timebound.math import sig
from timebound.observers.base import NoObserver
from timebound.observers.ftdo import FTDO
from timebound.plants import IntegratorChain
from timebound.scenarios import load_scenario
from timebound.signals import Constant
from timebound.sim import ClosedLoop, SimConfig
from timebound.verify import Campaign, VerifySpec, VerifySpecError, run_verify
from timebound.verify.providers import context_for, loop_guarantee
from scenario_helpers import build_scenario


_build = build_scenario


class PowerLaw(AbstractController):
    """``u = -k sig^gamma(e)`` on ``x' = u``: ``|e|^(1-gamma) = |e0|^(1-gamma) - k (1-gamma) t``."""

    ref_order = 0
    k: jnp.ndarray
    gamma: jnp.ndarray

    def __init__(self, k, gamma):
        self.k, self.gamma = jnp.asarray(float(k)), jnp.asarray(float(gamma))

    def control(self, t, s, y, ref, d_hat):
        return -self.k * sig(y[:1] - ref[0], self.gamma)


class PowerLawWithTheorem(PowerLaw):
    """The same law, with its user's theorem: the exact time to reach 0, ``|e0|^(1-gamma) / (k (1-gamma))``."""

    def settling_guarantee(self, x0s, context):
        k, g = float(self.k), float(self.gamma)
        free = context.disturbance_bound == 0
        hyp = Hypothesis.check("no disturbance", free, "w = 0" if free else "a disturbance acts", len(x0s))
        return Guarantee.evaluate(np.abs(x0s[:, 0]) ** (1 - g) / (k * (1 - g)), [hyp], signal=context.signal, theorem="user: exact reaching time")


def _campaign(controller, runs=4):
    system = ClosedLoop(plant=IntegratorChain(1), controller=controller, reference=Constant(0.0))
    spec = VerifySpec(
        name="user", scenario="<python>", runs=runs, chunk_size=runs, band=1e-3,
        initial={"kind": "log_radii", "radius_min": 0.1, "radius_max": 1.0, "n_radii": runs, "relative": False},
    )
    return Campaign(spec, system, [1.0], SimConfig(t1=2.0, dt=1e-3, mode="continuous"))


def test_user_controller_without_theorem_is_not_applicable_and_verify_says_so(tmp_path):
    ctrl = PowerLaw(2.0, 0.5)
    g = ctrl.settling_guarantee(np.zeros((3, 1)), GuaranteeContext(signal="e"))
    assert g.size == 3 and not g.applicable.any() and np.all(np.isinf(g.bound))
    assert g.hypotheses[0].name == "no theorem" and g.theorem == "no theorem" and g.regularisation is None
    df = run_verify(_campaign(ctrl), tmp_path, progress=False).summary
    assert (~df["bound_applicable"]).all() and (df["verdict"] == "no_bound").all() and df["bound"].isna().all()
    assert (df["bound_reason"] == "not applicable, because PowerLaw states no settling-time theorem for signal 'e'").all()
    # the runs themselves settle (the law is fine; only the theorem is missing)
    assert (df["status"] == "ok").all() and np.isfinite(df["settling"]).all()


def test_user_controller_overriding_the_method_is_used_with_no_registration(tmp_path):
    camp = _campaign(PowerLawWithTheorem(2.0, 0.5))
    df = run_verify(camp, tmp_path, progress=False).summary
    e0 = np.abs(df["x0_0"].to_numpy())
    np.testing.assert_allclose(df["bound"], np.sqrt(e0) / (2.0 * 0.5), rtol=1e-12)  # |e0|^(1/2) / (k/2)
    assert (df["verdict"] == "ok").all() and (df["bound_reason"] == "user: exact reaching time").all()
    # with a disturbance the user's own hypothesis fails, and verify reports it
    base = camp.base_system
    dist = eqx.tree_at(lambda s: s.disturbance, base, Constant(jnp.array([0.1])), is_leaf=lambda v: v is None)
    g = loop_guarantee(dist, np.array([[1.0]]), 0.0, 2.0, 1e-3)
    assert g.reasons == ("not applicable, because a disturbance acts",)


def test_default_observer_and_context_validation():
    g = NoObserver(2).settling_guarantee(np.zeros((2, 2)), GuaranteeContext(signal="d_hat error"))
    assert not g.applicable.any() and "NoObserver states no settling-time theorem for signal 'd_hat error'" in g.reasons[0]
    with pytest.raises(ValueError, match="band=-1"):
        GuaranteeContext(band=-1.0)
    with pytest.raises(ValueError, match="disturbance_bound=-0.5"):
        GuaranteeContext(disturbance_bound=-0.5)
    with pytest.raises(ValueError, match="must be one or 3"):
        Hypothesis.check("x", True, ("a", "b"), 3)


def test_rftsc_case2_reports_A3_against_spec_004_finding_4():
    """docs/papers/zhao2010.md finding 4 / claim C14: at the set-point q_d = (1, 1) of Case 2 the lumped
    uncertainty is the gravity mismatch, ||rho|| = 1.50 N m > b0 + b1 ||q_d|| = 0.9 + 0.1 sqrt(2) = 1.04."""
    system, x0, cfg = _build("zhao2010/case2", None, {"reference.params.delay": [0.0, 0.0]})
    g = loop_guarantee(system, x0[None], 0.0, cfg.t1, 1e-3)
    assert not g.applicable[0]
    h = g.failed(0)
    assert h.name == "(A3) covers the model error"
    m = re.search(r"\|\|rho\|\| = ([\d.]+) .* \|\|q_d\|\| = ([\d.]+)", h.detail[0])
    rho, cap = float(m.group(1)), float(m.group(2))
    assert rho == pytest.approx(1.50, abs=5e-3) and cap == pytest.approx(0.9 + 0.1 * math.sqrt(2), abs=5e-4)
    assert "violated" in g.reasons[0]
    # the other hypotheses hold: no disturbance (<= b0), ideal actuator, a set-point
    assert [bool(x.holds[0]) for x in g.hypotheses] == [True, False, True, True, True]


def test_ftdo_gain_condition_names_mu4_against_varpi_bar():
    """docs/papers/wang2024.md §7.1: mu4 = 7 against varpi_bar = 31.9 rad/s² (joint 2) fails by a factor 4.6;
    with mu4 = 40 and sign switching the bound is Lemma 1 (entry 3) for the FTDO error,
    written out here: A = 2^p mu2, B = 2^q n^((1-l1)/2) mu1, p = (1+l2)/2, q = (1+l1)/2,
    T = 1/(A (1-p)) + 1/(B (q-1))."""
    system, x0, _ = _build("wang2024/tracking")
    obs = system.observer
    ctx = GuaranteeContext(signal="d_hat error", lumped_bound=np.array([7.01, 31.9]))
    g = obs.settling_guarantee(x0[None], ctx)
    assert not g.applicable[0]
    h = g.failed(0)
    assert h.name == "mu4 >= sup|varpi|" and "mu4[1] = 7 < sup|varpi_1| = 31.9" in h.detail[0]
    assert g.regularisation == "tanh switching, lambda3 = 5"
    fixed = FTDO(obs.model, 30.0, 4.0, 5.0, 40.0, 1.2, 0.8, 5.0, switching="sign")
    gf = fixed.settling_guarantee(x0[None], ctx)
    p, q = (1 + 0.8) / 2, (1 + 1.2) / 2
    A, Bc = 2**p * 4.0, 2**q * 2 ** ((1 - 1.2) / 2) * 30.0
    assert gf.applicable[0] and gf.bound[0] == pytest.approx(1 / (A * (1 - p)) + 1 / (Bc * (q - 1)), rel=1e-12)
    assert gf.regularisation is None
    # asked about a signal it has no theorem for
    assert not obs.settling_guarantee(x0[None], ctx.with_signal("e")).applicable[0]


def test_afsmc_cascade_is_not_applicable_because_lemma3_fails_with_the_seed_gains():
    """Seed 002's gains fail Lemma 3 already at L = 0 (catalogue entry 12): the cascade (31)
    reports the observer's condition with its numbers; T2 (Lemma 4) is 134.20188 s."""
    system, x0, cfg = load_scenario("auv2019/no_deadzone").case("B_x001").build()
    g = loop_guarantee(system, x0[None], 0.0, cfg.t1, 1e-3)
    assert not g.applicable[0]  # the scenario's disturbance: no bound L on |D'| is known
    assert g.failed(0).name == "T1: L >= sup |D'| known" and "bound L on |D'|" in g.reasons[0]
    free = eqx.tree_at(lambda s: s.disturbance, system, None, is_leaf=lambda v: v is None)
    g = loop_guarantee(free, x0[None], 0.0, cfg.t1, 1e-3)
    h = g.failed(0)
    assert h.name == "T1: eta > L and phi1 > M h(phi1)" and "is not > M h(phi1)" in h.detail[0]
    t2 = next(x for x in g.hypotheses if x.name == "T2: Lemma 4 (eq. (18))")
    assert t2.holds[0]


def test_observer_block_campaign_needs_an_observer():
    system = ClosedLoop(plant=IntegratorChain(1), controller=PowerLaw(2.0, 0.5), reference=Constant(0.0))
    spec = VerifySpec(name="obs", scenario="<python>", runs=2, band=1e-3, bound={"kind": "auto", "block": "observer"})
    with pytest.raises(VerifySpecError, match="bound.block"):
        Campaign(spec, system, [1.0], SimConfig(t1=1.0, dt=1e-3))


def test_context_for_reads_setpoint_and_disturbance_bounds():
    system = ClosedLoop(plant=IntegratorChain(2), controller=PowerLaw(2.0, 0.5), reference=Constant(0.3))
    ctx = context_for(system, 0.0, 1.0, 1e-3, "e")
    assert ctx.setpoint.tolist() == [0.3] and ctx.disturbance_bound == 0.0 and ctx.disturbance_rate_bound == 0.0
    assert ctx.reference0.shape == (3, 1) and ctx.reference0[0, 0] == 0.3 and np.all(ctx.reference0[1:] == 0)


def test_a_scenario_sinusoid_gives_its_amplitude_as_the_disturbance_bound():
    """zhao2010 Theorem 2 with a scenario disturbance ``0.1 sin(2 t)`` per joint (issue 25: it
    was "not applicable, because no bound on ||w|| is known"): sup ||w||_2 = 0.1 sqrt(2) and
    sup ||w'||_2 = 0.2 sqrt(2) from the blocks, and (A3)'s ``sup ||w|| <= b0 = 0.9`` holds."""
    sin = {"type": "sinusoid", "params": {"amplitude": [0.1, 0.1], "omega": 2.0}}
    system, x0, cfg = _build("zhao2010/case3", "rftsc", {"disturbance": sin, "reference.params.delay": [0.0, 0.0]})
    ctx = context_for(system, 0.0, 4.0, 1e-3, "e")
    assert ctx.disturbance_bound == pytest.approx(0.1 * math.sqrt(2), rel=1e-15)
    assert ctx.disturbance_rate_bound == pytest.approx(0.2 * math.sqrt(2), rel=1e-15)
    g = loop_guarantee(system, x0[None], 0.0, 4.0, 1e-3)
    a3 = next(h for h in g.hypotheses if h.name == "(A3) sup ||w|| <= b0")
    assert a3.holds[0] and "sup ||w|| <= 0.141 <= b0 = 0.9" in a3.detail[0]


def test_declared_context_fills_only_what_the_blocks_do_not_give():
    """A study's ``[context]``: a declared ``disturbance_bound`` is used for a disturbance with
    no closed form (a velocity load), not for one the blocks bound (the sinusoid's own value
    wins); the lumped bounds pass through per channel."""
    from timebound.verify.spec import ContextSpec

    declared = ContextSpec(disturbance_bound=0.3, disturbance_rate_bound=2.0, lumped_bound=[1.0, 2.0], lumped_rate_bound=5.0)
    load = {"type": "viscous_load", "params": {"coefficient": [0.5, 0.5]}}
    system, _, _ = _build("zhao2010/case3", "rftsc", {"disturbance": load})
    assert context_for(system, 0.0, 4.0, 1e-3).disturbance_bound is None
    ctx = context_for(system, 0.0, 4.0, 1e-3, declared=declared)
    assert ctx.disturbance_bound == 0.3 and ctx.disturbance_rate_bound == 2.0
    assert ctx.lumped_bound.tolist() == [1.0, 2.0] and ctx.lumped_rate_bound.tolist() == 5.0
    sin = {"type": "sinusoid", "params": {"amplitude": [0.1, 0.0]}}
    system, _, _ = _build("zhao2010/case3", "rftsc", {"disturbance": sin})
    ctx = context_for(system, 0.0, 4.0, 1e-3, declared=declared)
    assert ctx.disturbance_bound == pytest.approx(0.1, rel=1e-15) and ctx.disturbance_rate_bound == pytest.approx(0.1, rel=1e-15)


def test_study_context_accepts_the_disturbance_bounds_and_lists_its_keys():
    from timebound.tune import TuneSpecError, parse_tune_spec
    from timebound.verify.spec import ContextSpec

    base = {"scenario": "zhao2010/case1", "gains": [{"path": "controller.params.k1", "low": 1.0, "high": 2.0}],
            "objectives": [{"metric": "u_peak"}], "budget": {"trials": 2}}
    spec = parse_tune_spec(base | {"context": {"disturbance_bound": 0.1}}, strict=True)
    assert spec.context.disturbance_bound == 0.1
    with pytest.raises(TuneSpecError) as exc:
        parse_tune_spec(base | {"context": {"sup_d": 0.1}}, strict=True)
    assert exc.value.field == "context.sup_d" and exc.value.rule.endswith("allowed: " + ", ".join(sorted(ContextSpec.model_fields)))
    with pytest.raises(TuneSpecError, match=r"context.lumped_bound.1 = -1.0: Input should be greater than or equal to 0"):
        parse_tune_spec(base | {"context": {"lumped_bound": [1.0, -1.0]}}, strict=True)


def test_concatenate_keeps_each_parts_statement_run_by_run():
    """Parts that state different constants (each run's own sampled sup|w|) keep them: the
    reason of run i is the statement of the part it came from, not part 0's."""
    def part(b, text, n):
        return Guarantee.evaluate(np.full(n, b), [Hypothesis.check("h", True, "ok", n)], signal="e", theorem="T", statement=text)

    parts = [part(1.0, "sup |w| <= 0.849", 1), part(2.0, "sup |w| <= 0.827", 2), part(3.0, "", 1)]
    g = Guarantee.concatenate(parts)
    assert g.reasons == ("sup |w| <= 0.849", "sup |w| <= 0.827", "sup |w| <= 0.827", "T")
    assert g.select(np.array([2, 0])).reasons == ("sup |w| <= 0.827", "sup |w| <= 0.849")
    same = Guarantee.concatenate([part(1.0, "one text", 1), part(2.0, "one text", 3)])
    assert same.statement == "one text" and same.reasons == ("one text",) * 4
    with pytest.raises(ValueError, match="2 statements for 3 runs"):
        Guarantee(np.ones(3), np.ones(3, bool), (), "e", "T", statement=("a", "b"))
