"""Output files: atomic writes that respect the umask, optional fsync, and output-path checks.

* :func:`atomic_write`: a file is either its old or its complete new version, never half.
  The new file gets the mode an ordinary ``open(path, "w")`` would give it
  (``0o666 & ~umask``, 0644 typically), not the 0600 of :func:`tempfile.mkstemp`.
* :func:`check_output_file` / :func:`check_output_dir`: check an output location before any
  computing, so that a read-only folder, a parent that is a file or a directory given as a
  file path is reported at once, as an :class:`OutputPathError` naming the path and the rule.
* :func:`remove_stale_tmp`: delete the temporary files an interrupted writer left behind.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

TMP_SUFFIX = ".tmp"


class OutputPathError(OSError):
    """An output location that cannot be written; the message names the path and the rule."""

    def __init__(self, path: str | Path, rule: str):
        self.path, self.rule = str(path), rule
        super().__init__(f"output {self.path!r}: {rule}")


def current_umask() -> int:
    """The process umask (read without changing it for longer than two system calls)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - a folder that cannot be opened (some platforms)
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - file systems without directory fsync
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | Path, write: Callable[[str], object], suffix: str = TMP_SUFFIX, *, fsync: bool = False) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it onto ``path``.

    ``suffix`` is the temporary file's extension (for writers that infer the format from it,
    such as matplotlib); the temporary name is ``.<name>.<random><suffix>``. The temporary
    file is removed if ``write`` raises. The final file's mode is ``0o666 & ~umask``. With
    ``fsync`` the file's data and then its folder entry are flushed to disk before returning
    (for checkpoints that a resume trusts).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~current_umask())
        if fsync:
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    if fsync:
        _fsync_dir(path.parent)
    return path


def write_text_atomic(path: str | Path, text: str, *, fsync: bool = False) -> Path:
    """Write ``text`` to ``path`` atomically."""

    def write(tmp: str) -> None:
        with open(tmp, "w") as fh:
            fh.write(text)

    return atomic_write(path, write, fsync=fsync)


def claim_manifest(path: str | Path, manifest: dict, error: type[Exception], mismatch: Callable[[dict], str], *, fsync: bool = False) -> None:
    """Bind an output folder to one job through its manifest file ``path``: written (atomically)
    when absent; when present it must carry ``manifest["fingerprint"]``. An unreadable file, or
    another job's fingerprint, raises ``error``; ``mismatch(old)`` words the latter (``old``: the
    stored manifest, ``{}`` when it is not a table). Used by verify, falsify and tune to resume."""
    path = Path(path)
    if not path.exists():
        write_text_atomic(path, json.dumps(manifest, indent=2, sort_keys=True), fsync=fsync)
        return
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise error(f"{path} is unreadable ({type(exc).__name__}: {exc}); use --fresh to discard the folder") from None
    old = old if isinstance(old, dict) else {}
    if old.get("fingerprint") != manifest["fingerprint"]:
        raise error(mismatch(old))


def remove_stale_tmp(folder: str | Path, older_than_s: float = 0.0) -> list[Path]:
    """Delete the temporary files of :func:`atomic_write` (``.*<random>*.tmp`` and friends
    whose name starts with a dot) in ``folder`` that are older than ``older_than_s``.

    Only call this on a folder this process holds the lock of (a live writer's temporary
    file would be removed under it otherwise). Returns the files removed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    now, removed = time.time(), []
    for f in folder.iterdir():
        if f.name.startswith(".") and f.name.endswith(TMP_SUFFIX) and f.is_file():
            try:
                if now - f.stat().st_mtime >= older_than_s:
                    f.unlink()
                    removed.append(f)
            except FileNotFoundError:  # pragma: no cover - removed meanwhile
                pass
    return removed


def _nearest_existing(path: Path) -> Path:
    cur = path
    while not cur.exists() and not cur.is_symlink():
        if cur.parent == cur:
            break
        cur = cur.parent
    return cur


def _probe_writable(folder: Path) -> str | None:
    """None if a file can be created in the existing folder ``folder``, else the reason."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".timebound-probe.", suffix=TMP_SUFFIX)
    except OSError as exc:
        return f"folder {str(folder)!r} is not writable ({exc.strerror or exc})"
    os.close(fd)
    os.unlink(tmp)
    return None


def _writable_below(path: Path, start: Path) -> Path:
    """``path`` when the nearest existing folder at or above ``start`` is a writable folder;
    :class:`OutputPathError` otherwise."""
    base = _nearest_existing(start)
    if not base.is_dir():
        raise OutputPathError(path, f"its parent {str(base)!r} is a file, not a folder")
    reason = _probe_writable(base)
    if reason:
        raise OutputPathError(path, reason)
    return path


def check_output_dir(path: str | Path) -> Path:
    """Check that ``path`` is, or can be created as, a writable folder; raise
    :class:`OutputPathError` otherwise. Creates nothing (a probe file in the nearest
    existing folder is created and removed at once)."""
    path = Path(path).expanduser()
    if path.exists() and not path.is_dir():
        raise OutputPathError(path, "exists and is not a folder (an output folder is expected here)")
    return _writable_below(path, path.absolute())


def check_output_file(path: str | Path) -> Path:
    """Check that a file can be written at ``path`` (its folder exists or can be created and
    is writable, and ``path`` is not a folder); raise :class:`OutputPathError` otherwise."""
    raw = os.fspath(path)  # before Path() drops a trailing separator ("newdir/" names a folder)
    path = Path(path).expanduser()
    if path.is_dir():
        raise OutputPathError(path, "is an existing folder; give a file path (e.g. run.nc)")
    if raw.endswith(os.sep) or (os.altsep and raw.endswith(os.altsep)) or path.name in ("", ".", ".."):
        raise OutputPathError(raw, f"names a folder (trailing {os.sep!r}); give a file path (e.g. {str(path / 'run.nc')!r})")
    return _writable_below(path, path.absolute().parent)
