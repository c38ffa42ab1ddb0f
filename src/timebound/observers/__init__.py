"""Disturbance observers (one module per family)."""

from .base import AbstractObserver, NoObserver
from .eso import LinearESO  # seed 000 baseline (Han)
from .ftdo import FTDO, GainCondition  # seed 001
from .ftsmdo import FTSMDO, LumpedChainModel, SlidingAuxiliary  # seed 002
from .fxtesdo import FxTESDO  # seed 000
from .ptndo import PTNDO, lumped_disturbance  # seed 003
from .ured import URED  # seed 002 comparison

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
