"""What the ``timebound verify``, ``falsify`` and ``tune`` handlers share: the executor of
their ``--executor`` / ``--ray-address`` options, and verify's and falsify's ``--replay K``
output (the parsers are in :mod:`timebound.cli`)."""

from __future__ import annotations

import sys

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .replay import Replay

__all__ = ["executor_from_options", "print_replay"]


@contextmanager
def executor_from_options(args, ray_executor: Callable[[str | None], Any] | None = None) -> Iterator[Any]:
    """``ray_executor(args.ray_address)`` for ``--executor ray`` (default: a
    :class:`~timebound.verify.RayExecutor`, one task per chunk), closed on leaving the block;
    None (run in this process) otherwise."""
    executor = None
    if args.executor == "ray":
        if ray_executor is None:
            from .executors import RayExecutor as ray_executor
        executor = ray_executor(args.ray_address)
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
        print(f"error: --replay {index}: {exc}", file=sys.stderr)  # plain: a message may hold [...]
        return 2
    console.print(rep.describe())
    console.print(f"wrote {out_dir / f'replay_{index}.nc'}")
    return 0
