"""Controllers (one module per family)."""

from .adaptive_smc import AdaptiveFixedTimeSMC, high_order_finite_time_smc  # auv2019
from .backstepping import ASC, FTSC, RFTSC, HongNonsmoothPD, RobustASC, SaturatedFTSC  # zhao2010
from .base import AbstractController
from .ftsm import IntegralFTSM, ReferenceFTSM30  # wang2024
from .inverse_dynamics import FxTIDTC  # gao2021
from .linear import PD, ComputedTorquePD, ZeroControl
from .predefined import PredefinedTimeBLFController, PredefinedTimeSurface  # ptsmc2025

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
