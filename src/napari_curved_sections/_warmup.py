"""Compile the numba kernels into numba's on-disk cache, in one background process.

A kernel's first call compiles it and the compiler holds the GIL, so even a worker thread
would freeze napari. This module runs a small workload through every kernel, one
**stage** at a time, in a separate process (``python -m napari_curved_sections._warmup``,
or the plugin's :mod:`napari_curved_sections.plugin.warmup`, which adds napari's own
Shapes kernels); a job that needs a stage asks for it (:func:`need`: it jumps the queue)
and waits for it in its worker thread (:func:`wait`), then loads the cached code.

Stages: ``build-<key>`` (geometry and the in-memory sampling of a volume kind, see
:func:`volume_key`), ``flatten`` (what the first parallel-planes flat view needs: its
render, drag frames, overlays), ``render-<key>`` (flat-view texture), ``flatten-tools``
(ROI, measurements, the Bennis and ruled-unroll methods), ``chunked`` (dask/zarr reads,
one dtype-generic path), ``flatten-radial``, ``vessel``, ``sheets`` (height fields,
triangle meshes, session files), and those other packages :func:`register`.

Markers: a private directory (0700, owner checked) inside the directory where numba
caches this package's kernels, so it goes wherever numba's cache goes (``NUMBA_CACHE_DIR``,
the package's ``__pycache__``, or numba's per-user cache), never a shared temp dir. Files
are created with ``O_NOFOLLOW | O_EXCL`` and keyed by the kernel sources and the
numba/Python versions; the request file is read at most :data:`REQUEST_MAX` bytes and
only known stage names are taken from it. A lock (``flock``) lets one process compile at
a time: a second napari's warm-up waits for the first, then finds its stages done.
No napari import.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib
import os
import platform
import re
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from . import _numba_cache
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

#: Volume kinds warmed by default (:func:`volume_key`): float32 and the samples' (the CT
#: phantom's int16, the colour phantom's RGB), after the ones on screen; others (uint8,
#: uint16, float64, 2 or 4 channels) when a volume on screen or a job asks for them.
DTYPES = ("float32", "int16", "uint8x3")
#: Bytes of the request file read (it names a few stages; anything longer is ignored).
REQUEST_MAX = 4096
_NAME = re.compile(r"[a-z][a-z0-9-]{0,39}\Z")
_OPEN = os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NONBLOCK", 0)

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
@functools.cache
def _dir() -> Path | None:
    """The private marker directory beside numba's cache of our kernels (None: none)."""
    from .sampling import _kernels

    cache = getattr(getattr(_kernels._rasterize, "_cache", None), "_cache_path", None)
    if not cache:  # caching disabled (no writable place): nothing to coordinate
        return None
    path = Path(cache) / "napari-curved-sections-warmup"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return path if _numba_cache.private_dir(path) else None


@functools.cache
def _key() -> str:
    import numba

    h = hashlib.sha1(f"{numba.__version__} {platform.python_version()}".encode())
    for name in KERNEL_MODULES:
        h.update(_PKG.joinpath(*name.split(".")).with_suffix(".py").read_bytes())
    return h.hexdigest()[:16]


def _path(name: str) -> Path | None:
    d = _dir()
    return None if d is None else d / f"{_key()}.{name}"


def _create(name: str, data: bytes = b"") -> None:
    """Create marker ``name`` (never through a symlink, never over a file), 0600."""
    path = _path(name)
    if path is None:
        return
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _OPEN, 0o600)
    except OSError:
        return  # already marked (or unwritable: only the shortcut for next time is lost)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def _read(name: str) -> str:
    """The first :data:`REQUEST_MAX` bytes of our regular file ``name`` ('' if none)."""
    path = _path(name)
    if path is None:
        return ""
    try:
        fd = os.open(path, os.O_RDONLY | _OPEN)
    except OSError:
        return ""
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or not _numba_cache.owned(st):
            return ""
        return os.read(fd, REQUEST_MAX).decode("ascii", "replace")
    except OSError:
        return ""
    finally:
        os.close(fd)


def _done(stage: str) -> bool:
    path = _path(stage)
    try:
        return path is not None and stat.S_ISREG(os.lstat(path).st_mode)  # no symlink
    except OSError:
        return False


def is_warm() -> bool:
    """True when every default stage was warmed for the current kernel sources."""
    return not missing(_default_stages())


def missing(stages) -> list[str]:
    """The ``stages`` not yet in the cache (all of them when there are no markers)."""
    return [s for s in stages if not _done(s)]


@contextlib.contextmanager
def _exclusive():
    """Hold the warm-up lock (blocks while another process compiles)."""
    path = _path("lock")
    try:
        import fcntl

        fd = os.open(path, os.O_RDWR | os.O_CREAT | _OPEN, 0o600)
    except (ImportError, OSError, TypeError):
        yield  # no flock (Windows) or no marker dir: compile without coordination
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


# ---- stages ----------------------------------------------------------------------------
def volume_key(dtype=None, channels: int | None = None) -> str:
    """The name of a volume kind in stage names: ``"float32"``, ``"uint8x3"`` (RGB) …, or
    ``"chunked"`` for a dtype the in-memory kernels do not read in place (it is read
    through the dtype-generic chunked path, see ``sampling.chunks.IN_PLACE_DTYPES``)."""
    from .sampling.chunks import IN_PLACE_DTYPES

    d = np.dtype(dtype if dtype is not None else np.float32)
    if d not in IN_PLACE_DTYPES:
        return "chunked"
    return d.name if not channels else f"{d.name}x{int(channels)}"


def stages_for(
    job: str, key: str = "float32", *, chunked: bool = False, method: str = "parallel"
) -> list[str]:
    """The stages a plugin ``job`` needs: ``"build"`` (a surface rebuild), ``"flatten"``
    (a flat view render or drag frame, by ``method``; ``"roi"``: a parallel-planes render
    of a region, or a measurement), ``"vessel"`` or ``"sheet"`` (a
    height-field or mesh surface: building, flattening and texturing it), for a volume of
    :func:`volume_key` ``key``, read by chunks (dask, zarr, pyramids) if ``chunked``."""
    if key == "chunked":
        key, chunked = "float32", True
    extra = ["chunked"] if chunked else []
    if job == "build":
        return [f"build-{key}", *extra]
    if job == "flatten":
        extra += {"radial": ["flatten-radial"], "parallel": []}.get(method, ["flatten-tools"])
        # "roi" and the Bennis and ruled methods: flatten-tools
        return [f"build-{key}", "flatten", f"render-{key}", *extra]
    if job == "vessel":
        return [f"build-{key}", "vessel", *extra]
    if job == "sheet":
        return [f"build-{key}", "flatten", "sheets", *extra]
    raise ValueError(f"job must be 'build', 'flatten', 'vessel' or 'sheet', got {job!r}")


def _default_stages(first=()) -> list[str]:
    keys = list(dict.fromkeys([*(k for k in first if k != "chunked"), *DTYPES]))
    # every Build's stage first: each after the first is its dtype's sampling only (under
    # a second of CPU), and a job's request waits for the stage compiling when it comes
    # (the flatten stage is the longest), so a Build of any of these waits for none
    out = [f"build-{k}" for k in keys]
    out += ["flatten", f"render-{keys[0]}", *_EXTRA, "flatten-tools"]
    out += [f"render-{k}" for k in keys[1:]]
    return [*out, "chunked", "flatten-radial", "vessel", "sheets"]


_FIXED = ("flatten", "flatten-tools", "flatten-radial", "vessel", "sheets", "chunked")


def _known(stage: str) -> bool:
    kind, _, key = stage.partition("-")
    if stage in _EXTRA or stage in _FIXED:
        return True
    dtype, _, channels = key.partition("x")
    try:
        ok = np.issubdtype(np.dtype(dtype), np.number) or dtype == "bool"
    except TypeError:
        return False
    return kind in ("build", "render") and ok and (channels in ("", "2", "3", "4"))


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
    dtype, _, channels = key.partition("x")
    shape = (24, 24, 24, int(channels)) if channels else (24, 24, 24)
    return (np.random.default_rng(0).random(shape) * 100).astype(dtype)


def _build(key: str) -> None:
    from .sampling import sample, surface_texture

    coons, ruled = _surfaces()
    coons.mesh(150, 150)  # >= 20k points: the parallel Coons kernel (geometry._kernels)
    vol = _volume(key)
    for surf in (coons, ruled):
        verts, _faces, _uv = surf.mesh(9, 9)
        for order in (0, 1):
            sample(vol, verts.astype(np.float32), order=order)
        surface_texture(surf, vol, atlas_shape=(16, 16))


def _render(key: str) -> None:
    from .flatview import FlatView
    from .spec import FlattenSpec

    coons, _ = _surfaces()
    view = FlatView(coons, _volume(key), spec=FlattenSpec(pixel_size=1.0))
    view.render()
    view.render(preview=True)
    view.render(thickness=2.0, slab="max")


def _chunked() -> None:
    import dask.array as da

    from .flatview import FlatView
    from .sampling import sample, surface_texture
    from .spec import FlattenSpec

    coons, _ = _surfaces()
    verts = coons.mesh(9, 9)[0].astype(np.float32)
    lazy = da.from_array(_volume("float32"), chunks=12)  # chunks are packed as float64
    pyramid = [lazy, lazy[::2, ::2, ::2]]
    for order in (0, 1):
        sample(lazy, verts, order=order)
    surface_texture(coons, pyramid, atlas_shape=(16, 16))
    view = FlatView(coons, pyramid, spec=FlattenSpec(pixel_size=1.0))
    view.render()
    view.render(thickness=2.0, slab="max")


def _flatten() -> None:
    """The first parallel-planes flat view of a ruled or Coons surface: its render
    (distortion, folds), the drag frames (a turned plane, the GPU frame's atlas look-up)
    and the overlays' point location. Nothing else, so a first Flatten waits for no more."""
    from .flatview import FlatView
    from .spec import FlattenSpec

    coons, ruled = _surfaces()
    base = _volume("float32")  # the kernels of the default Build's dtype: nothing new
    for surf in (ruled, coons):
        view = FlatView(surf, base, spec=FlattenSpec(method="parallel", pixel_size=1.0))
        r = view.render()
        r.display_distortion  # noqa: B018 - flipped faces, per-pixel D
        view.render(preview=True, phi=20.0)
        lo, hi = r.flat.bounds()
        r.flat.locate(lo + (hi - lo) * np.array([[0.3, 0.3], [0.7, 0.6]]))


def _flatten_tools(methods=("parallel", "bennis", "ruled")) -> None:
    """ROI re-flattening, measurements and the other flattening methods."""
    from .flatten import distortion
    from .flatview import FlatView
    from .measure import enclosed_area, polyline_length
    from .spec import FlattenSpec

    coons, ruled = _surfaces()
    base = _volume("float32")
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
    vol = _volume("float32")
    straighten(curve, vol, width=6.0, pixel_size=1.0)
    straighten(curve, vol, width=6.0, pixel_size=1.0, thickness=2.0, slab="max")
    cross_section(curve, vol, curve.length / 2, size=6.0, pixel_size=1.0)
    # Show cross-sections with labels: the lumen profile and contour read a bool indicator
    # through the chunked path (compiled in napari's process, holding its GIL, otherwise)
    import warnings

    from .vessel import lumen_profile

    labels = np.ones(vol.shape, np.uint8)
    cross_section(curve, labels == 1, curve.length / 2, size=6.0, pixel_size=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # every section is clipped here
        lumen_profile(curve, labels, 1, step=2.0, size=6.0)


def _grid_mesh(n: int = 9):
    """A wavy square sheet as a triangle mesh (a disk): ``(vertices, faces)``."""
    y, x = np.meshgrid(np.linspace(4.0, 20.0, n), np.linspace(4.0, 20.0, n), indexing="ij")
    verts = np.stack([12 + 2 * np.sin(x / 4) + y / 8, y, x], -1).reshape(-1, 3)
    i = np.arange(n * n).reshape(n, n)[:-1, :-1].ravel()
    lower, upper = np.stack([i, i + 1, i + n], 1), np.stack([i + 1, i + n + 1, i + n], 1)
    faces = np.concatenate([lower, upper])
    return verts, faces


def _sheets() -> None:
    from .flatten import distortion, flatten
    from .flatview import FlatView
    from .geometry import MeshSurface, height_field_from_image, height_field_from_labels
    from .io import _kernels as io_kernels
    from .sampling import extract_texture
    from .spec import FlattenSpec

    vol = _volume("float32")
    z = np.arange(24.0)[:, None, None]
    x = np.arange(24.0)[None, None, :]
    labels = np.broadcast_to((z >= 8 + x // 6).astype(np.uint8), vol.shape)
    bright = (vol + 1000 * np.exp(-0.5 * (z - 8 - x / 6) ** 2)).astype(np.float32)
    sheets = [height_field_from_labels(labels, 1), height_field_from_image(bright)]
    height_field_from_image(bright, method="mincost")  # its push-relabel kernel
    for surf in sheets:
        view = FlatView(surf, vol, spec=FlattenSpec(pixel_size=1.0))
        view.render()
        view.render(preview=True)
    mesh = MeshSurface(*_grid_mesh())
    for method in ("parallel", "radial"):
        flat = flatten(mesh, FlattenSpec(method=method))
        extract_texture(flat, vol, pixel_size=1.0)
        distortion(flat)
        flat.to_world(flat.xy[:2])
    io_kernels.json_depth(np.frombuffer(b'{"a": [[1], [2]]}', np.uint8))  # session files


def run_stage(stage: str) -> None:
    """Run one stage's workload in this process (compiling what is not cached yet)."""
    kind, _, key = stage.partition("-")
    if stage in _EXTRA:
        _EXTRA[stage]()
    elif stage == "flatten":
        _flatten()
    elif stage == "flatten-tools":
        _flatten_tools()
    elif stage == "flatten-radial":
        _flatten_tools(("radial",))
    elif stage == "vessel":
        _vessel()
    elif stage == "sheets":
        _sheets()
    elif stage == "chunked":
        _chunked()
    elif kind == "build" and _known(stage):
        _build(key)
    elif kind == "render" and _known(stage):
        _render(key)
    else:
        raise ValueError(f"unknown warm-up stage {stage!r}")


# ---- the process -----------------------------------------------------------------------
def _requests() -> list[str]:
    names = (s for s in _read("request").split() if _NAME.match(s) and _known(s))
    return list(dict.fromkeys(names))


def main(argv=None) -> int:
    """Warm the cache: ``[--dtype KEY ...] [--force] [--background]``; 0 on success.

    Prints one progress line per stage (``warm-up 3/12 25% flatten``). The stages
    requested by the plugin run first (re-read between stages), then the default ones,
    the ``--dtype`` ones leading; a no-op when the cache is warm. ``--background`` lowers
    the process's CPU priority (the plugin starts it so).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    force = "--force" in argv
    if "--background" in argv and hasattr(os, "nice"):
        # napari comes first for the CPU: niceness 10, not 10 more than napari's (under a
        # `nice` napari that was 19, ~12 % of a core on a busy machine)
        os.nice(max(0, 10 - os.nice(0)))
    keys = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "--dtype"]
    todo = _default_stages([k for k in keys if _known(f"build-{k}")])
    with _exclusive():  # a second process waits here, then finds its stages done
        done: set[str] = set()
        while True:
            pending = [s for s in dict.fromkeys(_requests() + todo) if s not in done]
            if not force:
                pending = [s for s in pending if not _done(s)]
            if not pending:
                break
            stage = pending[0]
            done.add(stage)
            total = len(done) + len(pending) - 1
            pct = 100 * (len(done) - 1) // total
            print(f"warm-up {len(done)}/{total} {pct}% {stage}", flush=True)
            _write_current(f"{pct} {stage}")
            try:
                run_stage(stage)
            except Exception as exc:
                print(f"warm-up stage {stage} failed: {exc!r}", file=sys.stderr, flush=True)
                continue
            _create(stage)
    if done:
        print("warm-up 100% done", flush=True)
    return 0


def _write_current(text: str) -> None:
    """Record the stage compiling now, ``"<percent> <stage>"`` (atomically: a fresh file
    renamed over the old one)."""
    path = _path("current")
    if path is None:
        return
    tmp = path.with_name(f"{path.name}.{os.getpid()}")
    with contextlib.suppress(OSError):
        tmp.unlink()
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _OPEN, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError:
        pass


def start(keys=()) -> subprocess.Popen | None:
    """Start the warm-up process in the background once (None when the cache is warm,
    or when there is no marker directory to coordinate through).

    ``keys``: the :func:`volume_key` of the volumes on screen, warmed first. The child
    inherits the environment and compiles into the cache this process loads from; its
    output goes to the ``log`` file in the marker directory.
    """
    global _proc
    with _lock:
        if _proc is not None and _proc.poll() is None:
            return _proc
        if _dir() is None or (is_warm() and not missing(_requests())):
            return None
        args = [a for k in keys for a in ("--dtype", str(k))]
        log = subprocess.DEVNULL
        with contextlib.suppress(OSError):
            fd = os.open(_path("log"), os.O_WRONLY | os.O_CREAT | os.O_APPEND | _OPEN, 0o600)
            log = os.fdopen(fd, "ab")
            if os.fstat(fd).st_size > 1 << 20:
                log.truncate(0)
        _proc = subprocess.Popen(
            [sys.executable, "-m", _module, "--background", *args],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
        )
        if log is not subprocess.DEVNULL:
            log.close()
        return _proc


def current() -> tuple[int, str] | None:
    """``(percent done, stage)`` of the warm-up process now (None when none runs)."""
    if not running():
        return None
    pct, _, stage = _read("current").strip().partition(" ")
    if not (pct.isdigit() and _NAME.match(stage)):
        return None
    return min(int(pct), 100), stage


def running() -> bool:
    """True while a warm-up process started here is still running."""
    return _proc is not None and _proc.poll() is None


def need(stages) -> bool:
    """Ask for ``stages`` (see :func:`stages_for`); True when they are all cached already
    (or when there is nothing to wait for: no marker directory).

    Otherwise they go to the front of the warm-up's queue and a process is started for
    them (once); :func:`wait` for them then, off the UI thread.
    """
    todo = missing(stages)
    if not todo or _dir() is None:
        return True
    path = _path("request")
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND | _OPEN, 0o600)
        with os.fdopen(fd, "w") as f:
            if os.fstat(fd).st_size > REQUEST_MAX // 2:
                f.truncate(0)  # old requests are served or stale: start over
            f.write("\n".join(todo) + "\n")
    except OSError:
        pass
    return start() is None and not missing(stages)


def wait(stages=None, timeout: float | None = None) -> bool:
    """Block until ``stages`` are cached (None: the whole warm-up) or the process ends;
    True unless ``timeout`` ran out. Call it off the UI thread (it sleeps)."""
    end = None if timeout is None else time.monotonic() + timeout
    while True:
        if stages is not None and not missing(stages):
            return True
        proc = _proc
        if proc is None or proc.poll() is not None:
            return True
        if end is not None and time.monotonic() >= end:
            return False
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(0.1)


if __name__ == "__main__":  # pragma: no cover - the background process
    sys.exit(main())
