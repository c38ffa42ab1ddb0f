"""The unit of a block parameter, as metadata on its annotation: ``Annotated[float, Unit("kg")]``.

A factory of the block catalogue (:mod:`timebound.scenarios.builtin`, or a user's
:func:`~timebound.scenarios.register_block` factory) may mark a parameter's unit this way;
validation ignores it, and ``timebound blocks`` and the schema reference (docs/blocks.md) show it.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Unit"]


@dataclass(frozen=True)
class Unit:
    """The SI unit of a block parameter (``"kg"``, ``"m"``, ``"s"``, ``"rad/s"``, ``"kg m^2"``)."""

    symbol: str

    def __post_init__(self):
        if not (isinstance(self.symbol, str) and self.symbol.strip()):
            raise ValueError(f"Unit.symbol={self.symbol!r}: must be a non-empty string")
