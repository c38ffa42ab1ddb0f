"""Disturbance observers (one module per family)."""

from .base import AbstractObserver, NoObserver
from .eso import LinearESO  # gao2021 baseline (Han)
from .ftdo import FTDO, GainCondition  # wang2024
from .ftsmdo import FTSMDO, LumpedChainModel, SlidingAuxiliary  # auv2019
from .fxtesdo import FxTESDO  # gao2021
from .ptndo import PTNDO, lumped_disturbance  # ptsmc2025
from .ured import URED  # auv2019 comparison

__all__ = [
    "AbstractObserver",
    "NoObserver",
    "LinearESO",
    "FxTESDO",
    "FTDO",
    "GainCondition",
    "FTSMDO",
    "LumpedChainModel",
    "SlidingAuxiliary",
    "URED",
    "PTNDO",
    "lumped_disturbance",
]
