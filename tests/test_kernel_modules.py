"""One list of the compiled-kernel modules: every ``cache=True`` kernel is in it.

The warm-up compiles :data:`KERNEL_MODULES` and the numba cache check looks for a writable
``__pycache__`` in their folders; a folder missing there (``vessel`` was, issue 27) gave
numba's "no locator available" RuntimeError on import when only that folder was read-only.
"""

import re
from pathlib import Path

from napari_curved_sections import _numba_cache, _warmup

PKG = Path(_numba_cache.__file__).parent


def _modules_with_cached_kernels() -> set[str]:
    found = set()
    for path in PKG.rglob("*.py"):
        if re.search(r"njit\([^)]*cache=True", path.read_text(encoding="utf-8")):
            rel = path.relative_to(PKG).with_suffix("")
            found.add(".".join(rel.parts))
    return found - {"_numba_cache", "_warmup"}  # they only mention it


def test_every_cached_kernel_module_is_listed_once():
    assert _modules_with_cached_kernels() == set(_numba_cache.KERNEL_MODULES)
    assert _warmup.KERNEL_MODULES is _numba_cache.KERNEL_MODULES


def test_the_cache_check_covers_every_kernel_folder():
    folders = {m.split(".")[0] for m in _numba_cache.KERNEL_MODULES}
    assert "vessel" in folders and set(_numba_cache._KERNEL_DIRS) == folders
