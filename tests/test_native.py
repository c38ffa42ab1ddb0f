"""Native backend (`backend="native"`): the simulator's tick traced to a jaxpr, translated to C
(:mod:`timebound.sim.jaxpr_to_c`) and compiled with ``cc`` (:mod:`timebound.sim.native`).

Independent sources: the XLA path (same definition of every block, different compiler and
evaluation) and the hand-written C reference of the RFTSC-2link workload in
``benchmarks/rftsc_ref.c`` (written from docs/papers/zhao2010.md, Zhao et al. ~2010, law (17) with the
singularity rule (8), Case 4 of Section 4; it shares no code with timebound).
Skipped when there is no C compiler; the default (XLA) path never needs one.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import timebound as tb
from timebound.plants import IntegratorChain
from timebound.scenarios import load_scenario
from timebound.signals import Constant
from timebound.sim import ProgramCache, native, use_program_cache

needs_cc = pytest.mark.requires_cc  # conftest.py: skipped without a C compiler


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory):
    with use_program_cache(ProgramCache(tmp_path_factory.mktemp("native_cache"))):
        yield


@pytest.fixture(scope="module")
def case4():
    """Zhao et al. Case 4 (RFTSC, K = 1.8, alpha = 3/5, 10 sin(100 t) on 3.5-5 s), shortened
    to 4 s at dt = 1e-3 so that the disturbance window starts inside the run."""
    system, x0, cfg = load_scenario("zhao2010/case4").case("rftsc").build()
    return system, np.asarray(x0, dtype=float), dataclasses.replace(cfg, t1=4.0, dt=1e-3, save_every=10)


def _assert_results_close(a, b, rtol):
    assert a.status == b.status
    assert a.t_fail == b.t_fail
    np.testing.assert_array_equal(a.time, b.time)
    assert sorted(a.signals) == sorted(b.signals)
    for k in a.signals:
        np.testing.assert_allclose(a[k], b[k], rtol=rtol, atol=rtol * max(1.0, float(np.nanmax(np.abs(a[k])))), err_msg=k)
    np.testing.assert_allclose(a.u_peak, b.u_peak, rtol=rtol)
    np.testing.assert_array_equal(a.settling_online, b.settling_online)


@needs_cc
def test_single_run_equals_xla_and_c_reference(case4):
    system, x0, cfg = case4
    rx = tb.simulate(system, x0, cfg, backend="xla")
    rn = tb.simulate(system, x0, cfg, backend="native")
    assert rx.attrs["backend"] == "xla" and rn.attrs["backend"] == "native"
    assert rn.status == "ok"
    # strict build: IEEE double in the jaxpr's order; only libm vs XLA's sin/cos/pow differ
    _assert_results_close(rx, rn, rtol=1e-12)
    # the paper's printed peak torques for RFTSC, Case 4: 59 / 28 N m (docs/papers/zhao2010.md C10)
    np.testing.assert_allclose(rn.u_peak, [59.0, 28.0], atol=1.0)

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    try:
        from reference import CReference, Workload
    finally:
        sys.path.pop(0)
    ref = CReference(Path(native.cache_dir()) / "ref", vector=False)
    w = dataclasses.replace(Workload(), t1=cfg.t1)
    xf, upk, traj = ref.single(w, cfg.dt, x0, save_every=cfg.save_every)
    np.testing.assert_allclose(np.concatenate([rn["q"], rn["qd"]], axis=1), traj, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rn.u_peak, upk, rtol=1e-9)


@needs_cc
def test_batch_equals_xla(case4):
    system, _, cfg = case4
    rng = np.random.default_rng(7)
    x0s = np.zeros((5, 4))  # 5 runs: one partial chunk of lanes
    x0s[:, :2] = rng.uniform(-2.0, 2.0, (5, 2))
    bn = tb.simulate_batch(system, x0s, cfg, backend="native")
    assert bn.attrs["backend"] == "native"
    assert bn.status_names == ["ok"] * 5
    # the XLA batch is a loop of XLA runs (tests/test_sim.py); the runs reuse one compilation.
    # The vectorised build uses glibc's vector libm (<= 4 ulp): agreement to rounding, not bits.
    for i in range(5):
        _assert_results_close(tb.simulate(system, x0s[i], cfg, backend="xla"), bn[i], rtol=1e-9)


@needs_cc
def test_statuses_of_failing_runs_match_xla():
    # x'' = u + log(1 + x): the run reaching x <= -1 goes NaN; negative kp diverges
    plant = IntegratorChain(2, f=lambda t, x: jnp.log1p(x[0]))
    systems = [tb.ClosedLoop(plant=plant, controller=tb.PD(kp, 2.0), reference=Constant([0.0])) for kp in (4.0, 4.0, -400.0)]
    x0s = np.array([[0.5, 0.0], [-0.5, -20.0], [0.1, 0.0]])
    cfg = tb.SimConfig(t1=3.0, dt=1e-3, save_every=10)
    stacked = tb.stack_systems(systems)
    bx = tb.simulate_batch(stacked, x0s, cfg, vary_system=True, backend="xla")
    bn = tb.simulate_batch(stacked, x0s, cfg, vary_system=True, backend="native")
    assert bn.status_names == bx.status_names == ["ok", "non_finite", "diverged"]
    np.testing.assert_array_equal(bn.t_fail, bx.t_fail)
    assert np.isnan(bn[1]["x"][-1]).all() and np.isnan(bn[2]["x"][-1]).all()
    np.testing.assert_allclose(bn[0]["x"], bx[0]["x"], rtol=1e-12, atol=1e-14)
    # one run, outside a batch: a status, not an exception
    rn = tb.simulate(systems[2], x0s[2], cfg, backend="native")
    assert rn.status == "diverged" and rn.t_fail == bx.t_fail[2]


def test_backend_argument_and_missing_compiler(monkeypatch):
    system = tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(4.0, 2.0), reference=Constant([0.0]))
    cfg = tb.SimConfig(t1=0.1, dt=1e-2)
    with pytest.raises(ValueError, match="backend='fortran'"):
        tb.simulate(system, [1.0, 0.0], cfg, backend="fortran")
    monkeypatch.setattr(native, "compiler", lambda: None)
    with pytest.raises(RuntimeError, match="C compiler"):
        tb.simulate(system, [1.0, 0.0], cfg, backend="native")
    r = tb.simulate(system, [1.0, 0.0], cfg)  # the default, auto, falls back to XLA
    assert r.attrs["backend"] == "xla" and r.status == "ok"
    assert r.attrs["backend_reason"] == "auto: no C compiler on PATH ($CC or cc)"
    b = tb.simulate_batch(system, np.array([[1.0, 0.0], [0.5, 0.0]]), cfg, backend="auto")
    assert b.attrs["backend"] == "xla"


@needs_cc
def test_native_program_reuses_one_build_for_new_values(case4):
    """Array leaves are run-time inputs: new gains or initial states need no new build."""
    system, x0, cfg = case4
    cfg = dataclasses.replace(cfg, t1=0.5)
    p1 = native.build(system, cfg)
    faster = jax.tree.map(lambda a: a * 1.1 if eqx_is_float(a) else a, system)
    assert native.build(faster, cfg) is p1


def eqx_is_float(a):
    return isinstance(a, jax.Array) and jnp.issubdtype(a.dtype, jnp.floating)


@needs_cc
def test_library_cache_is_keyed_by_the_traced_program(case4, tmp_path):
    """A second program of the same loop finds the library by the hash of its traced programs
    and is not translated again; a changed config is a different program and key."""
    with use_program_cache(ProgramCache(tmp_path)):
        _library_cache_is_keyed_by_the_traced_program(case4, tmp_path)


def _library_cache_is_keyed_by_the_traced_program(case4, tmp_path):
    system, x0, cfg = case4
    cfg = dataclasses.replace(cfg, t1=0.2)
    p1 = native.NativeProgram(system, cfg)
    p1.compile()
    assert p1.timings["cached"] is False and p1.timings["translate_s"] > 0
    assert list(tmp_path.glob("*.so")) and not list(tmp_path.glob("*.lock"))  # the build lock is gone after the build
    p2 = native.NativeProgram(system, cfg)
    assert p2.key == p1.key and p2.timings["translate_s"] == 0.0
    p2.compile()
    assert p2.timings["cached"] is True and p2._source is None  # never translated
    r1, r2 = p1.run(system, x0), p2.run(system, x0)
    for a, b in zip(jax.tree.leaves(r1["final_state"]), jax.tree.leaves(r2["final_state"])):
        np.testing.assert_array_equal(a, b)
    p3 = native.NativeProgram(system, dataclasses.replace(cfg, dt=cfg.dt / 2))
    assert p3.key != p1.key


def test_negative_zero_addends_are_dropped_exactly():
    """The translator drops a literal -0.0 addend (the masked-out terms of the URDF tree sums)
    and keeps a +0.0 one. The rule is IEEE's: x + (-0.0) is x bit for bit for every x (signed
    zeros, infinities, NaN), which NumPy's own float64 addition confirms, while 0.0 + (-0.0)
    is +0.0, so x + 0.0 is not x for x = -0.0."""
    from timebound.sim.jaxpr_to_c import CFunctionWriter, CValue

    xs = np.array([-0.0, 0.0, 1.5, -2.0, np.inf, -np.inf, np.nan])
    np.testing.assert_array_equal(np.signbit(xs + -0.0), np.signbit(xs))
    assert np.all((xs + -0.0 == xs) | np.isnan(xs)) and np.isnan(xs[-1] + -0.0)
    assert not np.signbit(np.float64(-0.0) + 0.0)  # so +0.0 must stay an addition

    def masked_sum(x):
        mask = np.array([[True, False, True], [False, False, False]])
        return jnp.sum(jnp.where(mask, x[None, :], -0.0), axis=1)

    atoms = CValue(np.array(["x0", "x1", "x2"], dtype=object), np.float64)
    w = CFunctionWriter()
    (total,) = w.run(jax.make_jaxpr(masked_sum)(jnp.zeros(3)), [atoms])
    assert w.lines == [f"    const double {total.atoms[0]} = (x0 + x2);"]  # one addition; x1 is never read
    empty = w.const_value(total.atoms[1])
    assert empty == 0.0 and np.signbit(empty)  # an empty sum is the literal -0.0
    w = CFunctionWriter()
    (plus_zero,) = w.run(jax.make_jaxpr(lambda x: x + 0.0)(jnp.zeros(3)), [atoms])
    assert len(w.lines) == 3 and all(a not in ("x0", "x1", "x2") for a in plus_zero.atoms)  # x + 0.0 is computed


@needs_cc
def test_run_time_table_lookups_equal_xla_and_clamp_as_xla():
    """``lax.dynamic_slice`` with a run-time index: a table among the program's inputs (the
    held noise of seed 003, read where it lies in the parameter buffer, in a single run and
    in a ``vary_system`` batch) and a table computed in the tick (copied to a local array),
    with start indices below 0 and past the end, which XLA clamps to ``[0, n - size]``."""
    from timebound.signals import AbstractDisturbance, HeldGaussianNoise

    def computed_table(t, x):
        table = jnp.arange(6.0) * x[0] + jnp.cos(jnp.arange(6.0))
        i = jnp.floor(10.0 * t).astype(jnp.int32) - 3  # -3 .. 16 over the run: clamped both ways
        return jax.lax.dynamic_slice(table, (i,), (2,))[1:] * 0.1

    class NoisePlusTable(AbstractDisturbance):
        noise: HeldGaussianNoise

        def __call__(self, t, x):
            return self.noise(t, x) + computed_table(t, x)

    def loop(seed):
        noise = HeldGaussianNoise(jax.random.PRNGKey(seed), 0.5, hold=0.05, t_max=1.0)  # held past t_max
        return tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(4.0, 2.0), reference=Constant([0.0]),
                             disturbance=NoisePlusTable(noise))

    cfg = tb.SimConfig(t1=1.6, dt=1e-3, save_every=5)
    rx = tb.simulate(loop(0), [1.0, 0.0], cfg, backend="xla")
    rn = tb.simulate(loop(0), [1.0, 0.0], cfg, backend="native")
    np.testing.assert_allclose(rn["x"], rx["x"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(rn["u"], rx["u"], rtol=1e-12, atol=1e-14)
    stacked = tb.stack_systems([loop(s) for s in (1, 2, 3)])
    x0s = np.array([[1.0, 0.0], [-0.5, 0.2], [0.0, 1.0]])
    bx = tb.simulate_batch(stacked, x0s, cfg, vary_system=True, backend="xla")
    bn = tb.simulate_batch(stacked, x0s, cfg, vary_system=True, backend="native")
    for k in range(3):
        np.testing.assert_allclose(bn[k]["x"], bx[k]["x"], rtol=1e-12, atol=1e-14)
    # the three runs saw different noise tables: their trajectories differ
    assert np.abs(bn[1]["x"][-1] - bn[2]["x"][-1]).max() > 1e-6


@needs_cc
def test_a_large_table_input_is_read_in_place_not_element_by_element():
    """A reference's table among the program's inputs (the differentiated reference of
    auv2019, read at a run-time index by ``dynamic_slice``) is addressed where it lies in the
    parameter buffer: the generated C does not grow with the table's length (before, every
    element became one C temporary in each of the four functions: 6.4e5 lines and 80 s of
    ``cc`` for auv2019's 1.6e5-element table). Independent check of the values: the XLA
    path, to rounding."""
    from timebound.differentiators import DifferentiatedReference
    from timebound.signals import Sinusoid

    def loop(t_table):  # table of (t_table / dt + 1) x 3 x 1 samples
        ref = DifferentiatedReference(Sinusoid(1.0, omega=1.0, offset=0.5), order=3, t1=t_table, dt=1e-3)
        return tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(4.0, 2.0), reference=ref)

    cfg = tb.SimConfig(t1=0.4, dt=1e-3, save_every=10)
    sizes = {}
    for t_table in (0.5, 5.0):
        prog = native.NativeProgram(loop(t_table), cfg)
        n_table = int(loop(t_table).reference.table.size)
        sizes[n_table] = (len(prog.source), prog.source.count("\n"))
    (n_small, (b_small, l_small)), (n_large, (b_large, l_large)) = sorted(sizes.items())
    assert n_large >= 9 * n_small and n_large > 1.5e4
    assert l_large == l_small and b_large < 1.05 * b_small  # only offsets' digits differ
    assert l_large < n_large / 4  # far fewer lines than table elements (one per element before)
    system = loop(5.0)
    rx = tb.simulate(system, [0.5, 0.0], cfg, backend="xla")
    rn = tb.simulate(system, [0.5, 0.0], cfg, backend="native")
    assert rn.attrs["backend"] == "native"
    np.testing.assert_allclose(rn["x"], rx["x"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(rn["u"], rx["u"], rtol=1e-12, atol=1e-14)


@needs_cc
def test_concurrent_builds_of_one_program_are_safe(tmp_path):
    """Two builders of the same program at once (``reproduce --jobs 2``): one compiles, the
    other waits for it and reuses the library; every file is complete and no temporary is
    left behind. The source is written atomically (the former plain write could be read
    half-written by the other builder's ``cc``)."""
    import threading

    system, _, cfg = load_scenario("verify/double_integrator_pd").build()
    cfg = dataclasses.replace(cfg, t1=cfg.t0 + 50 * cfg.tick, save_every=10)
    progs = [native.NativeProgram(system, cfg) for _ in range(2)]
    assert progs[0].key == progs[1].key
    errors = []

    def build(p):
        try:
            p.compile(tmp_path)
        except BaseException as e:  # reported below
            errors.append(e)

    threads = [threading.Thread(target=build, args=(p,)) for p in progs]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert sorted(p.timings["cached"] for p in progs) == [False, True]  # one cc, one reuse
    key = progs[0].key
    assert sorted(f.name for f in tmp_path.iterdir()) == sorted(f"tb_{key}.{e}" for e in ("c", "so", "json"))
    assert (tmp_path / f"tb_{key}.c").read_text() == progs[0].source
    x0 = np.array([1.0, 0.0])
    a, b = (p.run(system, x0) for p in progs)
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    assert len(la) == len(lb) > 0
    for u, v in zip(la, lb):
        np.testing.assert_array_equal(np.asarray(u), np.asarray(v))
