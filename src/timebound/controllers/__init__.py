"""Controllers (one module per family)."""

from .base import AbstractController
from .linear import PD, ComputedTorquePD

__all__ = ["AbstractController", "PD", "ComputedTorquePD"]
