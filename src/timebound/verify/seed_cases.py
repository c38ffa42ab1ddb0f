"""The seed papers' documented violations as falsification problems (filled below)."""

from __future__ import annotations

__all__ = ["seed_problems"]


def seed_problems() -> list:
    return []
