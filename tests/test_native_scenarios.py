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

Measured over the 68 packaged runs (2026-12-24): none is bit-identical, 66 agree to 1e-12
(most to 1e-15), and two loops amplify rounding beyond it (``AMPLIFIED``: the reason and the
measured figure). For those the plant state after the first tick must still agree to 1e-12 (the
RK4 step is checked before any amplification; the law's output there is the ill-conditioned
quantity itself), and the 200-tick run is held to the figure.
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
#: runs whose loop amplifies the backends' rounding differences: (tolerance relative to each
#: signal's magnitude, why); each figure is the measured deviation after 200 ticks, rounded up
AMPLIFIED = {
    "zhao2010/case1:ftsc": (1e-2, "FTSC (7) from x(0) = 0: joint 2's error starts at exactly 0, where the law's "
                                  "|e|^alpha terms (alpha = 3/5) are not Lipschitz; the backends' 1e-20 differences of "
                                  "q2' at tick 1 grow to 1.6e-3 of the peak torque by tick 200"),
    "wang2024/reaching:law13_s10": (1e-11, "the FTDO estimate varpi_hat differentiates the velocity with a high gain; "
                                           "at S(0) = 10 the backends' 1e-12 differences of u (peak 996 N m) become "
                                           "3.7e-12 of its peak"),
}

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
    rtol = AMPLIFIED.get(f"{sid}:{case}", (RTOL, ""))[0]
    if rtol != RTOL:  # the first tick, before any amplification, to rounding
        one = dataclasses.replace(cfg, t1=cfg.t0 + cfg.tick, save_every=1)
        _assert_backends_agree(simulate(system, x0, one, backend="native"), simulate(system, x0, one, backend="xla"), RTOL, f"{sid}:{case} tick 1",
                               signals=("x", "q", "qd", "e"))
    cfg = _short(cfg)
    _assert_backends_agree(simulate(system, x0, cfg, backend="native"), simulate(system, x0, cfg, backend="xla"), rtol, f"{sid}:{case}")


def _assert_backends_agree(rn, rx, rtol: float, what: str, signals: tuple[str, ...] | None = None) -> None:
    assert rx.attrs["backend"] == "xla" and rn.attrs["backend"] == "native"
    assert rn.status == rx.status and rn.t_fail == rx.t_fail
    np.testing.assert_array_equal(rn.time, rx.time)
    assert sorted(rn.signals) == sorted(rx.signals)
    for k in rx.signals if signals is None else [k for k in signals if k in rx.signals]:
        a, b = np.asarray(rn[k], float), np.asarray(rx[k], float)
        scale = max(1.0, float(np.nanmax(np.abs(b)))) if np.isfinite(b).any() else 1.0
        np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * scale, err_msg=f"{what} signal {k}")
    if signals is not None:  # only those signals (the first tick of an AMPLIFIED run)
        return
    np.testing.assert_allclose(rn.u_peak, rx.u_peak, rtol=rtol, atol=rtol * max(1.0, float(np.max(np.abs(rx.u_peak)))))
    np.testing.assert_array_equal(rn.settling_online, rx.settling_online)


def test_auto_is_the_default_and_records_why():
    system, x0, cfg = load_scenario("verify/double_integrator_pd").build()
    cfg = _short(cfg)
    r = simulate(system, x0, cfg)
    want = "native" if native.native_available() else "xla"
    assert r.attrs["backend"] == want
    assert r.attrs["backend_reason"].startswith("auto: ")
    assert simulate(system, x0, cfg, backend="xla").attrs["backend_reason"] == "requested"
