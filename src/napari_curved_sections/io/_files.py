"""Safe file primitives: bounded reads of regular files, atomic writes that keep the mode."""

from __future__ import annotations

import os
import stat
import tempfile


def read_regular_file(path, limit: int) -> bytes:
    """Read at most ``limit + 1`` bytes of ``path``, refusing anything but a regular file.

    A FIFO or a device would block (or never end): the file is opened non-blocking and
    checked with ``fstat`` on the open descriptor (no race between check and read).

    Raises
    ------
    OSError
        Cannot be opened or read.
    ValueError
        Not a regular file (a directory, FIFO, socket or device).
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    fd = os.open(os.fspath(path), flags)
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = (
                "a directory"
                if stat.S_ISDIR(mode)
                else "a FIFO"
                if stat.S_ISFIFO(mode)
                else "a socket"
                if stat.S_ISSOCK(mode)
                else "a device"
            )
            raise ValueError(f"not a regular file ({kind}); pass a *.curved.json file")
        chunks, left = [], limit + 1
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)


def atomic_write_text(path, text: str) -> str:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the path actually written.

    The data goes to an unpredictable temporary file created exclusively in the target's
    directory (:func:`tempfile.mkstemp`: a planted symlink is never followed), is flushed
    to disk and renamed over the target, so a crash leaves either the old or the new file,
    never half of one. An existing file keeps its permission bits (a 0600 file stays
    0600); a new one gets the usual ``0666 & ~umask``. When ``path`` is a symlink the
    link is kept and its *target* is replaced (the link is resolved first).
    """
    target = os.path.realpath(os.fspath(path))
    directory = os.path.dirname(target) or "."
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        mode = 0o666 & ~_umask()
    prefix = f".{os.path.basename(target)}."
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return target


def _umask() -> int:
    """The process umask, read without changing it where the OS allows (thread safety)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    umask = os.umask(0o022)
    os.umask(umask)
    return umask
