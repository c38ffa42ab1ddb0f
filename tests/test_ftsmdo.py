"""FTSMDO (20)-(25) of auv2019: bound (12) test vectors, Lemma 3 in isolation, the identity
sigma' = u_in + D = D - D_hat in the AUV loop with dead-zone, initialisation."""

from __future__ import annotations

import numpy as np
import pytest

import timebound as tb
from spec_vectors import SV, printed_tol
from timebound import bounds, metrics
from timebound.actuators import DeadZone
from timebound.controllers.adaptive_smc import AdaptiveFixedTimeSMC, attach_oracle
from timebound.observers.ftsmdo import FTSMDO, LumpedChainModel, SlidingAuxiliary
from timebound.papers.auv2019 import lemma3_run, lumped_disturbance
from timebound.plants import IntegratorChain
from timebound.plants.auv import AUVDepthPlane
from timebound.signals import Sinusoid, SinusoidalDisturbance


def test_bound_12_spec_vectors():
    for v in SV["catalogue"]["entry12"][:2]:  # the two vectors of docs/papers/auv2019.md §12 item 1
        assert bounds.fixed_time_super_twisting_bound(*v["params"]).value == pytest.approx(v["value"], abs=2 * printed_tol(v))
    seed = bounds.fixed_time_super_twisting_bound(4, 8, 6, 1.5, 0)
    assert not seed.applicable and seed.reason.startswith("not applicable, because")
    assert "eta" in bounds.fixed_time_super_twisting_bound(4, 8, 6, 1.5, 6.64).reason
    # smallest admissible phi1 for eta = 6, L = 0 is 4.73 (docs/papers/auv2019.md §3), printed to 0.01
    v = SV["auv2019"]["smallest_phi1_eta6_L0"]
    assert not bounds.fixed_time_super_twisting_bound(v["value"] - 2 * printed_tol(v), 8, 6, 1.5, 0).applicable
    assert bounds.fixed_time_super_twisting_bound(v["value"] + 2 * printed_tol(v), 8, 6, 1.5, 0).applicable


def test_bound_12_seed_eps_is_not_the_minimiser():
    """docs/papers/auv2019.md §0.3: the first factor of (12) is minimised at (phi1/phi2)^(1/(p-1/2)) = 0.5, not at the
    seed's (phi1/phi2)^(1/(p+1/2)) = 0.707 (phi1 = 4, phi2 = 8, p = 1.5): 0.7071 vs 0.7177."""
    from timebound.papers.auv2019 import first_factor_12

    v = SV["auv2019"]["first_factor_12"]
    assert first_factor_12(v["phi1"], v["phi2"], v["p"], v["eps_star"]) == pytest.approx(v["at_eps_star"], abs=printed_tol(v))
    assert first_factor_12(v["phi1"], v["phi2"], v["p"], v["eps_printed"]) == pytest.approx(v["at_eps_printed"], abs=printed_tol(v))
    # eps* = (phi1/phi2)^(1/(p-1/2)) = 0.5 gives 1/(phi2 (p-1) eps^(p-1)) + 2 eps^(1/2)/phi1 = 1/sqrt(2) exactly
    assert first_factor_12(4, 8, 1.5, 0.5) == pytest.approx(2**-0.5, rel=1e-12)
    grid = np.geomspace(1e-3, 1e3, 20001)
    assert grid[np.argmin([first_factor_12(4, 8, 1.5, e) for e in grid])] == pytest.approx(0.5, rel=1e-3)
    star = bounds.fixed_time_super_twisting_bound(9.456, 8, 6, 1.5, 0)
    seed = bounds.fixed_time_super_twisting_bound(9.456, 8, 6, 1.5, 0, eps="seed")
    assert seed.details["eps"] == pytest.approx((9.456 / 8) ** 0.5, rel=1e-12)
    assert star.details["eps"] == pytest.approx(9.456 / 8, rel=1e-12)
    assert seed.value > star.value
    with pytest.raises(ValueError, match="eps="):
        bounds.fixed_time_super_twisting_bound(9.456, 8, 6, 1.5, 0, eps="optimal")


def test_lemma3_bound_holds_for_zeta0_zero_only():
    """Gains satisfying (12): the bound holds for zeta0 = y(0) + D(0) = 0, whatever x0; with
    zeta0 = 10 zeta cannot vanish before |zeta0|/(eta + L) = 10/6 s > (12) (docs/papers/auv2019.md §0.2)."""
    T12 = bounds.fixed_time_super_twisting_bound(9.456, 8, 6, 1.5, 0).value
    for x0 in (1.0, -100.0):
        r = lemma3_run(9.456, 8.0, 6.0, 1.5, x0, 0.0, t1=4.0)
        assert metrics.settling_time(r.time, r["sigma"], 1e-3) <= T12
    r = lemma3_run(9.456, 8.0, 6.0, 1.5, 0.0, 10.0, t1=4.0)
    zeta = r["observer_y"] + 10.0
    assert metrics.settling_time(r.time, zeta, 1e-3) >= (10.0 - 1e-3) / 6.0
    assert metrics.settling_time(r.time, r["sigma"], 1e-3) > T12


def _auv_loop(initial="Z_zero", eta=6.0, dead_zone=True):
    plant = AUVDepthPlane()
    model = LumpedChainModel(AUVDepthPlane(), 1.0)
    ref = Sinusoid(1.0, 1.0, offset=5.0)
    obs = FTSMDO(SlidingAuxiliary([1.0, 2.0], model, ref, initial), 4.0, 8.0, eta, 1.5)
    ctrl = AdaptiveFixedTimeSMC(model, [6.0, 11.0, 6.0], [6.0, 11.0, 6.0])
    act = DeadZone(1.0, 6.0, -5.0) if dead_zone else DeadZone(1.0, 0.0, 0.0)
    return attach_oracle(tb.ClosedLoop(plant=plant, controller=ctrl, reference=ref, observer=obs, actuator=act,
                                       disturbance=SinusoidalDisturbance(1000.0)))


def test_sigma_dot_equals_estimation_error_with_dead_zone():
    """(23) is built so that sigma' = u_in + D, i.e. sigma' = D - D_hat, with D = g h_dz(v) + d
    recomputed from the recorded commanded and applied inputs (independent of the observer)."""
    loop = _auv_loop()
    cfg = tb.SimConfig(t1=4.0, dt=5e-4, mode="continuous")
    r = tb.simulate(loop, np.array([0.0, 0.0, 1.0]), cfg)
    D = lumped_disturbance(loop.plant, r, 1.0)
    err = D - r["d_hat"][:, 0]
    sdot = np.gradient(r["sigma"], r.time)
    assert np.max(np.abs(D)) > 10  # the dead-zone term is active
    m = r.time > 0.05
    # central differences: O(dt^2) on smooth stretches, O(1) only at the kinks of D (band crossings)
    close = np.abs(sdot[m] - err[m]) < 1e-2 * (1 + np.abs(err[m]))
    assert close.mean() > 0.98
    # Z(0) = 0 reading: sigma(0) = S0(0) = c1 (z0 - 5) + c2 (w0 - 1) + (p0 - 0)
    assert r["sigma"][0] == pytest.approx(1.0 * (0 - 5) + 2.0 * (0 - 1) + 1.0, abs=1e-12)


def test_initial_sigma_options_and_validation():
    model = LumpedChainModel(IntegratorChain(3))
    x0 = np.array([0.3, -0.2, 0.1])
    zero = SlidingAuxiliary([1.0, 2.0], model, None, "sigma_zero")
    assert float(zero.sigma(zero.Z0(x0), x0)) == pytest.approx(0.0, abs=1e-15)
    z = SlidingAuxiliary([1.0, 2.0], model, None, "Z_zero")
    assert float(z.Z0(x0)) == pytest.approx(0.0, abs=1e-15) and z.initial == "Z_zero"
    with pytest.raises(ValueError, match="Hurwitz"):
        SlidingAuxiliary([1.0, -2.0], model)
    with pytest.raises(ValueError, match="must be 2 coefficients"):
        SlidingAuxiliary([1.0], model)
    with pytest.raises(ValueError, match="initial"):
        SlidingAuxiliary([1.0, 2.0], model, None, "zero")
    with pytest.raises(ValueError, match="p="):
        FTSMDO(zero, 4.0, 8.0, 6.0, 1.0)
    with pytest.raises(ValueError, match="eta="):
        FTSMDO(zero, 4.0, 8.0, 0.0, 1.5)


def _lemma3_loop(initial: str, actuator=None, disturbance=None, model_plant=None, m: float = 1.0):
    """The FTSMDO (catalogue gains phi1 = 9.456, eta = 6: (12) applies at L = 0) on a triple
    integrator with a zero controller."""
    from timebound.controllers import ZeroControl
    from timebound.signals import Constant
    from timebound.sim import ClosedLoop

    plant = IntegratorChain(3)
    aux = SlidingAuxiliary([1.0, 2.0], LumpedChainModel(model_plant or plant, m), reference=Constant([0.0]), initial=initial)
    obs = FTSMDO(aux, 9.456, 8.0, 6.0, 1.5)
    kw = {} if actuator is None else {"actuator": actuator}
    return ClosedLoop(plant=plant, controller=ZeroControl(1), reference=Constant([0.0]), observer=obs, disturbance=disturbance, **kw)


def test_lemma3_initial_conditions_are_hypotheses_of_the_guarantee():
    """auv2019 states (12) for sigma(0) = 0 and y(0) + D(0) = 0 only (catalogue entry 12): with
    initial = "sigma_zero" and a disturbance-free, ideal, exact loop both hold and (12) = T12
    applies; with "Z_zero" sigma(0) = S0(0) = c1 e1 + c2 e2 + e3 per run and the bound does not."""
    from timebound.verify.providers import context_for

    x0s = np.array([[1.0, 0.0, 0.0], [0.5, -1.0, 2.0]])
    T12 = bounds.fixed_time_super_twisting_bound(9.456, 8, 6, 1.5, 0).value
    loop = _lemma3_loop("sigma_zero")
    g = loop.observer.settling_guarantee(x0s, context_for(loop, 0.0, 5.0, 1e-3, "d_hat error"))
    names = [h.name for h in g.hypotheses]
    assert names[-2:] == ["sigma(0) = 0", "y(0) + D(0) = 0"]
    assert g.applicable.all() and np.allclose(g.bound, T12, rtol=0, atol=0)
    loop = _lemma3_loop("Z_zero")
    g = loop.observer.settling_guarantee(x0s, context_for(loop, 0.0, 5.0, 1e-3, "d_hat error"))
    assert not g.applicable.any() and np.isinf(g.bound).all()
    S0 = x0s @ np.array([1.0, 2.0, 1.0])  # 1, 0.5 - 2 + 2 = 0.5
    for i, s0 in enumerate(S0):
        assert g.failed(i).name == "sigma(0) = 0" and f"sigma(0) = {s0:.6g} (initial = 'Z_zero'" in g.reasons[i]
    assert g.value is not None and np.allclose(g.value, T12)  # what a study that waives them sees


@pytest.mark.parametrize(
    "change, words",
    [
        ({"actuator": DeadZone(1.0, 0.1, -0.1)}, "the actuator (DeadZone) is not ideal"),
        ({"m": 0.8}, "dead-zone slope m = 0.8 != 1"),
        ({"disturbance": SinusoidalDisturbance(0.5, 1.0)}, "the loop's disturbance is not known to be zero"),
        ({"model_plant": IntegratorChain(3, f=lambda t, x: -x[0])}, "the observer's model differs from the plant"),
    ],
)
def test_y0_plus_D0_is_established_only_for_a_known_zero_lumped_disturbance(change, words):
    from timebound.verify.providers import context_for

    loop = _lemma3_loop("sigma_zero", **change)
    g = loop.observer.settling_guarantee(np.array([[1.0, 0.0, 0.0]]), context_for(loop, 0.0, 5.0, 1e-3, "d_hat error"))
    h = next(h for h in g.hypotheses if h.name == "y(0) + D(0) = 0")
    assert not h.holds[0] and words in h.detail[0] and not g.applicable[0]


def test_verify_derives_L_from_a_scenario_sinusoid_on_an_integrator_chain():
    """On the integrator chain with the exact model, an ideal actuator and m = 1 the lumped
    disturbance is w itself, so L = sup|w'| = a omega of the loop's sinusoid (0.5 x 2 = 1):
    (12) is evaluated at L = 1, and fails once a omega >= eta = 6."""
    from timebound.verify.providers import context_for

    x0 = np.array([[1.0, 0.0, 0.0]])
    loop = _lemma3_loop("sigma_zero", disturbance=SinusoidalDisturbance(0.5, 2.0))
    g = loop.observer.settling_guarantee(x0, context_for(loop, 0.0, 5.0, 1e-3, "d_hat error"))
    known = next(h for h in g.hypotheses if h.name == "L >= sup |D'| known")
    assert known.holds[0] and "L = 1 bounds |D'| (D = w" in known.detail[0]
    assert g.value[0] == pytest.approx(bounds.fixed_time_super_twisting_bound(9.456, 8, 6, 1.5, 1.0).value, rel=1e-15)
    fast = _lemma3_loop("sigma_zero", disturbance=SinusoidalDisturbance(0.5, 13.0))  # L = 6.5 > eta = 6
    g = fast.observer.settling_guarantee(x0, context_for(fast, 0.0, 5.0, 1e-3, "d_hat error"))
    gains = next(h for h in g.hypotheses if h.name == "eta > L and phi1 > M h(phi1)")
    assert not gains.holds[0] and np.isinf(g.bound[0])
    dz = _lemma3_loop("sigma_zero", disturbance=SinusoidalDisturbance(0.5, 2.0), actuator=DeadZone(1.0, 0.1, -0.1))
    g = dz.observer.settling_guarantee(x0, context_for(dz, 0.0, 5.0, 1e-3, "d_hat error"))
    assert g.failed(0).name == "L >= sup |D'| known"  # behind a dead-zone D is not w: no L
