"""FxTESDO (Gao et al. 2021, eq. (6); docs/papers/gao2021.md §3) and the linear ESO baseline.

Independent checks: closed forms of the exponent rule (C1) and of lambda_M for the point-mass
arm; Routh–Hurwitz of A(q) (C2) against its eigenvalues; the algebraic identity
"observer (6) minus plant = error system (8)" on random states (2 and 3 joints); exact
recovery of a constant disturbance; the closed-loop settling times of the spec's
independent numpy check (docs/papers/gao2021.md R4(b)); homogeneity of the 0-limit approximation against
catalogue entry 15 (docs/settling-time-bounds.md); the linear ESO against expm of its linear
error dynamics.
"""

from __future__ import annotations

import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from timebound.bounds import homogeneous_norm, homogeneous_scaling_bound
from timebound.controllers.inverse_dynamics import FxTIDTC
from timebound.math import is_hurwitz_polynomial
from timebound.observers.eso import (
    GainConditionError,
    GainConditionWarning,
    LinearESO,
    eso_error_matrix,
    inverse_inertia_bounds,
)
from timebound.observers.fxtesdo import FxTESDO, observer_exponents
from timebound.plants import point_mass_arm
from timebound.plants.manipulator import Manipulator
from timebound.signals import Constant, Sinusoid, SinusoidalDisturbance
from timebound.sim import ClosedLoop, SimConfig, simulate, simulate_batch, stack_systems

LAM_M = 3 + 2 * np.sqrt(2)  # max eigenvalue of M^-1 for the unit point-mass arm, at q2 = 0


def three_link_arm(m=(1.0, 0.8, 0.5), l=(1.0, 0.8, 0.6), g=9.8) -> Manipulator:
    """Planar 3-link arm, point masses at the link tips: ``M = sum m_i J_i^T J_i``,
    ``G = dP/dq`` (Christoffel Coriolis). Independent of the two-link formulas."""
    m, l = jnp.asarray(m), jnp.asarray(l)

    def tips(q):
        a = jnp.cumsum(q)
        return jnp.cumsum(l * jnp.cos(a)), jnp.cumsum(l * jnp.sin(a))

    def mass_matrix(q):
        Jx = jax.jacfwd(lambda q: tips(q)[0])(q)
        Jy = jax.jacfwd(lambda q: tips(q)[1])(q)
        return jnp.einsum("i,ij,ik->jk", m, Jx, Jx) + jnp.einsum("i,ij,ik->jk", m, Jy, Jy)

    def gravity(q):
        return jax.grad(lambda q: g * jnp.sum(m * tips(q)[1]))(q)

    return Manipulator(3, mass_matrix, gravity)


def constant_inertia_plant(M0) -> Manipulator:
    M0 = jnp.asarray(M0)
    return Manipulator(M0.shape[0], lambda q: M0, lambda q: jnp.zeros(M0.shape[0]))


# ----------------------------------------------------------------------------- C1, C2
def test_c1_exponents_follow_the_homogeneity_weights():
    a, b = observer_exponents(0.8, 1.2)
    np.testing.assert_allclose(a, [0.8, 0.6, 0.4], atol=1e-15)
    np.testing.assert_allclose(b, [1.2, 1.4, 1.6], atol=1e-15)
    # row i of f_0 has degree d_0 = alpha - 1 for weights r = (1, alpha, 2 alpha - 1):
    # r_i + d_0 = alpha_i r_1 (injection) and r_{i+1} = r_i + d_0 (chain)
    obs = FxTESDO(point_mass_arm(), 30, 300, 1000, 0.8, 1.2)
    for r, d, ex in ((obs.weights_zero, 0.8 - 1, a), (obs.weights_infinity, 1.2 - 1, b)):
        np.testing.assert_allclose(np.asarray(r) + d, ex, atol=1e-15)
        np.testing.assert_allclose(np.diff(r), d, atol=1e-15)


@pytest.mark.parametrize(
    "alpha, beta, field",
    [(2 / 3, 1.2, "alpha"), (1.0, 1.2, "alpha"), (0.5, 1.2, "alpha"), (0.8, 1.0, "beta"), (0.8, float("inf"), "beta")],
)
def test_c1_violations_raise_naming_the_field(alpha, beta, field):
    with pytest.raises(ValueError, match=rf"{field}=.*C1"):
        FxTESDO(point_mass_arm(), 30, 300, 1000, alpha, beta)


def test_lambda_M_of_the_point_mass_arm_is_the_closed_form():
    lam_m, lam_M = inverse_inertia_bounds(point_mass_arm())
    assert lam_M == pytest.approx(LAM_M, rel=1e-9)
    assert lam_m == pytest.approx(1 / LAM_M, rel=1e-9)  # 3 - 2 sqrt 2, also at q2 = 0 (docs/papers/gao2021.md R1)
    assert FxTESDO(point_mass_arm(), 30, 300, 1000, 0.8, 1.2).lambda_M == pytest.approx(LAM_M, rel=1e-9)


def test_c2_warns_or_raises_and_matches_routh_hurwitz():
    arm = point_mass_arm()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obs = FxTESDO(arm, 30, 300, 1000, 0.8, 1.2, strict=True)  # 9000 > 5828: no warning
    assert obs.gain_margin() == pytest.approx(9000 / (1000 * LAM_M))
    k1, k2 = 20.0, 250.0  # 5000 < 5828
    with pytest.warns(GainConditionWarning, match="C2"):
        FxTESDO(arm, k1, k2, 1000, 0.8, 1.2)
    with pytest.raises(GainConditionError, match=r"k1\*k2 = 5000"):
        FxTESDO(arm, k1, k2, 1000, 0.8, 1.2, strict=True)
    with pytest.raises(ValueError, match="k2=-1"):
        FxTESDO(arm, 30, -1, 1000, 0.8, 1.2)
    # Routh-Hurwitz of s^3 + k1 s^2 + k2 s + k3 lambda against the eigenvalues of A(q) (eq. (7))
    for kk in ((30, 300, 1000), (k1, k2, 1000)):
        for q2 in np.linspace(-np.pi, np.pi, 13):
            Minv = np.linalg.inv(np.asarray(arm.mass_matrix(jnp.array([0.3, q2]))))
            lam = np.linalg.eigvalsh(Minv)
            rh = all(is_hurwitz_polynomial([1, kk[0], kk[1], kk[2] * lj]) for lj in lam)
            eig = np.all(np.linalg.eigvals(eso_error_matrix(*kk, Minv)).real < 0)
            assert rh == eig
    A0 = eso_error_matrix(k1, k2, 1000, np.linalg.inv(np.asarray(arm.mass_matrix(jnp.zeros(2)))))
    assert np.max(np.linalg.eigvals(A0).real) > 0  # the violated condition really is violated at q2 = 0


# ----------------------------------------------------------------------------- structure (6) -> (8)
@pytest.mark.parametrize("plant", [point_mass_arm(), three_link_arm()], ids=["2-link", "3-link"])
def test_observer_minus_plant_is_the_error_system_8(plant):
    """(6) - (5) = (8) exactly: x_hat' - x' = f(x_hat - x) + [0; 0; -d'] at random states."""
    n = plant.n_joints
    k3 = 1000.0 if n == 2 else 300.0  # C2 for the 3-link arm (lambda_M = 21.7) needs a smaller k3
    obs = FxTESDO(plant, 30, 300, k3, 0.8, 1.2, strict=True)

    @jax.jit
    @jax.vmap
    def residual(q, qd, tau, d, ddot, s):
        y = jnp.concatenate([q, qd])
        x = jnp.stack([q, qd, d])
        xdot = jnp.stack([qd, plant.forward_dynamics(q, qd, tau + d), ddot])
        lhs = obs.deriv(0.0, s, y, tau) - xdot
        rhs = obs.error_field(s - x, jnp.linalg.inv(plant.mass_matrix(q)), ddot)
        return lhs - rhs, lhs

    rng = np.random.default_rng(0)
    args = [jnp.asarray(rng.normal(size=(8, n))) for _ in range(5)] + [jnp.asarray(rng.normal(size=(8, 3, n)))]
    diff, lhs = residual(*args)
    assert np.max(np.abs(np.asarray(diff))) < 1e-10 * max(1.0, np.max(np.abs(np.asarray(lhs))))


def test_three_joint_observer_gain_condition_uses_the_searched_bound():
    arm = three_link_arm()
    lam_m, lam_M = inverse_inertia_bounds(arm)
    grid = jnp.asarray(np.random.default_rng(1).uniform(-np.pi, np.pi, size=(2000, 3)))
    ev = np.asarray(jax.jit(jax.vmap(lambda q: jnp.linalg.eigvalsh(jnp.linalg.inv(arm.mass_matrix(q)))))(grid))
    assert lam_M >= ev[:, -1].max() * (1 - 1e-9) and lam_m <= ev[:, 0].min() * (1 + 1e-9)
    k3 = 1000.0
    k12 = k3 * lam_M
    with pytest.raises(GainConditionError):
        FxTESDO(arm, 1.0, 0.99 * k12, k3, 0.8, 1.2, strict=True)
    FxTESDO(arm, 1.0, 1.01 * k12, k3, 0.8, 1.2, strict=True)


# ----------------------------------------------------------------------------- homogeneity (entry 15)
def test_zero_limit_settling_time_scales_as_catalogue_entry_15():
    """f_0 (alpha-terms only) is homogeneous of degree alpha - 1 for r_0: T(Lambda_l x0) =
    l^(1 - alpha) T(x0) (docs/settling-time-bounds.md entry 15), with the band dilated too."""
    arm = point_mass_arm()
    obs = FxTESDO(arm, 30, 300, 1000, 0.8, 1.2)
    r = np.tile(np.asarray(obs.weights_zero)[:, None], (1, 2)).reshape(-1)
    Minv = jnp.linalg.inv(arm.mass_matrix(jnp.array([0.0, 1.0])))
    rhs = jax.jit(lambda t, z: obs.error_field(z.reshape(3, 2), Minv, jnp.zeros(2), limit="zero").reshape(-1))
    x_hat = np.array([0.0, 0.0, 0.0, 0.0, 1.0, -0.5])
    x_hat = x_hat / homogeneous_norm(x_hat, r) ** r  # on the unit sphere

    def T(x0, band):
        ev = lambda t, z: homogeneous_norm(z, r) - band  # noqa: E731
        ev.terminal, ev.direction = True, -1
        sol = scipy.integrate.solve_ivp(lambda t, z: np.asarray(rhs(t, z)), (0, 50), x0, method="DOP853", rtol=1e-10, atol=1e-14, events=ev)
        return sol.t_events[0][0]

    band = 1e-3
    T_unit = T(x_hat, band)
    for lam in (1e-2, 10.0):
        x0 = x_hat * lam**r
        pred = homogeneous_scaling_bound(T_unit, x0, r, kappa=0.8 - 1)
        assert pred.applicable
        assert T(x0, band * lam) == pytest.approx(pred.value, rel=1e-4)
    # the 1-limit is not a finite-time field: entry 15 does not apply to f_inf (degree > 0)
    assert not homogeneous_scaling_bound(T_unit, x_hat, r, kappa=1.2 - 1).applicable


# ----------------------------------------------------------------------------- closed loop
@pytest.fixture(scope="module")
def constant_d_batch():  # one compiled batch (~10-20 s on a loaded 2-core machine): the tests using it are slow
    """S4 loop (docs/papers/gao2021.md §6) with a constant d = (1, 2) N m and x3_hat(0) = d + s (1, -0.5)."""
    arm = point_mass_arm()
    ref = Sinusoid([1.0, 1.0], 1.0, [0.0, np.pi / 2])
    dist = SinusoidalDisturbance([0.0, 0.0], 1.0, 0.0, [1.0, 2.0])
    ctrl = FxTIDTC(arm, 20, 10, 0.8, 1.2)
    spread = (1e-2, 1.0, 1e2)
    systems = []
    for s in spread:
        off = np.zeros((3, 2))
        off[2] = np.array([1.0, 2.0]) + s * np.array([1.0, -0.5])
        obs = FxTESDO(arm, 30, 300, 1000, 0.8, 1.2, init_offset=off)
        systems.append(ClosedLoop(arm, ctrl, ref, observer=obs, disturbance=dist))
    cfg = SimConfig(t1=5.0, dt=2.5e-4, mode="continuous", save_every=4)  # RK4 floor ~ dt^3: 2e-5 N m at 1e-3 s, 3e-7 at 2.5e-4 s
    batch = simulate_batch(stack_systems(systems), np.zeros((3, 4)), cfg, vary_system=True)
    return spread, [batch[i] for i in range(len(spread))]


@pytest.mark.slow
def test_constant_disturbance_is_recovered_exactly(constant_d_batch):
    _, results = constant_d_batch
    for res in results:
        assert res.status == "ok"
        late = res.time >= 4.0
        err = np.abs(res["d_hat"][late] - res["d"][late])
        assert err.max() < 1e-6  # Theorem 1, h = 0: e -> 0 (not a neighbourhood)
        assert np.abs(res["obs_e1"][late]).max() < 1e-9


@pytest.mark.slow
def test_closed_loop_settling_times_match_the_independent_check(constant_d_batch):
    """Last time with ||d_hat - d||_inf > 1e-3: docs/papers/gao2021.md R4(b) (independent numpy, adaptive DP5)."""
    spread, results = constant_d_batch
    spec = {1e-2: 0.063, 1.0: 0.424, 1e2: 1.70}
    from timebound.metrics import settling_time

    for s, res in zip(spread, results):
        T = np.max(settling_time(res.time, res["d_hat"] - res["d"], 1e-3))
        assert T == pytest.approx(spec[s], rel=0.05, abs=2e-3), s


# ----------------------------------------------------------------------------- linear ESO
def test_linear_eso_follows_its_closed_form_error_dynamics():
    """Constant M, C = G = 0, constant d: e(t) = expm(A t) e(0) with A of eq. (7)."""
    M0 = np.array([[2.0, 0.3], [0.3, 0.8]])
    plant = constant_inertia_plant(M0)
    omega = 8.0
    e0 = np.array([[0.05, -0.02], [0.3, 0.1], [-1.0, 2.0]])  # offsets of (q_hat, qd_hat, d_hat) from the truth
    d = np.array([0.7, -0.4])
    eso = LinearESO.from_bandwidth(plant, omega, init_offset=e0)
    assert float(eso.l1) == 3 * omega and float(eso.l2) == 3 * omega**2 and float(eso.l3) == omega**3
    assert eso.lambda_M == pytest.approx(np.linalg.eigvalsh(np.linalg.inv(M0))[-1], rel=1e-9)
    from timebound.controllers import PD

    system = ClosedLoop(plant, PD([5.0, 5.0], [2.0, 2.0]), Constant([0.2, -0.1]), observer=eso,
                        disturbance=SinusoidalDisturbance([0.0, 0.0], 1.0, 0.0, d))
    cfg = SimConfig(t1=2.0, dt=1e-3, mode="continuous", save_every=10)
    res = simulate(system, np.zeros(4), cfg)
    # init: x_hat(0) = (q0, qd0, 0) + offset, so e3(0) = offset - d
    E0 = e0.copy()
    E0[2] = e0[2] - d
    A = eso_error_matrix(3 * omega, 3 * omega**2, omega**3, np.linalg.inv(M0))
    z0 = E0.reshape(-1)
    for k in (10, 50, 200):
        t = res.time[k]
        pred = (scipy.linalg.expm(A * t) @ z0).reshape(3, 2)
        meas = np.stack([res["q_hat"][k] - res["q"][k], res["qd_hat"][k] - res["qd"][k], res["d_hat"][k] - res["d"][k]])
        np.testing.assert_allclose(meas, pred, atol=1e-8, rtol=1e-6)


def test_observer_is_a_pytree_of_gains():
    obs = FxTESDO(point_mass_arm(), 30, 300, 1000, 0.8, 1.2)
    bigger = eqx.tree_at(lambda o: o.k3, obs, jnp.asarray(2000.0))
    assert float(bigger.injection(jnp.array([1.0, 0.0]))[2, 0]) == pytest.approx(2000 * 2)
    inj = np.asarray(obs.injection(jnp.array([0.5, -2.0])))
    np.testing.assert_allclose(inj[:, 0], [30 * (0.5**0.8 + 0.5**1.2), 300 * (0.5**0.6 + 0.5**1.4), 1000 * (0.5**0.4 + 0.5**1.6)])
    np.testing.assert_allclose(inj[:, 1], -np.array([30 * (2**0.8 + 2**1.2), 300 * (2**0.6 + 2**1.4), 1000 * (2**0.4 + 2**1.6)]))
