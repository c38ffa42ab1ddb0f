"""Pre-trace cache of the native backend (:mod:`timebound.sim.pretrace_cache`): a rerun finds
its compiled library without tracing, and no change that alters the traced program can reuse
an entry.

Independent sources: the traced path (the same program built with the cache off, and the XLA
path) for the results of a hit; ``jax.make_jaxpr``/``jax.eval_shape`` call counts for "no
tracing"; the rule that array values are run-time inputs while static fields, shapes, the
config and the traced source are part of the program.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import timebound as tb
from timebound.plants import IntegratorChain
from timebound.signals import Constant
from timebound.sim import ProgramCache, native, program_cache, use_program_cache
from timebound.sim import pretrace_cache as pc

needs_cc = pytest.mark.requires_cc  # conftest.py: skipped without a C compiler

CFG = tb.SimConfig(t1=0.5, dt=1e-3, save_every=10)
X0 = np.array([1.0, -0.5])


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    """A program cache of this test's own (its memos empty, its disk cache in ``tmp_path``)."""
    # As in a fresh process: a module another test wrote (and imported) during this pytest run
    # would make every program uncacheable here (pc._digest's rule, tested on its own below).
    real = pc.user_module_files
    monkeypatch.setattr(pc, "user_module_files", lambda: {f for f in real() if os.stat(f).st_mtime < pc.IMPORTED_AT - 1.0})
    with use_program_cache(ProgramCache(tmp_path / "cache", pretrace=True)) as cache:
        yield cache


def _loop(kp=4.0, kd=2.0, *, feedforward=True, ref=(0.0,)):
    return tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(kp, kd, feedforward=feedforward), reference=Constant(list(ref)))


def _key(system, cfg=CFG, **kw):
    toolchain = native.toolchain()  # as NativeProgram passes it
    return pc.pretrace_key(system, cfg, batch=kw.get("batch", False), vary_system=kw.get("vary_system", False), toolchain=toolchain)


@pytest.fixture
def traces(monkeypatch):
    """Counts of ``jax.make_jaxpr`` and ``jax.eval_shape`` calls (every trace the native
    path makes goes through one of them)."""
    n = {"make_jaxpr": 0, "eval_shape": 0}
    for name in n:
        real = getattr(jax, name)

        def counted(*a, _real=real, _name=name, **k):
            n[_name] += 1
            return _real(*a, **k)

        monkeypatch.setattr(jax, name, counted)
    return n


def _assert_same(r1, r2):
    assert jax.tree.structure(r1) == jax.tree.structure(r2)
    for a, b in zip(jax.tree.leaves(r1), jax.tree.leaves(r2)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@needs_cc
def test_hit_traces_nothing_and_runs_the_same_program(traces, monkeypatch):
    """A second build of the same loop structure (new gains: run-time inputs) traces nothing,
    finds the library and gives the traced program's results bit for bit; ``simulate`` on a
    warm cache traces nothing either, and agrees with the XLA path."""
    system = _loop()
    p1 = native.NativeProgram(system, CFG)
    p1.compile()
    # traced: tick + record (one program), close + final record, init; the record's layout by eval_shape
    assert traces["make_jaxpr"] == 3 and "pretrace_hit" not in p1.timings
    traces["make_jaxpr"] = traces["eval_shape"] = 0
    other = _loop(kp=9.0, kd=5.0)  # other values, same program
    p2 = native.NativeProgram(other, CFG)
    p2.compile()
    assert traces == {"make_jaxpr": 0, "eval_shape": 0}
    assert p2.timings["pretrace_hit"] and p2.timings["cached"] and p2.key == p1.key and p2._source is None
    _assert_same(p1.run(other, X0), p2.run(other, X0))
    tb.simulate(other, X0, CFG, backend="native")  # loop check, recorded-scalar count: traced once
    with use_program_cache(program_cache().fresh()):  # as in a new process: no memo, the same disk cache
        traces["make_jaxpr"] = traces["eval_shape"] = 0
        r = tb.simulate(other, X0, CFG, backend="native")
        assert traces == {"make_jaxpr": 0, "eval_shape": 0}
        rx = tb.simulate(other, X0, CFG, backend="xla")
    np.testing.assert_allclose(r["x"], rx["x"], rtol=1e-12, atol=1e-14)
    # turned off: traced again, and the same library is found by the traced key
    with use_program_cache(ProgramCache(program_cache().directory, pretrace=False)):
        p3 = native.NativeProgram(other, CFG)
    assert traces["make_jaxpr"] == 3 and p3.key == p1.key and "pretrace_hit" not in p3.timings
    # the environment switch is read when a cache is made
    monkeypatch.setenv(pc.ENV, "0")
    assert not ProgramCache(program_cache().directory).pretrace and program_cache().pretrace


def test_key_changes_with_what_the_program_is_made_of():
    """Array values are run-time inputs (same key); a static field, a leaf's shape, the
    config, the program options and a baked-in closure constant each change the key."""
    base = _key(_loop())
    assert _key(_loop(kp=7.0, kd=0.5)) == base
    assert _key(_loop(feedforward=False)) != base  # static field
    assert _key(_loop(kp=[4.0, 4.0], kd=[2.0, 2.0], ref=(0.0, 0.0))) != base  # shapes
    assert _key(_loop(), dataclasses.replace(CFG, dt=5e-4)) != base
    assert _key(_loop(), dataclasses.replace(CFG, mode="continuous")) != base
    assert _key(_loop(), batch=True) != base and _key(_loop(), batch=True, vary_system=True) != _key(_loop(), batch=True)

    def loop_f(c):
        return tb.ClosedLoop(plant=IntegratorChain(2, f=lambda t, x: c * x[0]), controller=tb.PD(4.0, 2.0), reference=Constant([0.0]))

    assert _key(loop_f(1.0)) == _key(loop_f(1.0)) != _key(loop_f(2.0))  # closure cell: a constant


_USER_BLOCK = '''
import jax.numpy as jnp
from timebound.signals import AbstractReference


class UserRef(AbstractReference):
    value: object

    def __init__(self, value):
        self.value = jnp.asarray(value, dtype=float)

    def __call__(self, t):
        return self.value * (1.0 + {slope} * t)
'''


def _write_block(path, slope: float, mtime: float):
    path.write_text(_USER_BLOCK.format(slope=slope))
    os.utime(path, (mtime, mtime))  # written before "this process" (a rerun) started


def test_key_changes_with_the_source_of_a_user_block(tmp_path, monkeypatch):
    """Editing a user block's source file gives another key (in a new process, simulated by
    forgetting the per-process file digests); a file edited while a process runs makes the
    program uncacheable there (the loaded code may not be the code on disk)."""
    mod_dir = tmp_path / "user"
    mod_dir.mkdir()
    f = mod_dir / "tb_user_block_mod.py"
    _write_block(f, 0.0, 1.0e9)  # long before any process started
    monkeypatch.syspath_prepend(str(mod_dir))
    monkeypatch.setattr(program_cache(), "digests", {})
    mod = importlib.import_module("tb_user_block_mod")
    try:
        def loop():
            return tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(4.0, 2.0), reference=mod.UserRef([0.0]))

        k1 = _key(loop())
        assert _key(loop()) == k1
        _write_block(f, 0.5, 1.0e9 + 100.0)
        with pytest.raises(pc.Uncacheable, match="changed while this process ran"):
            _key(loop())
        program_cache().digests.clear()  # a new process
        mod = importlib.reload(mod)
        k2 = _key(loop())
        assert k2 != k1
        _write_block(f, 0.5, time.time() + 5)  # modified after the process started
        program_cache().digests.clear()
        with pytest.raises(pc.Uncacheable, match="modified after this process started"):
            _key(loop())
    finally:
        sys.modules.pop("tb_user_block_mod", None)


@needs_cc
def test_stale_or_missing_entries_fall_back_to_tracing(traces):
    """An entry whose library is gone is not used; a library removed between the lookup and
    the build is traced and built after all; a truncated entry is ignored; a loop with a
    class defined in a function (no importable name) is never cached. Results stay those of
    the XLA path."""
    system = _loop()
    p1 = native.NativeProgram(system, CFG)
    p1.compile()
    d = native.cache_dir()
    lib = d / f"tb_{p1.key}.so"
    entry = d / f"tb_pre_{_key(system)}.pkl"
    assert entry.exists()
    rx = tb.simulate(system, X0, CFG, backend="xla")
    # library gone before the lookup: traced
    lib.unlink()
    traces["make_jaxpr"] = 0
    p2 = native.NativeProgram(system, CFG)
    assert traces["make_jaxpr"] == 3 and "pretrace_hit" not in p2.timings
    p2.compile()
    # library gone after the lookup: traced and built at compile
    p3 = native.NativeProgram(system, CFG)
    assert p3.timings["pretrace_hit"] and not p3.traced
    lib.unlink()
    p3.compile()
    assert p3.traced and lib.exists() and p3.timings["cached"] is False
    np.testing.assert_allclose(p3.run(system, X0)["signals"]["x"], rx["x"], rtol=1e-12, atol=1e-14)
    # truncated entry: ignored
    entry.write_bytes(entry.read_bytes()[:20])
    traces["make_jaxpr"] = 0
    p4 = native.NativeProgram(system, CFG)
    assert traces["make_jaxpr"] == 3 and "pretrace_hit" not in p4.timings

    class LocalRef(Constant):
        pass

    local = tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(4.0, 2.0), reference=LocalRef([0.0]))
    with pytest.raises(pc.Uncacheable, match="not importable"):
        _key(local)
    before = set(os.listdir(d))
    p5 = native.NativeProgram(local, CFG)
    assert p5._prekey is None and not {f for f in set(os.listdir(d)) - before if f.startswith("tb_pre_")}
