"""AUV vertical-plane model, auv2019 eqs. (38)-(42)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate

from timebound.plants.auv import AUVDepthPlane

# docs/papers/auv2019.md §8, computed by hand from (40) with the paper's numbers.
SPEC = {"inertia": 212.4, "M1": -6.69617, "M2": -0.133239, "M3": -1.109743, "g": 1.564738}


def test_coefficients_match_eq_40():
    p = AUVDepthPlane()
    assert float(p.inertia) == pytest.approx(SPEC["inertia"], rel=1e-12)
    assert float(p.M1) == pytest.approx(SPEC["M1"], abs=1e-5)
    assert float(p.M2) == pytest.approx(SPEC["M2"], abs=1e-6)
    assert float(p.M3) == pytest.approx(SPEC["M3"], abs=2e-6)
    assert float(p.input_gain) == pytest.approx(SPEC["g"], abs=5e-6)
    # open-loop pitch poles: roots of s^2 - M1 s - M2 (spec: -0.020 and -6.676)
    poles = np.sort(np.roots([1.0, -float(p.M1), -float(p.M2)]).real)
    assert poles == pytest.approx([-6.676, -0.020], abs=1e-3)


def test_disturbance_readings_and_sign():
    b = AUVDepthPlane(disturbance_input="d_tur", disturbance_sign=-1)
    a = AUVDepthPlane(disturbance_input="d0", disturbance_sign=-1)
    plus = AUVDepthPlane(disturbance_input="d_tur", disturbance_sign=1)
    # reading B: d = -h d_tur / (I_yy - M_qdot) = -1.41 * 1000 / 212.4
    assert float(b.chain_disturbance(1000.0)) == pytest.approx(-1.41 * 1000 / 212.4, rel=1e-12)
    assert float(a.chain_disturbance(1000.0)) == pytest.approx(-1410.0, rel=1e-12)
    assert float(plus.chain_disturbance(1000.0)) == pytest.approx(+1.41 * 1000 / 212.4, rel=1e-12)


def test_state_change_matches_pitch_form_39():
    """Integrate (39) in (z, theta, q) with scipy and the plant in (z, w, p); compare."""
    p = AUVDepthPlane(disturbance_input="d_tur")
    M1, M2, M3, h = (float(v) for v in (p.M1, p.M2, p.M3, p.h))
    delta = lambda t: 0.3 * np.sin(2 * t) + 0.1  # noqa: E731
    dtur = lambda t: 1000 * np.sin(t)  # noqa: E731

    def pitch_form(t, s):
        z, th, q = s
        return [-h * th, q, M1 * q + M2 * th + M3 * delta(t) + dtur(t) / 212.4]

    def chain_form(t, x):
        return np.asarray(p.dynamics(t, jnp.asarray(x), jnp.asarray([delta(t)]), jnp.asarray([dtur(t)])))

    s0 = [0.5, 0.1, -0.2]
    x0 = np.asarray(p.from_pitch_coordinates(*s0))
    t = np.linspace(0, 3, 31)
    a = scipy.integrate.solve_ivp(pitch_form, (0, 3), s0, t_eval=t, rtol=1e-10, atol=1e-12).y.T
    b = scipy.integrate.solve_ivp(chain_form, (0, 3), x0, t_eval=t, rtol=1e-10, atol=1e-12).y.T
    th, q = p.pitch(jnp.asarray(b.T))
    np.testing.assert_allclose(b[:, 0], a[:, 0], atol=1e-7)
    np.testing.assert_allclose(np.asarray(th), a[:, 1], atol=1e-7)
    np.testing.assert_allclose(np.asarray(q), a[:, 2], atol=1e-7)


@pytest.mark.parametrize(
    "kw, word",
    [({"disturbance_input": "newton"}, "disturbance_input"), ({"disturbance_sign": 2}, "disturbance_sign"),
     ({"h": 0.0}, "h="), ({"I_yy": -100.0}, "I_yy - M_qdot")],
)
def test_bad_input_names_the_field(kw, word):
    with pytest.raises(ValueError, match=word):
        AUVDepthPlane(**kw)
