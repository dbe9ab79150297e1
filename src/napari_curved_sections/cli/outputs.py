"""Output folders of the batch CLI: replace only our own, one writer per tree, complete or absent.

* :func:`safe_name`, :func:`unique_dirs` — a folder name per surface name (no separators,
  never ``.``/``..``, no Windows device name such as ``CON`` or ``COM1.txt``); names that
  map to one folder (``a/b`` and ``a_b``, names differing only in case) get ``-2``, ``-3`` …;
* the marker: each surface folder the CLI writes holds :data:`MARKER`, naming the folder
  and every entry written. :func:`check_replaceable` lets a folder be replaced only when
  it is absent or a real folder whose marker names it and lists every entry in it — so a
  surface named like an input or a user's file (``vol.npy``, ``data``, an OME-Zarr's
  ``0``) is refused, never deleted, and a file a user added to a surface folder is kept;
* :func:`staged_dir` — a surface is written into a fresh sibling ``.NAME.XXXXXXXX.partial``
  and renamed into place when complete; the old folder is moved aside to
  ``.NAME.XXXXXXXX.old`` between the two renames and restored on any failure;
* :func:`sweep` — what a killed run left (``.partial`` folders, an ``.old`` folder whose
  target is missing) is removed or rolled back at the next run, marker-checked;
* :func:`locked` — one writer per output *tree*: an exclusive ``flock`` on ``--out`` and a
  shared one on each of its ancestors, so ``--out X`` and ``--out X/sheet`` cannot run at
  once (either way round) while ``--out X/a`` and ``--out X/b`` can. The locks are on the
  folders themselves: nothing is left behind;
* :func:`sigterm_as_interrupt` — SIGTERM is handled like SIGINT (exit status 143).

Folders are created with ``os.mkdir``'s default mode, so they follow the umask.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import secrets
import shutil
import signal
import stat
from pathlib import Path

#: The file each surface folder written by the CLI holds (JSON).
MARKER = ".napari-curved-sections-output.json"
#: Lock file of earlier versions, removed when found.
LEGACY_LOCK = ".napari-curved-sections.lock"
#: Longest folder name made from a surface name (characters).
MAX_NAME = 120
#: Windows device names: a file or folder named so (with any extension) is the device.
RESERVED = frozenset(
    {"CON", "PRN", "AUX", "NUL"} | {f"{d}{i}" for d in ("COM", "LPT") for i in range(10)}
)
_WRITER = "napari-curved-sections"
_STALE = re.compile(r"^\.(?P<name>.+)\.(?P<token>[0-9a-f]{8})\.(?P<kind>partial|old)$")


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is, like SIGINT's ``KeyboardInterrupt``."""


class OutputConflict(ValueError):
    """An output folder cannot be written without losing what is there (one line)."""


def safe_name(name: str) -> str:
    """A folder name for a surface name.

    Only ``A-Z a-z 0-9 _ . -`` are kept (every other run of characters, line separators
    included, becomes ``_``); no leading or trailing dot; at most :data:`MAX_NAME`
    characters; a Windows device name (``CON``, ``nul``, ``COM1.txt`` …) gets a ``_``
    prefix; ``"surface"`` when nothing is left.
    """
    out = re.sub(r"[^A-Za-z0-9_.\-]+", "_", name).strip(".")[:MAX_NAME].rstrip(".")
    if out.split(".")[0].upper() in RESERVED:
        out = "_" + out
    return out or "surface"


def unique_dirs(names) -> tuple[dict[str, str], list[tuple[str, str]]]:
    """``({name: folder name}, [(name, folder) renamed to avoid a collision])``.

    Folder names are compared case-insensitively (macOS, Windows disks) and given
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


# ---- the marker ------------------------------------------------------------------------------
def _write_marker(folder: Path, name: str, entries) -> None:
    data = {"written_by": _WRITER, "version": 1, "folder": name, "entries": sorted(entries)}
    (Path(folder) / MARKER).write_text(json.dumps(data) + "\n", encoding="utf-8")


def read_marker(folder) -> dict | None:
    """The marker of ``folder`` (``{"folder": name, "entries": [...]}``), or None when it
    has none (or one that is not a regular file, or not ours)."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(Path(folder) / MARKER, flags)
    except OSError:
        return None
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        raw = f.read(1 << 20)
    try:
        data = json.loads(raw)
    except ValueError:
        return None
    ok = (
        isinstance(data, dict)
        and data.get("written_by") == _WRITER
        and isinstance(data.get("folder"), str)
        and isinstance(data.get("entries"), list)
        and all(isinstance(e, str) for e in data["entries"])
    )
    return data if ok else None


def check_replaceable(target) -> None:
    """Raise :class:`OutputConflict` unless ``target`` is absent or ours to replace.

    Ours: a real folder (not a symbolic link) whose marker names it and lists every entry
    it holds.
    """
    target = Path(target)
    if not os.path.lexists(target):
        return
    if target.is_symlink() or not target.is_dir():
        kind = "a symbolic link" if target.is_symlink() else "a file"
        raise OutputConflict(
            f"{str(target)!r} exists and is {kind}, not a folder napari-curved-sections "
            "wrote; it is left as it is (rename the surface or choose another --out)"
        )
    marker = read_marker(target)
    if marker is None or marker["folder"].lower() != target.name.lower():
        raise OutputConflict(
            f"{str(target)!r} exists and was not written by napari-curved-sections (no "
            f"{MARKER} naming it); it is left as it is (rename the surface or choose "
            "another --out)"
        )
    foreign = sorted(set(os.listdir(target)) - set(marker["entries"]) - {MARKER})
    if foreign:
        raise OutputConflict(
            f"{str(target)!r} holds {foreign[0]!r}, which napari-curved-sections did not "
            "write; move it out of the folder (or choose another --out) to replace the folder"
        )


def _fresh(parent: Path, name: str, kind: str) -> Path:
    """A path ``parent/.name.XXXXXXXX.kind`` that does not exist yet."""
    while True:
        path = parent / f".{name}.{secrets.token_hex(4)}.{kind}"
        if not os.path.lexists(path):
            return path


# ---- writing one folder ----------------------------------------------------------------------
@contextlib.contextmanager
def staged_dir(target: Path):
    """Yield a fresh folder beside ``target``; when the block succeeds it becomes ``target``.

    ``target`` must be absent or ours (:func:`check_replaceable`, checked before and
    after the block). The old folder is moved aside and deleted only once the new one is
    in place; on any error (or interrupt) the staged folder is removed and ``target`` is
    as it was.

    Raises
    ------
    OutputConflict
        ``target`` holds something napari-curved-sections did not write.
    """
    target = Path(target)
    check_replaceable(target)
    tmp = _fresh(target.parent, target.name, "partial")
    os.mkdir(tmp)  # mode 0o777 & ~umask
    old = None
    try:
        _write_marker(tmp, target.name, [])  # a killed run's leftover is recognisably ours
        yield tmp
        _write_marker(tmp, target.name, (e for e in os.listdir(tmp) if e != MARKER))
        check_replaceable(target)
        if os.path.lexists(target):
            old = _fresh(target.parent, target.name, "old")
            os.rename(target, old)
        os.rename(tmp, target)
    except BaseException:
        if old is not None and not os.path.lexists(target):
            os.rename(old, target)  # interrupted between the two renames: roll back
            old = None
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def sweep(directory) -> list[str]:
    """Clean up what an interrupted run left in ``directory``; returns notes to print.

    A ``.NAME.XXXXXXXX.partial`` folder holding our marker is removed; an
    ``.NAME.XXXXXXXX.old`` one is renamed back to ``NAME`` when ``NAME`` is missing (the
    run died between its two renames), else removed. Call it under :func:`locked`.
    """
    directory = Path(directory)
    notes = []
    for entry in os.scandir(directory):
        m = _STALE.match(entry.name)
        if m is None or not entry.is_dir(follow_symlinks=False):
            continue
        marker = read_marker(entry.path)
        if marker is None or marker["folder"] != m["name"]:
            continue
        target = directory / m["name"]
        if m["kind"] == "old" and not os.path.lexists(target):
            os.rename(entry.path, target)
            notes.append(f"restored {str(target)!r}, moved aside by an interrupted run")
        else:
            shutil.rmtree(entry.path, ignore_errors=True)
    legacy = directory / LEGACY_LOCK
    with contextlib.suppress(OSError):
        st = os.lstat(legacy)
        if stat.S_ISREG(st.st_mode) and st.st_size <= 32:
            os.unlink(legacy)
    return notes


# ---- one writer per tree -----------------------------------------------------------------------
def _makedirs(path: Path) -> list[Path]:
    """Create ``path`` and its missing parents (umask mode); returns those created."""
    path = Path(os.path.abspath(path))
    missing, p = [], path
    while not os.path.lexists(p):
        missing.append(p)
        p = p.parent
    if p.is_symlink() and not p.exists():
        raise OutputConflict(
            f"--out {str(path)!r}: {str(p)!r} is a symbolic link to "
            f"{os.readlink(p)!r}, which does not exist; create it or choose another --out"
        )
    if not p.is_dir():
        raise OutputConflict(f"--out {str(path)!r}: {str(p)!r} exists and is not a folder")
    created = []
    for d in reversed(missing):
        os.mkdir(d)
        created.append(d)
    return created


def _holders(fd: int, mode: str | None = None) -> list[str]:
    """Pids holding a ``flock`` on ``fd``'s file (from ``/proc/locks``; [] elsewhere)."""
    st = os.fstat(fd)
    dev = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    exact, by_inode = [], []
    try:
        with open("/proc/locks", encoding="ascii", errors="replace") as f:
            lines = f.read(1 << 22).splitlines()
    except OSError:
        return []
    for line in lines:
        parts = line.split()
        if "->" in parts or len(parts) < 6 or parts[1] != "FLOCK":
            continue
        if mode is not None and parts[3] != mode:
            continue
        if parts[5] == dev:
            exact.append(parts[4])
        elif parts[5].rsplit(":", 1)[-1] == str(st.st_ino):
            by_inode.append(parts[4])
    return exact or by_inode


def _lock(path: str, exclusive: bool, out: str) -> int | None:
    """An fd holding a ``flock`` on the folder ``path`` (None where folders cannot be
    locked or opened); raises :class:`OutputConflict` when another run holds it."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no advisory lock
        return None
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | os.O_CLOEXEC)
    except OSError:  # an ancestor we may not read: it cannot be locked, nor written
        return None
    try:
        fcntl.flock(fd, (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB)
    except BlockingIOError:
        pids = _holders(fd, None if exclusive else "WRITE")
        os.close(fd)
        pid = f" (pid {', '.join(sorted(set(pids)))})" if pids else ""
        if exclusive:
            raise OutputConflict(
                f"--out {out!r} is in use by another napari-curved-sections run{pid}, writing "
                "into it or into a folder inside it; wait for it to finish or choose another "
                "--out"
            ) from None
        raise OutputConflict(
            f"--out {out!r} is inside {path!r}, which another napari-curved-sections run "
            f"writes into{pid}; wait for it to finish or choose another --out"
        ) from None
    except OSError as exc:
        os.close(fd)
        if exc.errno in (errno.ENOLCK, errno.EBADF, errno.EINVAL, errno.EOPNOTSUPP):
            return None  # a file system without flock on folders
        raise
    return fd


@contextlib.contextmanager
def locked(directory):
    """Hold ``directory`` (created if missing) and its tree for one run.

    An exclusive ``flock`` on the folder and a shared one on each ancestor: a second
    run into the same folder, into a folder inside it or into one containing it refuses
    with one line (naming the holder's pid where ``/proc/locks`` tells). Folders created
    here and still empty at the end are removed again.

    Raises
    ------
    OutputConflict
        Another run holds the tree, or a part of the path is a dangling symbolic link or
        a file.
    """
    directory = Path(directory)
    created = _makedirs(directory)
    fds = []
    try:
        real = os.path.realpath(directory)
        fd = _lock(real, True, str(directory))
        fds.append(fd)
        parent = os.path.dirname(real)
        while True:
            fds.append(_lock(parent, False, str(directory)))
            up = os.path.dirname(parent)
            if up == parent:
                break
            parent = up
        yield
    finally:
        for fd in fds:
            if fd is not None:
                os.close(fd)
        for d in reversed(created):
            with contextlib.suppress(OSError):
                os.rmdir(d)  # only when empty: nothing was written into it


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
