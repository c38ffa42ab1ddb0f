import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import timebound.math as tb_math
from timebound.math import (
    bi_limit_exponents,
    companion,
    homogeneous_exponents,
    is_hurwitz,
    is_hurwitz_polynomial,
    lyapunov,
    safe_pow,
    sig,
)


def test_sig_values():
    x = jnp.array([-8.0, -1.0, 0.0, 0.25, 4.0])
    np.testing.assert_allclose(sig(x, 1 / 3), [-2.0, -1.0, 0.0, 0.25 ** (1 / 3), 4 ** (1 / 3)], rtol=1e-15)
    np.testing.assert_array_equal(sig(x, 0.0), np.sign(x))
    np.testing.assert_allclose(sig(x, 1.0), x)


@pytest.mark.parametrize("a", [0.0, 0.3, 0.5, 1.0, 1.5, 2.0])
def test_sig_and_safe_pow_grad_finite_at_zero(a):
    g_sig = jax.grad(lambda x: sig(x, a))(0.0)
    g_pow = jax.grad(lambda x: safe_pow(x, a))(0.0)
    g_exp = jax.grad(lambda p: safe_pow(0.0, p))(a)
    assert np.isfinite(g_sig) and np.isfinite(g_pow) and np.isfinite(g_exp)
    assert np.isfinite(sig(0.0, a)) and np.isfinite(safe_pow(0.0, a))


def test_sig_grad_away_from_zero_matches_analytic():
    for x in (-2.0, 0.3, 5.0):
        a = 0.6
        np.testing.assert_allclose(jax.grad(lambda v: sig(v, a))(x), a * abs(x) ** (a - 1), rtol=1e-13)
        np.testing.assert_allclose(jax.grad(lambda p: safe_pow(x, p))(a), abs(x) ** a * np.log(abs(x)), rtol=1e-13)


def test_sig_grad_vmapped_and_second_order_finite():
    xs = jnp.linspace(-1, 1, 11)  # contains 0
    g = jax.vmap(jax.grad(lambda x: sig(x, 1.5)))(xs)
    assert np.all(np.isfinite(g))
    h = jax.grad(jax.grad(lambda x: sig(x, 2.5)))(0.0)
    assert np.isfinite(h)


def test_homogeneous_exponents_closed_form():
    # n = 2: a1 = k / (2 - k) (Bhat & Bernstein's double integrator); n = 3: a2 = k/(2-k), a1 = k/(3-2k)
    for k in (0.6, 0.9, 1.1):
        np.testing.assert_allclose(homogeneous_exponents(2, k), [k / (2 - k), k], rtol=1e-15)
        np.testing.assert_allclose(homogeneous_exponents(3, k), [k / (3 - 2 * k), k / (2 - k), k], rtol=1e-15)
    # general closed form: a_i = k / (n - (n - i) k)... i.e. a_{n-j} = k / (1 + j (1 - k))
    n, k = 5, 0.8
    expected = [k / (1 + (n - i) * (1 - k)) for i in range(1, n + 1)]
    np.testing.assert_allclose(homogeneous_exponents(n, k), expected, rtol=1e-14)


def test_homogeneous_exponents_errors():
    with pytest.raises(ValueError, match="kappa"):
        homogeneous_exponents(3, 1.9)  # recurrence breaks: 2 a_{i+1} - a_i <= 0
    with pytest.raises(ValueError, match="n=0"):
        homogeneous_exponents(0, 0.5)
    lo, hi = bi_limit_exponents(3, 0.8, 1.2)
    assert np.all(lo < 1) and np.all(hi > 1)
    with pytest.raises(ValueError, match="beta"):
        bi_limit_exponents(3, 0.8, 0.9)


def test_hurwitz_checks_agree():
    # (s + 1)(s + 2)(s + 3) = s^3 + 6 s^2 + 11 s + 6
    assert is_hurwitz(companion([6, 11, 6]))
    assert is_hurwitz_polynomial([1, 6, 11, 6])
    # s^3 + s^2 + s + 2 has roots with positive real part (Routh: 1*1 - 2 < 0)
    assert not is_hurwitz_polynomial([1, 1, 1, 2])
    assert not is_hurwitz(companion([2, 1, 1]))
    with pytest.raises(ValueError, match="square"):
        is_hurwitz(np.ones((2, 3)))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(min_value=0.05, max_value=20.0), min_size=1, max_size=6))
def test_routh_matches_eigenvalues(k):
    # Routh (exact sign test) vs eigenvalues of the companion matrix, away from the boundary
    A = companion(k)
    eig = np.linalg.eigvals(A).real.max()
    if abs(eig) < 1e-6:
        return
    assert is_hurwitz_polynomial([1.0] + list(k[::-1])) == (eig < 0)


def test_lyapunov_solution():
    A = companion([6, 11, 6])
    Q = np.diag([1.0, 2.0, 3.0])
    P = lyapunov(A, Q)
    np.testing.assert_allclose(A.T @ P + P @ A, -Q, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(P) > 0)


@pytest.mark.parametrize("n", [1, 2, 3, 6, 7])
def test_spd_solve_matches_lapack_and_fuses(n):
    rng = np.random.default_rng(n)
    B = rng.normal(size=(n, n))
    A = B @ B.T + n * np.eye(n)
    b = rng.normal(size=n)
    x = np.asarray(jax.jit(tb_math.spd_solve)(jnp.asarray(A), jnp.asarray(b)))
    np.testing.assert_allclose(A @ x, b, rtol=0, atol=1e-12 * np.abs(b).max() * np.linalg.cond(A))
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-12)
    jaxpr = str(jax.make_jaxpr(tb_math.spd_solve)(jnp.asarray(A), jnp.asarray(b)))
    assert ("cholesky" in jaxpr) == (n > tb_math.SMALL_SPD)
    # differentiable (forward dynamics inside grad-based tuning)
    g = jax.grad(lambda a: tb_math.spd_solve(a, jnp.asarray(b)).sum())(jnp.asarray(A))
    assert np.all(np.isfinite(np.asarray(g)))
