"""zarr arrays and OME-Zarr groups (``.zarr`` directories) opened lazily.

A plain zarr array (or a group holding exactly one) has no geometry; an OME-NGFF 0.4 / 0.5
``multiscales`` group gives the pyramid levels, the ``scale``, the ``translation`` and the
axis units of level 0 (``c`` axes before the spatial ones move last).

Hostile copies end in one ``ValueError`` instead of a hang or a huge allocation: chunk
files are ``stat``-ed before they are opened (a FIFO, socket or device in place of a chunk
is refused, never read), metadata files larger than :data:`MAX_METADATA_BYTES` and
pyramids of more than :data:`MAX_LEVELS` levels are refused, and an array of very many
storage chunks is read through coarser dask chunks (at most :data:`MAX_DASK_CHUNKS` per
level), so a 300-byte ``.zarray`` declaring a billion chunks costs no memory.
"""

from __future__ import annotations

import math
import os
import stat
import weakref
from pathlib import Path

import numpy as np

from ...units import short_unit
from .opened import OpenedVolume, spatial, without_geometry

__all__ = ["MissingChunks", "open_zarr"]

#: largest zarr.json / .zattrs / .zarray / .zgroup read
MAX_METADATA_BYTES = 16 * 2**20
#: most pyramid levels of an OME-Zarr image
MAX_LEVELS = 32
#: most dask chunks of one level (more storage chunks are read several per dask chunk)
MAX_DASK_CHUNKS = 65_536
_METADATA = ("zarr.json", ".zattrs", ".zarray", ".zgroup", ".zmetadata")


def open_zarr(path: Path) -> OpenedVolume:
    """Open the zarr array or OME-Zarr group at ``path`` (see the module docstring)."""
    import zarr

    _check_metadata_sizes(path)
    missing = MissingChunks()
    node = zarr.open(store=_safe_store(path, missing), mode="r")
    if isinstance(node, zarr.Array):
        return _with(without_geometry(_dask(node, path), path, "zarr"), missing)
    attrs = dict(node.attrs)
    ms = attrs.get("ome", {}).get("multiscales") or attrs.get("multiscales")
    if not ms:
        arrays = [k for k, _ in node.arrays()]
        if len(arrays) == 1:
            vol = without_geometry(_dask(node[arrays[0]], path), path, "zarr")
            return _with(vol, missing)
        raise ValueError(
            f"volume {str(path)!r}: a zarr group without OME multiscales metadata; give the "
            "path of the array inside it"
        )
    m = ms[0]
    axes = m.get("axes", [])
    names = [a["name"] if isinstance(a, dict) else a for a in axes]
    units = {a.get("unit") for a in axes if isinstance(a, dict) and a.get("type") == "space"}
    if len(m["datasets"]) > MAX_LEVELS:
        raise ValueError(
            f"volume {str(path)!r}: its OME multiscales metadata lists {len(m['datasets'])} "
            f"datasets (pyramid levels); more than {MAX_LEVELS} is not an image pyramid — fix "
            "its zarr.json/.zattrs or give the path of the array inside"
        )
    import dask.array as da

    levels = []
    for ds in m["datasets"]:
        arr = _dask(node[ds["path"]], path)
        _check_axes(path, names, ds, m.get("coordinateTransformations", []), arr.ndim)
        if "c" in names and names.index("c") < len(names) - 3 and arr.shape[names.index("c")] <= 4:
            arr = da.moveaxis(arr, names.index("c"), -1)
        levels.append(spatial(arr, str(path)))
    scale, shift = np.ones(3), np.zeros(3)
    for t in m["datasets"][0].get("coordinateTransformations", []) + m.get(
        "coordinateTransformations", []
    ):
        # in order: the dataset's, then the multiscale's (applied after it)
        if t.get("type") == "scale":
            s = np.asarray(t["scale"][-3:], float)
            scale, shift = scale * s, shift * s
        elif t.get("type") == "translation":
            shift = shift + np.asarray(t["translation"][-3:], float)
    unit = units.pop() if len(units) == 1 else None
    vol = OpenedVolume(
        levels,
        scale,
        shift,
        short_unit(unit),
        str(path),
        metadata={"format": "ome-zarr", "path": str(path), "ngff_version": _ngff(attrs, m)},
    )
    return _with(vol, missing)


class MissingChunks:
    """The chunk files a zarr volume was asked for and did not have (read as the fill
    value), collected while it is read: ``count`` and a few ``examples`` (store keys).

    zarr omits chunks equal to the fill value (zarr 3 and zarr 2.11+ by default), so a
    missing chunk alone is not an error: a sparse array is valid, an interrupted copy
    looks the same. The caller decides (the CLI exits non-zero unless told the array is
    sparse, ``--missing-chunks fill``; methods §11)."""

    def __init__(self, token: str | None = None):
        import threading
        import uuid

        self.keys: set = set()
        self._lock = threading.Lock()
        self.token = token or uuid.uuid4().hex
        _COLLECTORS[self.token] = self

    def __reduce__(self):
        # a copy (dask and zarr pickle the store) is the same collector in this process;
        # a dask.distributed worker gets its own: with --scheduler, absent chunks read
        # there are not counted
        return _collector, (self.token,)

    def add(self, key: str) -> None:
        with self._lock:
            self.keys.add(key)

    @property
    def count(self) -> int:
        """How many distinct chunk files were missing so far."""
        return len(self.keys)

    def examples(self, n: int = 3) -> list:
        """Up to ``n`` of the missing keys, sorted."""
        with self._lock:
            return sorted(self.keys)[:n]


_COLLECTORS: weakref.WeakValueDictionary = weakref.WeakValueDictionary()


def _collector(token: str) -> MissingChunks:
    return _COLLECTORS.get(token) or MissingChunks(token)


def _with(vol: OpenedVolume, missing: MissingChunks) -> OpenedVolume:
    vol.missing_chunks = missing
    return vol


def _check_axes(path: Path, names: list, ds: dict, shared: list, ndim: int) -> None:
    """Refuse a level whose array rank disagrees with the multiscales ``axes`` or with its
    ``scale`` / ``translation`` vectors (its own and the multiscale's ``shared`` ones): the
    axes would be mislabelled silently (a ``c`` axis moved, a scale on the wrong axis)."""
    where = f"volume {str(path)!r}: OME multiscales dataset {ds.get('path')!r}"
    if names and len(names) != ndim:
        raise ValueError(
            f"{where} is a {ndim}D array but the multiscales metadata lists {len(names)} axes "
            f"({', '.join(map(str, names))}); fix the axes in its zarr.json/.zattrs (one per "
            "array dimension) or give the path of the array inside"
        )
    for t in ds.get("coordinateTransformations", []) + list(shared):
        for key in ("scale", "translation"):
            vec = t.get(key) if t.get("type") == key else None
            if vec is not None and (not isinstance(vec, list) or len(vec) != ndim):
                n = len(vec) if isinstance(vec, list) else "no list of"
                raise ValueError(
                    f"{where} is a {ndim}D array but its {key} has {n} entries; fix the "
                    f"coordinateTransformations in its zarr.json/.zattrs (one per dimension)"
                )


def _ngff(attrs: dict, multiscale: dict):
    return attrs.get("ome", {}).get("version") or multiscale.get("version")


def _check_metadata_sizes(path: Path) -> None:
    """Refuse a metadata file too large to be metadata (before zarr parses it)."""
    for name in _METADATA:
        f = path / name
        try:
            size = os.stat(f).st_size
        except OSError:
            continue
        if size > MAX_METADATA_BYTES:
            raise ValueError(
                f"volume {str(path)!r}: {name} is {size / 2**20:.0f} MiB, more than the "
                f"{MAX_METADATA_BYTES >> 20} MiB zarr metadata can be; the file is damaged"
            )


def _dask(arr, path: Path):
    """``dask.array.from_zarr`` with at most :data:`MAX_DASK_CHUNKS` chunks (storage chunks
    merged along the axes with the most of them)."""
    import dask.array as da

    shape = tuple(int(n) for n in arr.shape)
    chunks = [max(1, int(c)) for c in arr.chunks]
    counts = [math.ceil(s / c) if s else 1 for s, c in zip(shape, chunks, strict=True)]
    while math.prod(counts) > MAX_DASK_CHUNKS:
        axis = int(np.argmax(counts))
        factor = min(counts[axis], max(2, math.ceil(math.prod(counts) / MAX_DASK_CHUNKS)))
        chunks[axis] *= factor
        counts[axis] = math.ceil(shape[axis] / chunks[axis])
    return da.from_zarr(arr, chunks=tuple(chunks))


def _safe_store(path: Path, missing: MissingChunks | None = None):
    """A read-only zarr LocalStore that ``stat``s every file before opening it: a FIFO,
    socket or device where a chunk or metadata file should be is refused (opening it
    would block), naming the file; a chunk file that does not exist is added to
    ``missing``."""
    from zarr.storage import LocalStore

    class _RegularFilesOnly(LocalStore):
        async def get(self, key, prototype=None, byte_range=None):
            f = os.path.join(str(self.root), key)
            try:
                mode = os.stat(f).st_mode
            except OSError:
                mode = None
            if mode is not None and not stat.S_ISREG(mode) and not stat.S_ISDIR(mode):
                raise ValueError(
                    f"volume {str(path)!r}: {key} is not a regular file (a FIFO, socket or "
                    "device); the copy is damaged — restore the file"
                )
            if mode is None and missing is not None and key.rsplit("/", 1)[-1] not in _METADATA:
                missing.add(key)
            return await super().get(key, prototype, byte_range)

    return _RegularFilesOnly(str(path), read_only=True)
