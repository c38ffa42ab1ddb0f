"""One object per process, made on first use, that a ``with`` block can swap for another.

The pattern of every process-wide object of the package (the simulator's
:class:`~timebound.sim.ProgramCache`, the :class:`~timebound.scenarios.BlockCatalogue`, the
:class:`~timebound.papers.PaperCatalogue`): code asks the holder for the object in use
(:meth:`Swappable.get`) instead of keeping state of its own, and a test or a caller replaces it
for a block (:meth:`Swappable.use`) instead of clearing private memos. The swap is a
:class:`contextvars.ContextVar`, so it is local to a thread or task.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

T = TypeVar("T")

__all__ = ["Swappable"]


class Swappable(Generic[T]):
    """The holder of the process's ``kind`` object (made by ``make()`` on the first
    :meth:`get`) and of the one a :meth:`use` block puts in its place."""

    def __init__(self, kind: type[T], make: Callable[[], T] | None = None) -> None:
        self.kind = kind
        self._make = make if make is not None else kind
        self._process: T | None = None
        self._current: contextvars.ContextVar[T | None] = contextvars.ContextVar(f"timebound_{kind.__name__}", default=None)

    def get(self) -> T:
        """The object of the innermost :meth:`use` block, else the process's."""
        current = self._current.get()
        if current is not None:
            return current
        if self._process is None:
            self._process = self._make()
        return self._process

    @contextlib.contextmanager
    def use(self, obj: T, *, name: str) -> Iterator[T]:
        """Put ``obj`` in place of the process's object inside the ``with`` block; ``name``
        (the public function the caller called) is what an error names."""
        if not isinstance(obj, self.kind):
            raise TypeError(f"{name}({obj!r}): must be a {self.kind.__name__}")
        token = self._current.set(obj)
        try:
            yield obj
        finally:
            self._current.reset(token)
