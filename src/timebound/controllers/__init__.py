"""Controllers (one module per family)."""

from .adaptive_smc import AdaptiveFixedTimeSMC, high_order_finite_time_smc  # seed 002
from .backstepping import ASC, FTSC, RFTSC, HongNonsmoothPD, RobustASC, SaturatedFTSC  # seed 004
from .base import AbstractController
from .ftsm import IntegralFTSM, ReferenceFTSM30  # seed 001
from .inverse_dynamics import FxTIDTC  # seed 000
from .linear import PD, ComputedTorquePD, ZeroControl
from .predefined import PredefinedTimeBLFController, PredefinedTimeSurface  # seed 003

__all__ = [
    "AbstractController",
    "PD",
    "ComputedTorquePD",
    "ZeroControl",
    "FTSC",
    "RFTSC",
    "ASC",
    "RobustASC",
    "SaturatedFTSC",
    "HongNonsmoothPD",
    "FxTIDTC",
    "IntegralFTSM",
    "ReferenceFTSM30",
    "AdaptiveFixedTimeSMC",
    "high_order_finite_time_smc",
    "PredefinedTimeSurface",
    "PredefinedTimeBLFController",
]
