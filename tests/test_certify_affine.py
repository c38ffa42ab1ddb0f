"""Affine enclosures (timebound.certify.affine_eval and prove): every rule encloses mpmath's 50-digit value at random points of random
boxes, the shared noise symbols cancel first-order dependence (closed form: 0), the Panda's
M(q) sampled in float64 stays inside the affine hull, and the affine form turns the
Panda's (A3) near its set-point (undecided for the natural and mean-value forms) into a proof."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from timebound.certify import Interval, Program, UnsupportedPrimitive, affine_eval, interval_eval, prove

mpmath = pytest.importorskip("mpmath")

# f(z) -> one output per rule; z = (x, y, w) with w > 0 (the sqrt argument)
RULES_UNDER_TEST = [
    ("add", lambda z: z[0] + z[1], lambda x, y, w: x + y),
    ("sub", lambda z: z[0] - z[1], lambda x, y, w: x - y),
    ("neg", lambda z: -z[0], lambda x, y, w: -x),
    ("mul", lambda z: z[0] * z[1], lambda x, y, w: x * y),
    ("sin", lambda z: jnp.sin(z[0]), lambda x, y, w: mpmath.sin(x)),
    ("cos", lambda z: jnp.cos(z[1]), lambda x, y, w: mpmath.cos(y)),
    ("sqrt", lambda z: jnp.sqrt(z[2]), lambda x, y, w: mpmath.sqrt(w)),
    ("div", lambda z: z[0] / z[2], lambda x, y, w: x / w),
    ("cube", lambda z: z[0] ** 3, lambda x, y, w: x**3),
    ("sum", lambda z: jnp.sum(z * z), lambda x, y, w: x * x + y * y + w * w),
    ("rotation", lambda z: (jnp.array([[jnp.cos(z[0]), -jnp.sin(z[0])], [jnp.sin(z[0]), jnp.cos(z[0])]])
                            @ jnp.array([jnp.cos(z[1]), jnp.sin(z[1])]))[0], lambda x, y, w: mpmath.cos(x + y)),
]


def _boxes(rng, n, scale):
    c = rng.uniform(-scale, scale, (n, 3))
    c[:, 2] = rng.uniform(0.5, 3.0, n)
    r = rng.uniform(0, 0.3, (n, 3)) * rng.choice([1e-6, 1e-2, 1.0], (n, 1))
    return c - r, c + r


def _affine_hull(fn, lo, hi):
    prog = Program(jax.make_jaxpr(fn)(jnp.asarray(0.5 * (lo[0] + hi[0]))))
    (a,) = affine_eval(prog, lo, hi)
    return a.interval()


def _check_rule(fn, mp_fn, n_boxes, k, seed):
    mpmath.mp.dps = 50
    rng = np.random.default_rng(seed)
    lo, hi = _boxes(rng, n_boxes, 4.0)
    hull = _affine_hull(fn, lo, hi)
    checked = 0
    for b in range(n_boxes):
        for _ in range(k):
            z = lo[b] + rng.random(3) * (hi[b] - lo[b])
            v = mp_fn(*[mpmath.mpf(float(t)) for t in z])
            assert mpmath.mpf(float(hull.lo[b])) <= v <= mpmath.mpf(float(hull.hi[b])), (b, z.tolist(), float(v), hull.lo[b], hull.hi[b])
            checked += 1
        # the corners too (where the remainders are largest)
        for corner in (lo[b], hi[b]):
            v = mp_fn(*[mpmath.mpf(float(t)) for t in corner])
            assert mpmath.mpf(float(hull.lo[b])) <= v <= mpmath.mpf(float(hull.hi[b]))
    return checked


@pytest.mark.parametrize("name,fn,mp_fn", RULES_UNDER_TEST, ids=[r[0] for r in RULES_UNDER_TEST])
def test_affine_rule_encloses_mpmath(name, fn, mp_fn):
    assert _check_rule(fn, mp_fn, 100, 10, 3) == 1000


@pytest.mark.slow
@pytest.mark.parametrize("name,fn,mp_fn", RULES_UNDER_TEST, ids=[r[0] for r in RULES_UNDER_TEST])
def test_affine_rule_encloses_mpmath_1e5(name, fn, mp_fn):
    assert _check_rule(fn, mp_fn, 1000, 100, 4) == 100_000


@pytest.mark.parametrize("fn,mp_fn", [(lambda z: jnp.sin(z[0]) - z[0], lambda x: mpmath.sin(x) - x),
                                       (lambda z: jnp.cos(z[0]) + z[0], lambda x: mpmath.cos(x) + x)], ids=["sin-x", "cos+x"])
def test_wide_boxes_keep_the_whole_taylor_remainder(fn, mp_fn):
    """Half widths 1 to 6 rad: the linear term cancels against the argument, so only the
    remainder d^2/2 (not a cap at 2) holds sin(x) - x = -5.96 at x = 5."""
    mpmath.mp.dps = 50
    rng = np.random.default_rng(7)
    c = rng.uniform(-3, 3, 200)
    r = rng.uniform(1, 6, 200)
    lo = np.stack([c - r, np.ones(200), np.ones(200)], 1)
    hi = np.stack([c + r, np.ones(200), np.ones(200)], 1)
    hull = _affine_hull(fn, lo, hi)
    for b in range(200):
        for x in np.concatenate([[lo[b, 0], hi[b, 0]], lo[b, 0] + rng.random(8) * 2 * r[b]]):
            assert mpmath.mpf(float(hull.lo[b])) <= mp_fn(mpmath.mpf(float(x))) <= mpmath.mpf(float(hull.hi[b]))


def test_first_order_dependence_cancels():
    # (x + y) - (x - y) - 2 y = 0 exactly: the affine hull is a few ulps wide, the interval one 8 r wide
    fn = lambda z: (z[0] + z[1]) - (z[0] - z[1]) - 2.0 * z[1]  # noqa: E731
    lo, hi = np.array([[0.5, 1.5, 1.0]]), np.array([[0.7, 1.9, 1.0]])
    hull = _affine_hull(fn, lo, hi)
    assert hull.lo[0] <= 0.0 <= hull.hi[0] and hull.hi[0] - hull.lo[0] < 1e-14
    (iv,), _ = interval_eval(Program(jax.make_jaxpr(fn)(jnp.zeros(3))), Interval(lo, hi))
    assert iv.hi[0] - iv.lo[0] >= 8 * 0.2 - 1e-12  # 2 (0.2 + 0.4) + 2 * 0.4 = 2.0 >= 1.6


def test_a_primitive_without_an_affine_rule_raises():
    prog = Program(jax.make_jaxpr(lambda z: jnp.exp(z[0]))(jnp.zeros(1)))
    with pytest.raises(UnsupportedPrimitive, match="exp"):
        affine_eval(prog, np.zeros((1, 1)), np.ones((1, 1)))
    prog = Program(jax.make_jaxpr(lambda z: jnp.sqrt(z[0]))(jnp.zeros(1)))
    with pytest.raises(UnsupportedPrimitive, match="sqrt"):  # the argument may be 0: no first-order form
        affine_eval(prog, np.zeros((1, 1)), np.ones((1, 1)))
    prog = Program(jax.make_jaxpr(lambda z: 1.0 / z[0])(jnp.ones(1)))
    with pytest.raises(UnsupportedPrimitive, match="div"):  # the divisor may be 0
        affine_eval(prog, -np.ones((1, 1)), np.ones((1, 1)))


def _panda_after():
    from timebound.scenarios import load_scenario

    system, _, _ = load_scenario("panda/rftsc").build()
    return system


def test_panda_mass_matrix_samples_inside_the_affine_hull():
    arm = _panda_after().controller.model
    lo_q, hi_q = np.asarray(arm.position_lower), np.asarray(arm.position_upper)
    rng = np.random.default_rng(5)
    c = lo_q + rng.random((64, 7)) * (hi_q - lo_q)
    r = rng.choice([1e-3, 1e-2, 5e-2], (64, 1))
    lo, hi = c - r, c + r
    prog = Program(jax.make_jaxpr(arm.mass_matrix)(jnp.asarray(c[0])))
    (a,) = affine_eval(prog, lo, hi)
    hull = a.interval()
    f = jax.jit(jax.vmap(arm.mass_matrix))
    for _ in range(20):
        q = lo + rng.random(lo.shape) * (hi - lo)
        M = np.asarray(f(q))
        assert np.all((hull.lo <= M) & (M <= hull.hi))
    # narrower than the natural interval extension where the box is not tiny
    (iv,), _ = interval_eval(prog, Interval(lo, hi))
    wide = r[:, 0] >= 1e-2
    assert np.median((hull.hi - hull.lo)[wide]) < 0.5 * np.median((iv.hi - iv.lo)[wide])


def test_panda_a3_near_the_set_point_needs_the_affine_form():
    from timebound.certify.hypotheses import a3

    system = _panda_after()
    q_d = np.asarray(system.reference(jnp.asarray(1e3))).reshape(-1)
    hyp = a3(system.controller, system.plant.after, q_d, 0.05, velocity=0.05, acceleration=0.1, name="panda-a3-small", source="test")
    # the natural interval enclosure of the margin over the whole region is useless ...
    (iv,), _ = interval_eval(Program(jax.make_jaxpr(hyp.margin)(jnp.asarray(q_d.tolist() + [0.0] * 14))), Interval(hyp.lo[None], hyp.hi[None]))
    assert iv.lo[0, 0] < -1e3
    # ... the affine one proves it in one box; a float sample of the margin agrees in sign
    p = prove(hyp, max_boxes=64)
    assert p.verdict == "proved" and p.boxes == 1
    z = hyp.lo + np.random.default_rng(2).random((2000, hyp.lo.size)) * (hyp.hi - hyp.lo)
    sampled = np.asarray(jax.vmap(hyp.margin)(jnp.asarray(z)))
    assert np.min(sampled) >= p.margin


@pytest.mark.slow
def test_planted_false_panda_a3_is_refuted_never_proved():
    """b0 at the middle of the sampled range of ||rho|| - b1 ||q|| - b2 ||q'||^2 over the region
    (false at part of it): refuted at a point where rho, recomputed with the blocks' M and
    bias, breaks the bound."""
    import equinox as eqx
    from timebound.certify.hypotheses import a3

    system = _panda_after()
    ctrl, plant = system.controller, system.plant.after
    q_d = np.asarray(system.reference(jnp.asarray(1e3))).reshape(-1)
    region = a3(ctrl, plant, q_d, 0.05, velocity=0.1, acceleration=0.2, name="region", source="test")

    def rho(z):
        q, qd, qdd = z[:7], z[7:14], z[14:]
        return ctrl.model.mass_matrix(q) @ qdd + ctrl.model.bias(q, qd) - plant.mass_matrix(q) @ qdd - plant.bias(q, qd)

    def excess(z, b):
        return jnp.linalg.norm(rho(z)) - b[1] * jnp.linalg.norm(z[:7]) - b[2] * jnp.sum(z[7:14] ** 2)

    b = np.asarray(ctrl.b, dtype=float)
    z = region.lo + np.random.default_rng(0).random((4000, 21)) * (region.hi - region.lo)
    need = np.asarray(jax.vmap(lambda t: excess(t, b))(jnp.asarray(z)))
    b0 = 0.5 * (need.min() + need.max())
    planted = eqx.tree_at(lambda c: c.b, ctrl, jnp.asarray([b0, b[1], b[2]]))
    p = prove(a3(planted, plant, q_d, 0.05, velocity=0.1, acceleration=0.2, name="planted", source="test"), seconds=60)
    assert p.verdict == "refuted"
    assert float(excess(jnp.asarray(p.point), np.array([b0, b[1], b[2]]))) > b0
