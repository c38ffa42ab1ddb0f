"""The RFTSC-2link closed loop in plain Python/NumPy: what a user would write without timebound.

The same equations as ``rftsc_ref.c`` (docs/papers/zhao2010.md: Zhao, Li, Zhu, Gao ~2010, RFTSC law (17)
with the singularity-avoiding derivative (8), Feng–Yu–Man arm of §9.1 with the printed
gravity of §9.2, Case 4 disturbance of §10), written once over an ``ops`` namespace so that one
definition serves scalars (``math``, for ``scipy.integrate.solve_ivp`` and python-control,
where NumPy calls on Python floats would only add overhead) and arrays (``numpy``, for the
fixed-step loop vectorised over a batch). Parameters: :class:`reference.Workload`.

* :func:`rk4_loop` — sampled data as timebound and the C reference: torque computed at
  ``t_k = k dt`` and held, one classical RK4 step per tick, disturbance at every stage time;
* :func:`continuous_rhs` — the controller evaluated at every call (the papers' MATLAB style),
  for adaptive solvers.
"""

from __future__ import annotations

import math

import numpy as np


class _ScalarOps:
    cos = staticmethod(math.cos)
    sin = staticmethod(math.sin)
    sqrt = staticmethod(math.sqrt)

    @staticmethod
    def sign(x):
        return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)

    @staticmethod
    def where(c, a, b):
        return a if c else b


class _ArrayOps:
    cos = staticmethod(np.cos)
    sin = staticmethod(np.sin)
    sqrt = staticmethod(np.sqrt)
    sign = staticmethod(np.sign)
    where = staticmethod(np.where)


SCALAR, ARRAY = _ScalarOps(), _ArrayOps()


def _arm(w, ops, m1, m2, q1, q2, v1, v2):
    """M(q) entries and h = C(q, q') q' + G(q) (docs/papers/zhao2010.md §9.1, printed gravity §9.2)."""
    r1, r2, g = w.r1, w.r2, w.g
    c2, s2, c12 = ops.cos(q2), ops.sin(q2), ops.cos(q1 + q2)
    M11 = (m1 + m2) * r1 * r1 + m2 * r2 * r2 + 2.0 * m2 * r1 * r2 * c2 + w.J1
    M12 = m2 * r2 * r2 + m2 * r1 * r2 * c2
    M22 = m2 * r2 * r2 + w.J2
    beta = m2 * r1 * r2 * s2
    g2 = m2 * r2 * g * c12
    h1 = -beta * (2.0 * v1 * v2 + v2 * v2) + (m1 + m2) * r1 * g * c2 + g2
    h2 = beta * v1 * v1 + g2
    return M11, M12, M22, h1, h2


def _solve2(ops, a, b, c, r1, r2):
    """[[a, b], [b, c]] x = r by Cholesky (the order of the C reference)."""
    l11 = ops.sqrt(a)
    l21 = b / l11
    l22 = ops.sqrt(c - l21 * l21)
    y1 = r1 / l11
    y2 = (r2 - l21 * y1) / l22
    x2 = y2 / l22
    return (y1 - l21 * x2) / l11, x2


def _sigpow(ops, x, a):
    return abs(x) ** a * ops.sign(x)


def control(w, ops, t, q1, q2, v1, v2):
    """RFTSC torque, law (17) with (8), nominal masses in M0, C0, G0."""
    K, a, dl = w.K, w.alpha, w.delta
    qd1 = w.step_amplitude[0] if t >= w.step_delay[0] else 0.0
    qd2 = w.step_amplitude[1] if t >= w.step_delay[1] else 0.0
    e1, e2 = q1 - qd1, q2 - qd2
    z1 = v1 + K * _sigpow(ops, e1, a)
    z2 = v2 + K * _sigpow(ops, e2, a)
    ae1, ae2 = abs(e1), abs(e2)
    psi1 = ops.where(v1 != 0.0, a * ops.where(ae1 != 0.0, ae1, dl) ** (a - 1.0) * v1, 0.0)
    psi2 = ops.where(v2 != 0.0, a * ops.where(ae2 != 0.0, ae2, dl) ** (a - 1.0) * v2, 0.0)
    acc1 = -K * psi1 - e1 - K * _sigpow(ops, z1, a)
    acc2 = -K * psi2 - e2 - K * _sigpow(ops, z2, a)
    M11, M12, M22, h1, h2 = _arm(w, ops, w.m1_nominal, w.m2_nominal, q1, q2, v1, v2)
    t01 = M11 * acc1 + M12 * acc2 + h1
    t02 = M12 * acc1 + M22 * acc2 + h2
    w1, w2 = _solve2(ops, M11, M12, M22, z1, z2)
    nw = ops.sqrt(w1 * w1 + w2 * w2)
    b0, b1, b2 = w.b
    rho = b0 + b1 * ops.sqrt(q1 * q1 + q2 * q2) + b2 * (v1 * v1 + v2 * v2)
    sc = ops.where(nw > 0.0, rho / ops.where(nw > 0.0, nw, 1.0), 0.0)
    return t01 - sc * w1, t02 - sc * w2


def disturbance(w, t):
    return w.dist_amplitude * math.sin(w.dist_omega * t) if w.t_on <= t <= w.t_off else 0.0


def accel(w, ops, d, q1, q2, v1, v2, u1, u2):
    M11, M12, M22, h1, h2 = _arm(w, ops, w.m1, w.m2, q1, q2, v1, v2)
    return _solve2(ops, M11, M12, M22, u1 + d - h1, u2 + d - h2)


def rk4_tick(w, ops, t, h, x, u_peak=None):
    """One sampled-data tick: torque at ``t`` held, one RK4 step. ``x = (q1, q2, v1, v2)``
    (scalars or arrays); returns the new state and the torque."""
    x0, x1, x2, x3 = x
    u1, u2 = control(w, ops, t, x0, x1, x2, x3)
    d0, dm, d1 = disturbance(w, t), disturbance(w, t + 0.5 * h), disturbance(w, t + h)
    hh = 0.5 * h
    a1, b1 = accel(w, ops, d0, x0, x1, x2, x3, u1, u2)
    a2, b2 = accel(w, ops, dm, x0 + hh * x2, x1 + hh * x3, x2 + hh * a1, x3 + hh * b1, u1, u2)
    y2, y3 = x2 + hh * a1, x3 + hh * b1
    a3, b3 = accel(w, ops, dm, x0 + hh * y2, x1 + hh * y3, x2 + hh * a2, x3 + hh * b2, u1, u2)
    w2, w3 = x2 + hh * a2, x3 + hh * b2
    a4, b4 = accel(w, ops, d1, x0 + h * w2, x1 + h * w3, x2 + h * a3, x3 + h * b3, u1, u2)
    s2, s3 = x2 + h * a3, x3 + h * b3
    c = h / 6.0
    new = (
        x0 + c * (x2 + 2.0 * y2 + 2.0 * w2 + s2),
        x1 + c * (x3 + 2.0 * y3 + 2.0 * w3 + s3),
        x2 + c * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
        x3 + c * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
    )
    return new, (u1, u2)


def rk4_loop(w, dt, x0s):
    """Fixed-step sampled-data RK4 in NumPy, vectorised over the rows of ``x0s`` (shape
    ``(B, 4)``). Returns ``(final_states (B, 4), u_peak (B, 2))``."""
    x0s = np.asarray(x0s, dtype=np.float64)
    x = tuple(x0s[:, i].copy() for i in range(4))
    up1 = np.zeros(x0s.shape[0])
    up2 = np.zeros(x0s.shape[0])
    for k in range(w.n_steps(dt)):
        x, (u1, u2) = rk4_tick(w, ARRAY, k * dt, dt, x)
        up1 = np.maximum(up1, np.abs(u1))
        up2 = np.maximum(up2, np.abs(u2))
    return np.stack(x, axis=1), np.stack([up1, up2], axis=1)


def continuous_rhs(w):
    """``f(t, x)`` for an adaptive solver: the controller evaluated at every call."""

    def f(t, x):
        q1, q2, v1, v2 = x
        u1, u2 = control(w, SCALAR, t, q1, q2, v1, v2)
        a1, a2 = accel(w, SCALAR, disturbance(w, t), q1, q2, v1, v2, u1, u2)
        return [v1, v2, a1, a2]

    return f
