"""Every packaged scenario on both backends: the generated C equals the XLA path.

Independent sources: two compilers of one tick definition. XLA compiles the jitted
``lax.scan``; :mod:`timebound.sim.jaxpr_to_c` writes the traced tick as scalar C (IEEE
double, ``-ffp-contract=off``, operations in jaxpr order) and ``cc`` compiles it. They share
no code below the jaxpr, so agreement to rounding is a test of the translation of every
primitive the package's blocks use (the URDF dynamics included: no gather, no scatter).

Tolerance: 1e-12 relative to each signal's magnitude over a short horizon (the first
``N_TICKS`` ticks, every saved sample); XLA may reassociate a reduction or call libm/LAPACK
with a different operation order, so equality holds to rounding, not bit for bit (the
measured figure is stated in the issue-18 note). Statuses, failure times and the online
settling times must be equal. The Panda and most paper scenarios are marked slow (a C and an
XLA compile each); the default run keeps two small loops.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import timebound  # noqa: F401  (float64)
from timebound.scenarios import load_scenario, packaged_scenarios
from timebound.sim import native, simulate

N_TICKS = 200
RTOL = 1e-12
QUICK = {"demo/computed_torque", "verify/double_integrator_pd"}

needs_cc = pytest.mark.skipif(not native.native_available(), reason="no C compiler on PATH")


def _cases():
    out = []
    for sid in packaged_scenarios():
        scen = load_scenario(sid)
        names = scen.case_names() or [None]
        for case in names:
            marks = [] if sid in QUICK else [pytest.mark.slow]
            out.append(pytest.param(sid, case, id=f"{sid}:{case}", marks=marks))
    return out


def _short(cfg):
    ticks = min(cfg.n_ticks, N_TICKS)
    t1 = cfg.t0 + ticks * cfg.tick
    save_every = max(1, min(cfg.save_every, ticks))
    while ticks % save_every:
        save_every -= 1
    return dataclasses.replace(cfg, t1=t1, save_every=save_every)


@needs_cc
@pytest.mark.parametrize("sid, case", _cases())
def test_scenario_native_equals_xla(sid, case):
    scen = load_scenario(sid)
    if case is not None:
        scen = scen.case(case)
    system, x0, cfg = scen.build()
    cfg = _short(cfg)
    rx = simulate(system, x0, cfg, backend="xla")
    rn = simulate(system, x0, cfg, backend="native")
    assert rx.attrs["backend"] == "xla" and rn.attrs["backend"] == "native"
    assert rn.status == rx.status and rn.t_fail == rx.t_fail
    np.testing.assert_array_equal(rn.time, rx.time)
    assert sorted(rn.signals) == sorted(rx.signals)
    for k in rx.signals:
        a, b = np.asarray(rn[k], float), np.asarray(rx[k], float)
        scale = max(1.0, float(np.nanmax(np.abs(b)))) if np.isfinite(b).any() else 1.0
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL * scale, err_msg=f"{sid}:{case} signal {k}")
    np.testing.assert_allclose(rn.u_peak, rx.u_peak, rtol=RTOL, atol=RTOL * max(1.0, float(np.max(np.abs(rx.u_peak)))))
    np.testing.assert_array_equal(rn.settling_online, rx.settling_online)


def test_auto_is_the_default_and_records_why():
    system, x0, cfg = load_scenario("verify/double_integrator_pd").build()
    cfg = _short(cfg)
    r = simulate(system, x0, cfg)
    want = "native" if native.native_available() else "xla"
    assert r.attrs["backend"] == want
    assert r.attrs["backend_reason"].startswith("auto: ")
    assert simulate(system, x0, cfg, backend="xla").attrs["backend_reason"] == "requested"
