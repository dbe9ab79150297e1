"""Compile the numba kernels into numba's on-disk cache in a separate process.

On a fresh install the first call of each ``@njit(cache=True)`` kernel compiles it; the
compiler holds the GIL, so even a worker thread freezes the UI (8.7 s for the first
Build, measured in issue 15). This module runs a small workload through every kernel
with the argument types the plugin uses, in a *separate process*, one **stage** at a
time; the plugin's jobs wait (off the UI thread) only for the stages they need, then
load the cached machine code instead of compiling.

Stages (each leaves a marker file when its kernels are in the cache):

``build-<dtype>``
    a surface Build on an in-memory volume of that dtype: geometry (spline, Coons, ruled;
    the parallel Coons kernel) and sampling (both orders).
``flatten``
    parallel-plane, ruled and Bennis flattening, distortion, ROI, picking and
    measurement (one dtype).
``flatten-radial``
    radial (geodesic polar) flattening, compiled apart: it takes half as long again as
    all the others and only a radial view needs it.
``render-<dtype>``
    a flat view's texture extraction from a volume of that dtype (dense, preview, slab).
``chunked-<dtype>``
    the chunked reads of a lazy (dask / zarr) volume or pyramid of that dtype: Build and
    flat view (their kernels take twice as long to compile as all the others of a Build,
    so an in-memory volume does not wait for them).
``vessel``
    the vessel tools (frames, straightening, cross-sections).

Other packages add stages of their own with :func:`register` (the plugin: napari's own
Shapes kernels, in :mod:`napari_curved_sections.plugin.warmup`, whose ``python -m`` run
is then the process started).

The process runs the stages a job asked for first (:func:`need` writes them to a request
file the process reads between stages), then the rest. Run it directly (``python -m
napari_curved_sections._warmup [--dtype D ...]``; the set-up command ``scripts/dev.sh``
does after installing), or let the plugin start it in the background (:func:`start`).
Markers live next to numba's cache (``NUMBA_CACHE_DIR`` when set), keyed by the kernel
sources and the numba/Python versions, so a warm cache is not warmed again. No napari
import.
"""

from __future__ import annotations

import functools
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

from ._numba_cache import KERNEL_MODULES

__all__ = [
    "current",
    "is_warm",
    "kernels",
    "main",
    "missing",
    "need",
    "register",
    "run_stage",
    "running",
    "stages_for",
    "start",
    "volume_key",
    "wait",
]

#: Volumes warmed by default (:func:`volume_key`: dtype, ``x3`` = RGB); others on request.
DTYPES = ("float32", "uint8", "int16", "uint16", "float64", "int32", "uint8x3")

_PKG = Path(__file__).resolve().parent
_lock = threading.Lock()
_proc: subprocess.Popen | None = None
_EXTRA: dict = {}  # stage name -> workload, from register()
_module = __name__  # what `python -m` runs as the warm-up process


def register(stage: str, workload, module: str) -> None:
    """Add a stage (run after the first flat view's stages) whose ``workload()``
    compiles another package's kernels; ``module`` — importing it registers the same
    stages — becomes the warm-up process (``python -m module``)."""
    global _module
    _EXTRA[stage] = workload
    _module = module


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


# ---- markers ---------------------------------------------------------------------------
def _cache_dir() -> Path:
    from numba.core import config

    if config.CACHE_DIR:
        return Path(config.CACHE_DIR)
    here = _PKG / "__pycache__"  # numba's in-tree cache, when the package is writable
    return here if os.access(_PKG, os.W_OK) else Path(tempfile.gettempdir())


@functools.cache
def _stamp() -> Path:
    import numba

    h = hashlib.sha1(f"{numba.__version__} {platform.python_version()}".encode())
    for name in KERNEL_MODULES:
        path = _PKG.joinpath(*name.split(".")).with_suffix(".py")
        st = path.stat()
        h.update(f"{name} {st.st_mtime_ns} {st.st_size}".encode())
    return _cache_dir() / f"napari-curved-sections-warm-{h.hexdigest()[:16]}"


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


def _done(stage: str | None) -> bool:
    try:
        return _marker(stage).exists()
    except OSError:
        return False


def is_warm() -> bool:
    """True when every default stage was warmed for the current kernel sources."""
    return _done(None)


def volume_key(dtype=None, channels: int | None = None) -> str:
    """The name of a volume kind in stage names: ``"float32"``, ``"uint8x3"`` (RGB) …"""
    d = np.dtype(dtype if dtype is not None else np.float32).name
    return d if not channels else f"{d}x{int(channels)}"


def stages_for(
    job: str, key: str = "float32", *, chunked: bool = False, method: str = "parallel"
) -> list[str]:
    """The stages a plugin ``job`` needs: ``"build"`` (a surface rebuild), ``"flatten"``
    (a flat view render or drag frame, by ``method``) or ``"vessel"``, for a volume of
    :func:`volume_key` ``key``, read by chunks (dask, zarr, pyramids) if ``chunked``."""
    extra = [f"chunked-{key}"] if chunked else []
    if job == "build":
        return [f"build-{key}", *extra]
    if job == "flatten":
        extra += ["flatten-radial"] if method == "radial" else []
        return [f"build-{key}", "flatten", f"render-{key}", *extra]
    if job == "vessel":
        return [f"build-{key}", "vessel", *extra]
    raise ValueError(f"job must be 'build', 'flatten' or 'vessel', got {job!r}")


def missing(stages) -> list[str]:
    """The ``stages`` not yet in the cache."""
    return [s for s in stages if not _done(s)]


def _default_stages(first=()) -> list[str]:
    dtypes = list(dict.fromkeys([*first, *DTYPES]))
    first = dtypes[0]
    out = [f"build-{first}", "flatten", f"render-{first}", *_EXTRA]
    for d in dtypes[1:]:
        out += [f"build-{d}", f"render-{d}"]
    return [*out, "flatten-radial", "vessel", *(f"chunked-{d}" for d in dtypes)]


# ---- the workloads ---------------------------------------------------------------------
def _surfaces():
    from .geometry.meshes import build_surface

    z = np.linspace(4.0, 20.0, 5)
    rows = [np.stack([np.full(5, zz), 10 + 2 * np.sin(z / 4 + i), z], 1) for i, zz in
            enumerate((4.0, 10.0, 16.0))]  # fmt: skip
    coons, _ = build_surface("coons", rows)
    ruled, _ = build_surface("ruled", [rows[1]], width=8.0, theta=10.0)
    return coons, ruled


def _volume(key: str):
    import dask.array as da

    dtype, _, channels = key.partition("x")
    shape = (24, 24, 24, int(channels)) if channels else (24, 24, 24)
    vol = (np.random.default_rng(0).random(shape) * 100).astype(dtype)
    lazy = da.from_array(vol, chunks=12)  # dask / zarr volumes and pyramids
    return vol, [lazy, lazy[::2, ::2, ::2]]


def _build(key: str) -> None:
    from .sampling import sample, surface_texture

    coons, ruled = _surfaces()
    coons.mesh(150, 150)  # >= 20k points: the parallel Coons kernel (geometry._kernels)
    vol, _ = _volume(key)
    for surf in (coons, ruled):
        verts, _faces, _uv = surf.mesh(9, 9)
        for order in (0, 1):
            sample(vol, verts.astype(np.float32), order=order)
            sample(vol, verts, order=order)
        surface_texture(surf, vol, atlas_shape=(16, 16))


def _render(key: str) -> None:
    from .flatview import FlatView
    from .spec import FlattenSpec

    coons, _ = _surfaces()
    vol, _ = _volume(key)
    view = FlatView(coons, vol, spec=FlattenSpec(pixel_size=1.0))
    view.render()
    view.render(preview=True)
    view.render(thickness=2.0, slab="max")


def _chunked(key: str) -> None:
    from .flatview import FlatView
    from .sampling import sample, surface_texture
    from .spec import FlattenSpec

    coons, _ = _surfaces()
    _, pyramid = _volume(key)
    verts = coons.mesh(9, 9)[0]
    for order in (0, 1):
        sample(pyramid[0], verts.astype(np.float32), order=order)
    surface_texture(coons, pyramid[0], atlas_shape=(16, 16))
    surface_texture(coons, pyramid, atlas_shape=(16, 16))
    FlatView(coons, pyramid, spec=FlattenSpec(pixel_size=1.0)).render()
    FlatView(coons, pyramid[0], spec=FlattenSpec(pixel_size=1.0)).render(preview=True)


def _flatten(methods=("parallel", "bennis", "ruled")) -> None:
    from .flatten import distortion
    from .flatview import FlatView
    from .measure import enclosed_area, polyline_length
    from .spec import FlattenSpec

    coons, ruled = _surfaces()
    base = _volume("float64")[0]
    cases = (
        ("parallel", coons),
        ("radial", coons),
        ("bennis", coons),
        ("ruled", ruled),
        ("parallel", ruled),
    )
    for method, surf in cases:
        if method not in methods:
            continue
        view = FlatView(surf, base, spec=FlattenSpec(method=method, pixel_size=1.0))
        r = view.render()
        view.render(preview=True, **({"phi": 20.0} if method == "parallel" else {}))
        distortion(r.flat)
        r.display_distortion  # noqa: B018 - flipped faces, per-pixel D
        lo, hi = r.flat.bounds()
        poly = lo + (hi - lo) * np.array([[0.3, 0.3], [0.7, 0.3], [0.7, 0.7], [0.3, 0.7]])
        uv_roi = view.roi_from_flat(r, poly)
        if method != "ruled":
            view.render(roi=[list(p) for p in uv_roi])
        r.flat.locate(poly)
        polyline_length(r.flat, poly[:2])
        enclosed_area(r.flat, poly)


def _vessel() -> None:
    from .geometry import MarkerCurve
    from .vessel import cross_section, straighten

    t = np.linspace(0.0, 3.0, 6)
    curve = MarkerCurve(np.stack([4 + 4 * t, 12 + 3 * np.sin(t), 6 + 4 * t], 1))
    vol, _ = _volume("float32")
    straighten(curve, vol, width=6.0, pixel_size=1.0)
    straighten(curve, vol, width=6.0, pixel_size=1.0, thickness=2.0, slab="max")
    cross_section(curve, vol, curve.length / 2, size=6.0, pixel_size=1.0)


def run_stage(stage: str) -> None:
    """Run one stage's workload in this process (compiling what is not cached yet)."""
    kind, _, key = stage.partition("-")
    if kind == "build":
        _build(key)
    elif kind == "render":
        _render(key)
    elif kind == "chunked":
        _chunked(key)
    elif stage == "flatten":
        _flatten()
    elif stage == "flatten-radial":
        _flatten(("radial",))
    elif stage == "vessel":
        _vessel()
    elif stage in _EXTRA:
        _EXTRA[stage]()
    else:
        raise ValueError(f"unknown warm-up stage {stage!r}")


# ---- the process -----------------------------------------------------------------------
def _requests() -> list[str]:
    try:
        text = _marker("request").read_text()
    except OSError:
        return []
    return [s for s in dict.fromkeys(text.split()) if s]


def main(argv=None) -> int:
    """Warm the cache: ``[--dtype D ...] [--force] [--background]``; 0 on success.

    The stages requested by the plugin run first (re-read between stages), then the
    default ones, the ``--dtype`` ones leading; a no-op when the cache is warm.
    ``--background`` lowers the process's CPU priority (the plugin starts it so).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    force = "--force" in argv
    if "--background" in argv and hasattr(os, "nice"):
        os.nice(10)  # the napari process comes first for the CPU (2 cores here)
    keys = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "--dtype"]
    if not force and is_warm() and not missing(_requests()):
        return 0
    todo = _default_stages(keys)
    done: set[str] = set()
    while True:
        pending = [s for s in _requests() + todo if s not in done]
        if not force:
            pending = [s for s in pending if not _done(s)]
        if not pending:
            break
        stage = pending[0]
        done.add(stage)
        try:
            _marker("current").write_text(stage)  # for the plugin's progress bar
        except OSError:
            pass
        try:
            run_stage(stage)
        except Exception as exc:
            print(f"warm-up stage {stage} failed: {exc!r}", file=sys.stderr, flush=True)
            continue
        _mark(stage)
    if all(_done(s) for s in todo):
        _mark(None)
    return 0


def start(keys=()) -> subprocess.Popen | None:
    """Start the warm-up process in the background once (None when the cache is warm).

    ``keys``: the :func:`volume_key` of the volumes on screen, warmed first. The child inherits the
    environment (``NUMBA_CACHE_DIR`` included) and compiles into the same cache this
    process loads from; its messages go to ``<marker>.log`` next to the cache.
    """
    global _proc
    with _lock:
        if _proc is not None and _proc.poll() is None:
            return _proc
        if is_warm() and not missing(_requests()):
            return None
        args = [a for k in keys for a in ("--dtype", str(k))]
        try:
            log = open(_marker("log"), "a")
        except OSError:
            log = subprocess.DEVNULL
        _proc = subprocess.Popen(
            [sys.executable, "-m", _module, "--background", *args],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
        )
        if log is not subprocess.DEVNULL:
            log.close()
        return _proc


def current() -> str | None:
    """The stage the warm-up process is compiling now (None when none runs)."""
    if not running():
        return None
    try:
        return _marker("current").read_text().strip() or None
    except OSError:
        return None


def running() -> bool:
    """True while a warm-up process started here is still compiling."""
    return _proc is not None and _proc.poll() is None


def need(stages) -> bool:
    """Ask for ``stages`` (see :func:`stages_for`); True when they are all cached already.

    Otherwise they go to the front of the running warm-up process's queue, or a process
    is started for them; :func:`wait` for them then.
    """
    todo = missing(stages)
    if not todo:
        return True
    try:
        with open(_marker("request"), "a") as f:
            f.write("\n".join(todo) + "\n")
    except OSError:
        pass
    start()
    return False


def wait(stages=None, timeout: float | None = None) -> bool:
    """Block until ``stages`` are cached (None: the whole warm-up) or the process ends;
    True unless ``timeout`` ran out.

    Call it off the UI thread: sleeping and waiting on a process release the GIL.
    """
    end = None if timeout is None else time.monotonic() + timeout
    while True:
        if stages is not None and not missing(stages):
            return True
        if not running():
            return True
        if end is not None and time.monotonic() >= end:
            return False
        time.sleep(0.05)


if __name__ == "__main__":  # pragma: no cover - the background process
    sys.exit(main())
