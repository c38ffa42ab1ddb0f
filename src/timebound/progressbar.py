"""Progress bars (rich) for long jobs, shown only on a terminal.

One display at a time. A command opens it with :func:`display` (``timebound reproduce``:
one line per paper, advanced by every simulation the paper runs, with the case's name);
inside it, :func:`job` adds a line for a long piece of work (a large
:func:`~timebound.sim.simulate_batch`) and :func:`note` reports a finished simulation.
Outside a display, :func:`job` opens its own when asked to (``enabled=True``) or, with
``enabled=None``, when :func:`on_terminal`. Everything is a no-op otherwise: nothing is
written when the output is not a terminal (a pipe, a CI log, a notebook), when
``TIMEBOUND_NO_PROGRESS`` is set, or when a command was given ``--no-progress``.

The bars go to standard output (as the tables of the commands do); what is printed while
a display is open appears above the bars.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import sys
from collections.abc import Iterator

__all__ = ["on_terminal", "display", "job", "note", "Job", "shown_lines"]

_ACTIVE: contextvars.ContextVar = contextvars.ContextVar("timebound_progress", default=None)


def on_terminal() -> bool:
    """Whether progress bars show by default: standard output is a terminal (not a pipe,
    a file, a CI log or a notebook; ``FORCE_COLOR`` does not count), ``TERM`` is not
    ``dumb`` and ``TIMEBOUND_NO_PROGRESS`` is unset (or empty)."""
    if os.environ.get("TIMEBOUND_NO_PROGRESS") or os.environ.get("TERM") == "dumb":
        return False
    try:
        return bool(sys.stdout.isatty())
    except (AttributeError, ValueError):  # a replaced or closed stream
        return False


class Job:
    """A line of a display: :meth:`advance` by completed units, :meth:`describe` to rename."""

    def __init__(self, progress=None, task=None, base: str = ""):
        self._progress, self._task, self.base = progress, task, base

    @property
    def shown(self) -> bool:
        return self._progress is not None

    def advance(self, n: float = 1) -> None:
        if self._progress is not None:
            self._progress.advance(self._task, n)

    def describe(self, text: str) -> None:
        if self._progress is not None:
            self._progress.update(self._task, description=text)


class _Display:
    def __init__(self, progress):
        self.progress = progress
        self.current: Job | None = None  # the line that note() advances


def _new_progress(console=None):
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(
        SpinnerColumn(),
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console or Console(),
        transient=True,
    )


@contextlib.contextmanager
def display(enabled: bool | None = None, *, console=None) -> Iterator[bool]:
    """Open the display for a command (``enabled=None``: :func:`on_terminal`); yields
    whether it is shown. Nested calls reuse the open display. ``console``: a
    ``rich.console.Console`` to draw on (default: standard output)."""
    if _ACTIVE.get() is not None:
        yield True
        return
    if not (on_terminal() if enabled is None else enabled):
        yield False
        return
    from rich.errors import LiveError

    progress = _new_progress(console)
    try:
        progress.start()
    except LiveError:  # another live display owns the console: stay silent
        yield False
        return
    token = _ACTIVE.set(_Display(progress))
    try:
        yield True
    finally:
        _ACTIVE.reset(token)
        progress.stop()


@contextlib.contextmanager
def job(description: str, total: float | None = None, *, enabled: bool | None = None, counts: bool = False) -> Iterator[Job]:
    """A line for a piece of work of ``total`` units (``None``: unknown). Inside an open
    display it is added there (and removed when done); outside, a display is opened for it
    when ``enabled`` (``None``: :func:`on_terminal`); ``enabled=False`` shows nothing,
    in a display or not. ``counts=True`` makes it the line that
    :func:`note` advances (a paper's simulations). Yields a :class:`Job` (a no-op when
    nothing is shown)."""
    if enabled is False:
        yield Job()
        return
    if _ACTIVE.get() is None:
        with display(enabled) as shown:
            if not shown:
                yield Job()
                return
            with job(description, total, counts=counts) as inner:
                yield inner
        return
    disp = _ACTIVE.get()
    task = disp.progress.add_task(description, total=total)
    line = Job(disp.progress, task, description)
    previous = disp.current
    if counts:
        disp.current = line
    try:
        yield line
    finally:
        disp.current = previous
        disp.progress.remove_task(task)


def note(name: str) -> None:
    """A simulation called ``name`` finished: advance the counting line of the open
    display, if any, and show the name."""
    disp = _ACTIVE.get()
    if disp is not None and disp.current is not None:
        disp.current.advance(1)
        disp.current.describe(f"{disp.current.base}: {name}")


def shown_lines() -> dict[str, tuple[float, float | None]]:
    """The lines the open display shows now, ``{description: (completed, total)}``; empty when
    no display is open."""
    disp = _ACTIVE.get()
    if disp is None:
        return {}
    return {t.description: (t.completed, t.total) for t in disp.progress.tasks}
