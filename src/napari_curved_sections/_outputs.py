"""Output directories of the batch CLI: unique names, one writer, complete or absent.

* :func:`unique_dirs` — surface names that sanitize to one directory name (``a/b`` and
  ``a_b``, ``..`` and ``surface``, names differing only in case on a case-insensitive
  disk) get ``-2``, ``-3`` … suffixes instead of overwriting each other;
* :func:`staged_dir` — a surface is written into a temporary sibling directory and
  renamed into place when complete, so an interrupted run never leaves a directory
  that looks complete (an old ``flat.json`` beside new images, a truncated TIFF);
* :func:`locked` — one run at a time per ``--out`` (an exclusive ``flock``): a second
  run refuses with a clear line instead of interleaving files;
* :func:`sigterm_as_interrupt` — SIGTERM is handled like SIGINT (exit status 143).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import tempfile
from pathlib import Path

LOCK_NAME = ".napari-curved-sections.lock"


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is, like SIGINT's ``KeyboardInterrupt``."""


def safe_name(name: str) -> str:
    """A directory name for a surface name (no separators, never '.' or '..')."""
    return re.sub(r"[^A-Za-z0-9_.\-]+", "_", name).strip(".") or "surface"


def unique_dirs(names) -> tuple[dict[str, str], list[tuple[str, str]]]:
    """``({name: directory name}, [(name, directory) renamed to avoid a collision]``.

    Directory names are compared case-insensitively (macOS, Windows disks) and given
    ``-2``, ``-3`` … suffixes in order of appearance.
    """
    out, taken, renamed = {}, set(), []
    for name in names:
        base = safe_name(name)
        cand, k = base, 1
        while cand.lower() in taken:
            k += 1
            cand = f"{base}-{k}"
        taken.add(cand.lower())
        out[name] = cand
        if cand != base:
            renamed.append((name, cand))
    return out, renamed


@contextlib.contextmanager
def staged_dir(target: Path):
    """Yield a fresh temporary sibling of ``target``; on success it replaces ``target``.

    The old directory (if any) is moved aside and deleted only after the new one is in
    place; on any error (or interrupt) the temporary directory is removed and ``target``
    is left as it was.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".partial", dir=target.parent))
    try:
        yield tmp
        old = None
        if target.exists() or target.is_symlink():
            old = Path(
                tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent)
            )
            os.replace(target, old / "d")
        os.replace(tmp, target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


@contextlib.contextmanager
def locked(directory: Path):
    """Hold an exclusive lock on ``directory`` (created if missing) for the block.

    Raises
    ------
    ValueError
        Another process holds it (one clear line, naming that process when known).
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows: no advisory lock
            fcntl = None
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "?"
                raise ValueError(
                    f"--out {str(directory)!r} is in use by another napari-curved-sections run "
                    f"(pid {holder}); wait for it to finish or choose another --out"
                ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)


@contextlib.contextmanager
def sigterm_as_interrupt():
    """Within the block, SIGTERM raises :class:`Terminated` in the main thread."""

    def handler(signum, frame):
        raise Terminated()

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except (ValueError, OSError):  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
