"""Compile the numba kernels into numba's on-disk cache in a separate process.

On a fresh install the first call of each ``@njit(cache=True)`` kernel compiles it; the
compiler holds the GIL, so even a worker thread freezes the UI (8.7 s for the first
Build, measured in issue 15). This module runs a small workload through every kernel
with the argument types the plugin uses (the sampling kernels once per common volume
dtype) in a *separate process*; the plugin's jobs wait for that process off the UI
thread and then load the cached machine code instead of compiling.

Run it directly (``python -m napari_curved_sections._warmup``; the set-up command
``scripts/dev.sh`` does after installing), or let the plugin start it in the background
(:func:`start`). It writes a stamp file next to numba's cache (``NUMBA_CACHE_DIR`` when
set) keyed by the kernel sources and the numba/Python versions, so a warm cache is not
warmed again. No napari import.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

__all__ = ["is_warm", "kernels", "main", "run", "running", "start", "wait"]

#: Modules holding the package's compiled kernels.
KERNEL_MODULES = (
    "flatten._kernels",
    "flatten._locate",
    "flatten._radial_kernels",
    "geometry._kernels",
    "measure._kernels",
    "sampling._kernels",
)
#: Volume dtypes the sampling kernels are compiled for.
DTYPES = ("float32", "float64", "uint8", "uint16", "int16", "int32")

_PKG = Path(__file__).resolve().parent
_lock = threading.Lock()
_proc: subprocess.Popen | None = None


def kernels() -> list:
    """The package's numba dispatchers (``(qualified name, dispatcher)`` pairs)."""
    from numba.core.registry import CPUDispatcher

    out = []
    for name in KERNEL_MODULES:
        mod = importlib.import_module(f"{__package__}.{name}")
        for attr, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher):
                out.append((f"{name}.{attr}", obj))
    return out


def _cache_dir() -> Path:
    from numba.core import config

    if config.CACHE_DIR:
        return Path(config.CACHE_DIR)
    here = _PKG / "__pycache__"  # numba's in-tree cache, when the package is writable
    return here if os.access(_PKG, os.W_OK) else Path(tempfile.gettempdir())


def _stamp() -> Path:
    import numba

    h = hashlib.sha1(f"{numba.__version__} {platform.python_version()}".encode())
    for name in KERNEL_MODULES:
        path = _PKG.joinpath(*name.split(".")).with_suffix(".py")
        st = path.stat()
        h.update(f"{name} {st.st_mtime_ns} {st.st_size}".encode())
    return _cache_dir() / f"napari-curved-sections-warm-{h.hexdigest()[:16]}"


def is_warm() -> bool:
    """True when this cache was warmed for the current kernel sources."""
    try:
        return _stamp().exists()
    except OSError:
        return False


def run(on_stage=None) -> None:
    """The workload: every kernel once with the plugin's argument types (this process).

    ``on_stage(name)`` is called once the kernels of a Build (stage ``"build"``:
    geometry and sampling) are compiled, before the flattening ones.
    """
    import dask.array as da

    from .flatten import distortion
    from .flatview import FlatView
    from .geometry.meshes import build_surface
    from .measure import enclosed_area, polyline_length
    from .sampling import sample, surface_texture
    from .spec import FlattenSpec

    z = np.linspace(4.0, 20.0, 5)
    rows = [np.stack([np.full(5, zz), 10 + 2 * np.sin(z / 4 + i), z], 1) for i, zz in
            enumerate((4.0, 10.0, 16.0))]  # fmt: skip
    coons, _ = build_surface("coons", rows)
    ruled, _ = build_surface("ruled", [rows[1]], width=8.0, theta=10.0)
    coons.mesh(150, 150)  # >= 20k points: the parallel Coons kernel (geometry._kernels)
    base = np.random.default_rng(0).random((24, 24, 24)) * 100
    volumes = []
    for dtype in DTYPES:
        vol = base.astype(dtype)
        # chunked reads (dask / zarr volumes and pyramids) go through other kernels
        lazy = da.from_array(vol, chunks=12)
        volumes.append((vol, [lazy, lazy[::2, ::2, ::2]]))
        for surf in (coons, ruled):
            verts, _faces, _uv = surf.mesh(9, 9)
            for order in (0, 1):
                sample(vol, verts.astype(np.float32), order=order)
                sample(vol, verts, order=order)
                sample(lazy, verts.astype(np.float32), order=order)
            surface_texture(surf, vol, atlas_shape=(16, 16))
        surface_texture(coons, volumes[-1][1], atlas_shape=(16, 16))
    if on_stage is not None:
        on_stage("build")
    for vol, pyramid in volumes:
        view = FlatView(coons, vol, spec=FlattenSpec(pixel_size=1.0))
        view.render()
        view.render(preview=True)
        view.render(thickness=2.0, slab="max")
        FlatView(coons, pyramid, spec=FlattenSpec(pixel_size=1.0)).render()
    methods = (
        ("parallel", coons),
        ("radial", coons),
        ("bennis", coons),
        ("ruled", ruled),
        ("parallel", ruled),
    )
    for method, surf in methods:
        view = FlatView(surf, base, spec=FlattenSpec(method=method, pixel_size=1.0))
        r = view.render()
        view.render(preview=True, **({"phi": 20.0} if method == "parallel" else {}))
        distortion(r.flat)
        r.distortion_map  # noqa: B018 - flipped faces, per-pixel D
        lo, hi = r.flat.bounds()
        poly = lo + (hi - lo) * np.array([[0.3, 0.3], [0.7, 0.3], [0.7, 0.7], [0.3, 0.7]])
        uv_roi = view.roi_from_flat(r, poly)
        if method != "ruled":
            view.render(roi=[list(p) for p in uv_roi])
        r.flat.locate(poly)
        polyline_length(r.flat, poly[:2])
        enclosed_area(r.flat, poly)


def main(argv=None) -> int:
    """Warm the cache (no-op when warm; ``--force`` to run anyway); 0 on success."""
    argv = sys.argv[1:] if argv is None else argv
    if "--force" not in argv and is_warm():
        return 0
    run(on_stage=_mark)
    _mark(None)
    return 0


def _marker(stage: str | None) -> Path:
    stamp = _stamp()
    return stamp if stage is None else stamp.with_name(f"{stamp.name}.{stage}")


def _mark(stage: str | None) -> None:
    try:
        path = _marker(stage)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.touch()
    except OSError:
        pass  # the cache itself is written; only the shortcut for next time is lost


def start() -> subprocess.Popen | None:
    """Start the warm-up process in the background once (None when the cache is warm).

    The child inherits the environment (``NUMBA_CACHE_DIR`` included) and compiles into
    the same cache this process loads from.
    """
    global _proc
    with _lock:
        if _proc is not None:
            return _proc
        if is_warm():
            return None
        _proc = subprocess.Popen(
            [sys.executable, "-m", f"{__package__}._warmup"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        return _proc


def running() -> bool:
    """True while a warm-up process started here is still compiling."""
    return _proc is not None and _proc.poll() is None


def wait(timeout: float | None = None, *, stage: str | None = None) -> bool:
    """Block until the warm-up process (if any) has finished — or only its ``stage``
    (``"build"``: the kernels of a surface Build) — True unless ``timeout`` ran out.

    Call it off the UI thread: sleeping and waiting on a process release the GIL.
    """
    proc = _proc
    if proc is None:
        return True
    end = None if timeout is None else time.monotonic() + timeout
    marker = None if stage is None else _marker(stage)
    while proc.poll() is None:
        if marker is not None and marker.exists():
            return True
        if end is not None and time.monotonic() >= end:
            return False
        time.sleep(0.05)
    return True


if __name__ == "__main__":  # pragma: no cover - the background process
    sys.exit(main())
