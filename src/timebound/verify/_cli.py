"""What the ``timebound verify`` and ``timebound falsify`` handlers share: the executor of
their ``--executor`` / ``--ray-address`` options and their ``--replay K`` output (the parsers
are in :mod:`timebound.cli`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .executors import AbstractExecutor
    from .replay import Replay

__all__ = ["executor_from_options", "print_replay"]


@contextmanager
def executor_from_options(args) -> Iterator[AbstractExecutor | None]:
    """A :class:`~timebound.verify.RayExecutor` at ``args.ray_address`` for ``--executor ray``,
    closed on leaving the block; None (run in this process) otherwise."""
    executor = None
    if args.executor == "ray":
        from .executors import RayExecutor

        executor = RayExecutor(args.ray_address)
    try:
        yield executor
    finally:
        if executor is not None:
            executor.close()


def print_replay(console, replay: Callable[[], Replay], index: int, out_dir: Path, errors: tuple[type[Exception], ...] = (ValueError,)) -> int:
    """``--replay K``: ``replay()`` (which writes ``replay_K.nc`` under ``out_dir``), then its
    one-line description and the file written; exit code 0, or 2 after printing one of
    ``errors``."""
    try:
        rep = replay()
    except errors as exc:
        console.print(f"[red]error:[/red] --replay {index}: {exc}")
        return 2
    console.print(rep.describe())
    console.print(f"wrote {out_dir / f'replay_{index}.nc'}")
    return 0
