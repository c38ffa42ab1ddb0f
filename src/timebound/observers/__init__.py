"""Disturbance observers (one module per family)."""

from .base import AbstractObserver, NoObserver
from .ptndo import PTNDO, lumped_disturbance  # spec-003 §3
from .eso import LinearESO
from .fxtesdo import FxTESDO
from .ftdo import FTDO, GainCondition  # spec-001 §7.1

__all__ = ["AbstractObserver", "NoObserver"]
from .ftsmdo import FTSMDO, LumpedChainModel, SlidingAuxiliary  # noqa: E402,F401  (seed 002; URED in .ured)
