"""A writable numba cache for every user, chosen before any kernel is compiled.

The kernels are ``@njit(cache=True)``. numba caches next to the source (``__pycache__``),
else in ``$XDG_CACHE_HOME``/``~/.cache/numba``; a user with no writable home who cannot
write the installed package (the usual case for a system install) gets ``RuntimeError:
cannot cache function ...: no locator available`` at import. :func:`ensure_cache_dir`
runs first in the package ``__init__``: when neither place nor a set ``NUMBA_CACHE_DIR`` is
writable it points ``NUMBA_CACHE_DIR`` at a private per-user directory in the temp dir
(created 0700, used only if owned by this user and not writable by others: the cache
holds pickles), else a fresh ``mkdtemp`` one; if nothing is writable, caching is switched
off with one warning (kernels then compile on every run).
"""

from __future__ import annotations

import os
import stat
import sys
import tempfile
import warnings
from pathlib import Path

_PKG = Path(__file__).resolve().parent
#: Modules holding the package's ``@njit(cache=True)`` kernels (the one list: the warm-up
#: compiles these, and numba caches next to them).
KERNEL_MODULES = (
    "flatten._kernels",
    "flatten._locate",
    "flatten._mesh_kernels",
    "flatten._radial_kernels",
    "geometry._frame_kernels",
    "geometry._hf_kernels",
    "geometry._kernels",
    "io._kernels",
    "measure._kernels",
    "sampling._kernels",
    "vessel._kernels",
)
#: Package directories holding them.
_KERNEL_DIRS = tuple(sorted({name.split(".")[0] for name in KERNEL_MODULES}))


def _writable_dir(path) -> bool:
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except (OSError, ValueError):
        return False
    return True


def uid() -> int | None:
    """This process's user id (None where there are none: Windows)."""
    getuid = getattr(os, "getuid", None)
    return None if getuid is None else getuid()


def owned(st: os.stat_result) -> bool:
    """The file ``st`` describes belongs to this user (always True without user ids)."""
    return uid() is None or st.st_uid == uid()


def private_dir(path: Path) -> bool:
    """``path`` is (or is made) a directory of ours, mode 0700: not a symlink, owned by
    this user, no access for group or others."""
    try:
        path.mkdir(mode=0o700, exist_ok=True)
        st = path.lstat()
    except OSError:
        return False
    mine = owned(st)
    private = os.name == "nt" or not st.st_mode & 0o077
    return stat.S_ISDIR(st.st_mode) and mine and private and _writable_dir(path)


def _default_ok() -> bool:
    """Would numba's own locators (in-tree, then user-wide) find a writable place?"""
    dirs = [_PKG / sub for sub in _KERNEL_DIRS]
    if all(_writable_dir(d / "__pycache__") for d in dirs):
        return True
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return _writable_dir(os.path.join(base, "numba"))


def _use(path: str) -> None:
    os.environ["NUMBA_CACHE_DIR"] = path
    config = sys.modules.get("numba.core.config")
    if config is not None:  # numba already imported: its config read the environment
        config.CACHE_DIR = path


def ensure_cache_dir() -> str | None:
    """Make sure compiled kernels can be cached; return the directory chosen (None: numba's).

    See the module docstring for the order of choices.
    """
    env = os.environ.get("NUMBA_CACHE_DIR")
    if (env and _writable_dir(env)) or (not env and _default_ok()):
        return env or None
    me = "user" if uid() is None else uid()
    fallback = Path(tempfile.gettempdir()) / f"napari-curved-sections-numba-{me}"
    if private_dir(fallback):
        _use(str(fallback))
        return str(fallback)
    try:
        _use(tempfile.mkdtemp(prefix="napari-curved-sections-numba-"))
        return os.environ["NUMBA_CACHE_DIR"]
    except OSError:
        pass
    _disable_caching()
    return None


def _disable_caching() -> None:
    from numba.core import dispatcher

    warnings.warn(
        "napari-curved-sections: no writable directory for numba's cache (set "
        "NUMBA_CACHE_DIR to one); kernels are compiled on every run",
        RuntimeWarning,
        stacklevel=3,
    )
    dispatcher.Dispatcher.enable_caching = lambda self: None


#: The directory chosen on import (None: numba's default locations).
CACHE_DIR = ensure_cache_dir()
