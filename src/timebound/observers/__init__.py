"""Disturbance observers (one module per family)."""

from .base import AbstractObserver, NoObserver

__all__ = ["AbstractObserver", "NoObserver"]
