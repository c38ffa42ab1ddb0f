"""Controllers (one module per family)."""

from .base import AbstractController
from .linear import PD, ComputedTorquePD
from .backstepping import ASC, FTSC, RFTSC, HongNonsmoothPD, RobustASC, SaturatedFTSC  # spec-004 (Zhao et al.)
from .predefined import PredefinedTimeBLFController, PredefinedTimeSurface  # spec-003 §4–§5
from .inverse_dynamics import FxTIDTC
from .ftsm import IntegralFTSM, ReferenceFTSM30  # spec-001 §6, §8

__all__ = ["AbstractController", "PD", "ComputedTorquePD"]
from .adaptive_smc import AdaptiveFixedTimeSMC, high_order_finite_time_smc  # noqa: E402,F401  (seed 002)
