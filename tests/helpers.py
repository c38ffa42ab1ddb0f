"""Shared test helpers."""

from __future__ import annotations

import numpy as np

import timebound as tb
from timebound.plants import IntegratorChain
from timebound.signals import Constant


def double_integrator_pd(kp: float, kd: float, *, feedforward: bool = True) -> tb.ClosedLoop:
    """``x'' = u`` under ``u = -kp x - kd x'`` (regulation to 0)."""
    return tb.ClosedLoop(plant=IntegratorChain(2), controller=tb.PD(kp, kd, feedforward), reference=Constant([0.0]))


def pd_closed_form(kp: float, kd: float, x0: float, v0: float, t: np.ndarray) -> np.ndarray:
    """Exact solution of ``x'' + kd x' + kp x = 0`` via the matrix exponential."""
    import scipy.linalg

    A = np.array([[0.0, 1.0], [-kp, -kd]])
    return np.stack([scipy.linalg.expm(A * ti) @ np.array([x0, v0]) for ti in t])
