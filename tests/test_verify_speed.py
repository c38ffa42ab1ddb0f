"""Verify at batch speed: a run's loop built from the template's leaves is the loop
``eqx.tree_at`` builds; the NumPy evaluation of zhao2010's Theorem 1/2 constant is the closed
form; every report states its backend, rate and the split of its wall time, with the
diagnostic reruns counted apart."""

from __future__ import annotations

import json
import math

import equinox as eqx
import jax
import numpy as np
import pytest

from timebound.controllers.backstepping import theorem_settling_time_bound
from timebound.math import sig, sig_numpy
from timebound.verify import Campaign, get_campaign, run_verify


def _tree_at_loop(campaign: Campaign, sample):
    """The run's loop built leaf by leaf with ``eqx.tree_at`` (the independent construction)."""
    loop = campaign.template
    for field, value in sample.disturbance.items():
        loop = eqx.tree_at(lambda s, f=field: getattr(s.disturbance, f), loop, jax.numpy.asarray(value, dtype=float))
    k1 = np.asarray(campaign.template.controller.nominal.k1) * sample.gain_factors[0]
    return eqx.tree_at(lambda s: s.controller.nominal.k1, loop, jax.numpy.asarray(k1, dtype=float))


@pytest.fixture(scope="module")
def rftsc_with_gains():
    """zhao2010-rftsc (Theorem 2: a finite bound that depends on x0 and k1) with k1 sampled."""
    return get_campaign("zhao2010-rftsc", runs=6, chunk_size=6, gains=[{"path": "controller.nominal.k1", "low": 0.5, "high": 2.0}])


def test_run_loop_is_the_tree_at_loop_and_gives_its_guarantee(rftsc_with_gains):
    camp = rftsc_with_gains
    samples = [camp.sample(k) for k in range(camp.spec.runs)]
    for s in samples:
        fast, slow = jax.tree.flatten(camp.system_for(s)), jax.tree.flatten(_tree_at_loop(camp, s))
        assert fast[1] == slow[1]
        for a, b in zip(fast[0], slow[0]):
            a, b = np.asarray(a), np.asarray(b)
            assert a.dtype == b.dtype and np.array_equal(a, b)
    # the chunk's bounds and hypotheses are the per-run guarantees of the tree_at loops, bit for bit
    x0s = np.stack([s.x0 for s in samples])
    chunk = camp.bounds_for(samples, x0s)
    assert np.all(np.isfinite(chunk.bound)) and np.unique(chunk.bound).size == len(samples)
    for i, s in enumerate(samples):
        one = camp.guarantee(_tree_at_loop(camp, s), x0s[i : i + 1])
        assert np.array_equal(one.bound, chunk.bound[i : i + 1])
        assert [(h.name, bool(h.holds[0]), h.detail[0]) for h in one.hypotheses] == [
            (h.name, bool(h.holds[i]), h.detail[i]) for h in chunk.hypotheses]
        assert one.reasons == camp.guarantee(camp.system_for(s), x0s[i : i + 1]).reasons


def test_campaign_pickles_after_its_runs_built_their_loops(rftsc_with_gains):
    """Ray workers receive a pickled campaign, possibly one that already built runs' loops."""
    import pickle

    camp = rftsc_with_gains
    samples = [camp.sample(k) for k in range(3)]
    x0s = np.stack([s.x0 for s in samples])
    before = camp.bounds_for(samples, x0s)
    again = pickle.loads(pickle.dumps(camp)).bounds_for(samples, x0s)
    assert np.all(np.isfinite(before.bound))
    assert np.array_equal(before.bound, again.bound) and before.reasons == again.reasons


def test_sig_numpy_is_sig():
    assert sig_numpy(-4.0, 0.5) == -2.0 and sig_numpy(9.0, 0.5) == 3.0
    assert sig_numpy(0.0, 0.0) == 0.0 and sig_numpy(-3.0, 0.0) == -1.0 and sig_numpy(0.0, 0.7) == 0.0
    x = np.random.default_rng(3).normal(size=200) * 10.0 ** np.random.default_rng(4).uniform(-6, 2, 200)
    for a in (0.0, 0.35, 0.6, 1.0, 1.7):
        np.testing.assert_allclose(sig_numpy(x, a), np.sign(x) * np.abs(x) ** a, rtol=1e-15, atol=0)
        np.testing.assert_allclose(sig_numpy(x, a), np.asarray(sig(x, a)), rtol=4e-16, atol=0)


def test_theorem_constant_in_numpy_is_the_closed_form():
    """``V^(1-gamma) / (k (1-gamma))`` with ``V = (|x1|^2 + |z|^2)/2``, ``gamma = (1+alpha)/2``,
    ``k = 2^gamma min(k1, k2)`` evaluated by hand with ``math``."""
    k1, k2, alpha = np.array([2.0, 3.0]), np.array([2.5, 1.5]), 0.6
    x1, z = np.array([[0.5, -0.2], [3.0, 1e-4]]), np.array([[0.1, 0.0], [-2.0, 0.3]])
    got = theorem_settling_time_bound(k1, k2, alpha, x1, z, xp=np)
    assert isinstance(got, np.ndarray)
    g = (1 + alpha) / 2
    k = 2**g * 1.5
    for i in range(2):
        V = 0.5 * (sum(v * v for v in x1[i]) + sum(v * v for v in z[i]))
        assert got[i] == pytest.approx(math.pow(V, 1 - g) / (k * (1 - g)), rel=1e-14)
    np.testing.assert_allclose(got, np.asarray(theorem_settling_time_bound(k1, k2, alpha, x1, z)), rtol=4e-16)


def test_report_states_backend_rate_split_and_diagnostic_reruns(tmp_path):
    """A constant bound of 0.05 s: every run of the PD campaign (settling > 1 s) violates it, so
    each is re-simulated once (dt / refine) and those the first rerun does not settle a second
    time (their explanation names dt / refine^2)."""
    spec = get_campaign("pd-double-integrator").spec.with_(runs=6, chunk_size=3, bound={"kind": "constant", "value": 0.05})
    camp = Campaign.from_spec(spec)
    out = run_verify(camp, tmp_path, progress=False)
    df = out.summary
    assert (df["verdict"] == "violation").all()
    r2 = f"dt/{spec.refine * spec.refine}"
    expected_reruns = len(df) + int(df["explanation"].str.contains(r2, regex=False).sum())
    timing = json.loads((tmp_path / "timings.json").read_text())
    assert timing["diagnostic_reruns"] == expected_reruns
    assert timing["runs_computed"] == 6 and timing["runs_per_s"] == pytest.approx(6 / timing["chunks_wall_s"], rel=1e-12)
    # the backend named is the one simulate_batch picks for the same runs
    _, x0s, res = camp.simulate_runs(camp.chunk_runs(0), pad_to=spec.chunk_size)
    backend = res.attrs["backend"]
    assert timing["backends"] == {f"{backend} ({res.attrs['backend_reason']})": 2}
    split = timing["split_s"]
    assert set(split) == {"compile", "run", "bounds", "diagnostics", "writing", "other"}
    assert all(v >= 0 for v in split.values()) and split["run"] > 0 and split["diagnostics"] > 0
    # disjoint parts of the session's wall time (rounded to ms each)
    assert sum(split.values()) == pytest.approx(timing["wall_s"], abs=6e-3)
    assert timing["chunks_wall_s"] < timing["wall_s"]
    report = (tmp_path / "report.md").read_text()
    assert f"Backend: {backend} (" in report and f"{expected_reruns} diagnostic reruns in 2 batches" in report
    assert "runs/s" in report and "Split of the wall time: compile" in report
    # a second session finds every chunk on disk: no batch is simulated, the reruns still are
    run_verify(camp, tmp_path, progress=False)
    again = json.loads((tmp_path / "timings.json").read_text())
    assert again["runs_computed"] == 0 and again["runs_per_s"] is None and again["backends"] == {}
    assert again["diagnostic_reruns"] == expected_reruns
    assert "no batch simulated this session" in (tmp_path / "report.md").read_text()


def test_campaign_backend_is_checked_and_used():
    spec = get_campaign("pd-double-integrator").spec
    with pytest.raises(ValueError, match=r"backend='fast': must be one of \('xla', 'native', 'auto'\)"):
        Campaign.from_spec(spec, backend="fast")
    camp = Campaign.from_spec(spec.with_(runs=2, chunk_size=2, t1=0.05), backend="xla")
    _, _, res = camp.simulate_runs(camp.chunk_runs(0))
    assert res.attrs["backend"] == "xla" and res.attrs["backend_reason"] == "requested"
    # a folder of XLA chunks is not resumed by a native campaign, nor by "auto"
    prints = {b: Campaign.from_spec(spec.with_(runs=2, chunk_size=2, t1=0.05), backend=b).fingerprint() for b in ("xla", "native", "auto")}
    assert len(set(prints.values())) == 3
    assert prints["auto"] == Campaign.from_spec(spec.with_(runs=2, chunk_size=2, t1=0.05)).fingerprint()


def test_verify_inside_a_recording_hands_it_compile_run_and_simulations(tmp_path):
    """``timebound reproduce`` records each paper; a verify session inside (the Panda paper's)
    hands it its compile and run seconds and its simulations (chunks and reruns), not its
    own categories."""
    from timebound import walltime

    spec = get_campaign("pd-double-integrator").spec.with_(runs=4, chunk_size=2, bound={"kind": "constant", "value": 0.05})
    with walltime.recording() as rec:
        out = run_verify(Campaign.from_spec(spec), tmp_path, progress=False)
    split = out.timing["split_s"]
    assert len(rec.simulations) == 2 + out.timing["diagnostic_batches"]
    assert sum(sm.runs for sm in rec.simulations) == 2 * 2 + out.timing["diagnostic_reruns"]
    assert rec.totals["run"] >= split["run"] - 2e-3 and rec.totals["run"] <= split["run"] + split["diagnostics"] + 2e-3
    assert "bounds" not in rec.totals and "writing" not in rec.totals


def test_call_method_calls_what_getattr_would():
    """Plain methods go through the class (no equinox bound-method module); static and class
    methods and an instance attribute shadowing a method are called as ``getattr`` gives them."""
    from timebound.verify.providers import call_method
    from timebound.verify.sampling import multisine_from

    class Block:
        @staticmethod
        def static(x):
            return x + 1

        @classmethod
        def klass(cls, x):
            return f"{cls.__name__}:{x}"

        def plain(self, x):
            return 2 * x

    b, shadowed = Block(), Block()
    shadowed.plain = lambda x: -x
    assert (call_method(b, "static", 1), call_method(b, "klass", 3), call_method(b, "plain", 4)) == (2, "Block:3", 8)
    assert call_method(shadowed, "plain", 4) == -4
    d = multisine_from({"amplitudes": np.array([[0.1, 0.2]]), "omegas": np.array([[1.0, 3.0]]), "phases": np.zeros((1, 2)),
                        "offset": np.array([0.05])})
    np.testing.assert_allclose(call_method(d, "amplitude_bound"), [0.35], rtol=1e-15)  # |0.05| + 0.1 + 0.2
    np.testing.assert_allclose(call_method(d, "rate_bound"), [0.7], rtol=1e-15)  # 0.1 * 1 + 0.2 * 3
