"""Chunk-wise gathering: read only the chunks the samples touch, each once, within a budget.

The thesis's "extents" are the volume's chunks (dask chunks; zarr chunks, read by aligned
slicing; an in-memory numpy array is the one-chunk case). For a set of
samples (world points, optionally several layers along per-point directions):

1. one parallel pass computes the inside mask and marks every chunk holding a voxel with a
   non-zero interpolation weight (order 1: ``floor(v)`` and, where the fraction is > 0,
   ``floor(v) + 1`` on each axis — the +1 halo; order 0: the nearest voxel);
2. the touched chunks, in z-major order, are packed greedily into batches whose bytes fit
   ``memory_budget``;
3. each batch is read at once — a dask array's blocks in one call of the active scheduler
   (the threaded default, or a ``dask.distributed`` client), a zarr array's chunks by
   aligned slices in a small thread pool — packed into one flat buffer
   (each chunk freed as soon as it is copied, so a batch is at most half the budget), and
   a parallel kernel adds the batch's contribution to every sample. A trilinear sample
   that straddles a chunk border is completed by the batches holding its other
   neighbours, so no chunk is ever read twice and no halo is copied.

Volumes are 3D ``(z, y, x)`` or 4D ``(z, y, x, c)`` with ``c <= MAX_CHANNELS`` (RGB, RGBA,
small multichannel): a 4D array is always read as channels last, never as a 4th spatial
axis; anything else is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _kernels
from .transforms import WorldToVoxel

#: Largest trailing axis read as channels in a 4D volume.
MAX_CHANNELS = 4
#: Bytes of chunks held at once when ``memory_budget`` is None.
DEFAULT_CHUNK_BUDGET = 1 << 30
#: Threads reading chunks of a sliceable store (zarr) at once.
READ_THREADS = 4
#: Largest chunk grid handled (one byte per chunk is kept to mark touched chunks).
MAX_CHUNK_COUNT = 1 << 26


@dataclass
class ReadStats:
    """What a gather read: chunk count, bytes and batches (for notes and benchmarks).

    ``nonfinite`` counts samples that fell inside the volume but interpolated a NaN or
    infinite voxel: they are treated as outside (mask False, ``fill_value``).
    ``in_memory`` is True when the volume was a numpy array (nothing was read).
    """

    chunks: int = 0
    bytes: int = 0
    batches: int = 0
    chunk_ids: list = field(default_factory=list)
    nonfinite: int = 0
    in_memory: bool = False

    def add(self, ids, nbytes: int) -> None:
        self.chunks += len(ids)
        self.bytes += int(nbytes)
        self.batches += 1
        self.chunk_ids.extend(int(i) for i in ids)


@dataclass
class Volume:
    """A validated 3D(+channels) volume: in memory, a dask array, or a sliceable store.

    Attributes
    ----------
    array : ndarray, dask.array.Array, or zarr-like array
        numpy arrays are 4D ``(Z, Y, X, C)`` views (C = 1 for a scalar volume) of one
        of :data:`IN_PLACE_DTYPES` (other numpy volumes are wrapped as dask arrays and
        converted chunk by chunk). dask arrays are kept 3D or 4D (a single
        chunk along C), so a block key maps to a chunk without an extra graph layer. A zarr
        (or other chunked, sliceable) array is kept as given, 3D or 4D, and read chunk by
        chunk by slicing.
    channels : int or None
        Number of channels, or None for a scalar volume.
    kind : {"numpy", "dask", "sliced"}
    """

    array: object
    channels: int | None
    kind: str = "numpy"

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(n) for n in self.array.shape[:3])

    @property
    def dtype(self) -> np.dtype:
        return np.dtype(self.array.dtype)

    @property
    def kernel_dtype(self) -> np.dtype:
        """The dtype nearest samples are returned in: :func:`kernel_dtype`."""
        return kernel_dtype(self.dtype)

    @property
    def n_channels(self) -> int:
        return 1 if self.channels is None else int(self.channels)

    @property
    def in_memory(self) -> bool:
        return self.kind == "numpy"

    @property
    def chunks(self) -> tuple[tuple[int, ...], ...]:
        if self.kind == "numpy":
            return tuple((n,) for n in self.shape)
        if self.kind == "dask":
            return tuple(tuple(int(c) for c in ax) for ax in self.array.chunks[:3])
        import dask.array as da

        return da.core.normalize_chunks(tuple(self.array.chunks[:3]), self.shape)


#: dtypes the in-memory kernels read in place (each one compiled specialization of each
#: kernel); a numpy volume of any other dtype is read like a chunked one, its chunks
#: converted as they are packed (:data:`PACKED_DTYPE`), so it compiles nothing new.
IN_PLACE_DTYPES = frozenset(map(np.dtype, ("float32", "float64", "uint8", "int16", "uint16")))


#: The dtype chunks are packed (converted) in for the kernels, whatever the volume's: one
#: compiled specialization of the chunked kernels for every dtype (exact up to 2**53:
#: 64-bit integers beyond that round).
PACKED_DTYPE = np.dtype(np.float64)


def kernel_dtype(dtype) -> np.dtype:
    """The native-byte-order dtype the kernels read (float16 widened to float32).

    Big-endian volumes (common in NIfTI) and float16 ones are sampled like their native
    (float32) copies: values are converted chunk by chunk as they are packed.
    """
    dt = np.dtype(dtype)
    if dt == np.float16:
        return np.dtype(np.float32)
    return dt.newbyteorder("=") if not dt.isnative else dt


def as_volume(volume, name: str = "volume") -> Volume:
    """Wrap a numpy, dask or zarr array (or any chunked array-like) as a :class:`Volume`.

    Raises
    ------
    ValueError
        For anything but 3D ``(z, y, x)`` or 4D ``(z, y, x, c)`` with ``c <= 4``, for
        non-numeric dtypes and for dask arrays of unknown chunk sizes.
    """
    if isinstance(volume, Volume):
        return volume
    import dask.array as da

    if isinstance(volume, da.Array):
        arr, kind = volume, "dask"
    elif isinstance(volume, np.ndarray):
        arr, kind = volume, "numpy"
    elif isinstance(volume, (list, tuple)):
        raise ValueError(
            f"{name} is a list: pyramids (multiscale lists) are accepted by extract_texture and "
            "surface_texture; for sample pass one level, e.g. volume[0]"
        )
    elif (
        hasattr(volume, "chunks")
        and hasattr(volume, "shape")
        and hasattr(volume, "dtype")
        and _int_chunks(volume.chunks)
        and len(volume.chunks) == len(volume.shape)
    ):
        arr, kind = volume, "sliced"  # zarr (v2 or v3), h5py datasets, ...
    else:
        try:
            arr, kind = np.asarray(volume), "numpy"
        except Exception as exc:  # pragma: no cover - exotic array-likes
            raise ValueError(f"{name} must be a numpy, dask or zarr array: {exc}") from None
    dt = np.dtype(arr.dtype)
    if not (np.issubdtype(dt, np.number) or dt == np.bool_) or np.issubdtype(
        dt, np.complexfloating
    ):
        raise ValueError(f"{name} must have a real numeric or bool dtype, got {dt}")
    ndim = len(arr.shape)
    if ndim == 3:
        channels = None
    elif ndim == 4:
        channels = int(arr.shape[3])
        if not 1 <= channels <= MAX_CHANNELS:
            raise ValueError(
                f"{name} is 4D with a last axis of {channels}: a 4D volume must be "
                f"(z, y, x, c) with at most {MAX_CHANNELS} channels last (RGB/RGBA/"
                "multichannel); for a time series or a 4th spatial axis pass a 3D view such "
                "as volume[t], for more channels sample each channel separately"
            )
    else:
        raise ValueError(
            f"{name} must be 3D (z, y, x) or 4D (z, y, x, c) with channels last; got a "
            f"{ndim}D array of shape {tuple(arr.shape)}"
        )
    if min(arr.shape[:3]) < 1:
        raise ValueError(f"{name} is empty (shape {tuple(arr.shape)})")
    if kind == "sliced":
        return Volume(arr, channels, kind)
    if kind == "numpy" and (kernel_dtype(dt) != dt or dt not in IN_PLACE_DTYPES):
        # read (and convert) chunk by chunk instead of copying the whole volume
        arr, kind = da.from_array(arr, chunks=(128, 128, 128, -1)[:ndim]), "dask"
    if kind == "dask":
        if any(np.isnan(c) for ax in arr.chunks for c in ax):
            raise ValueError(
                f"{name} is a dask array with unknown chunk sizes; call "
                "volume.compute_chunk_sizes() first"
            )
        if ndim == 4 and arr.numblocks[3] != 1:
            arr = arr.rechunk({3: -1})
        return Volume(arr, channels, kind)
    if ndim == 3:
        arr = arr[..., None]
    return Volume(arr, channels, kind)


def _int_chunks(chunks) -> bool:
    try:
        return all(isinstance(int(c), int) for c in chunks)
    except (TypeError, ValueError):
        return False


def fill_scalar(fill_value, dtype: np.dtype):
    """``fill_value`` as a ``dtype`` scalar; raise if it does not fit (order 0 output)."""
    try:
        f = np.asarray(fill_value)
        if f.ndim != 0:
            raise TypeError
        cast = f.astype(dtype)
    except (TypeError, ValueError):
        raise ValueError(f"fill_value must be a scalar number, got {fill_value!r}") from None
    ok = (np.isnan(f) and np.isnan(cast)) if f.dtype.kind == "f" and np.isnan(f) else cast == f
    if not ok:
        raise ValueError(
            f"fill_value={fill_value!r} is not representable in the volume dtype {dtype} "
            "(order=0 keeps the dtype); pass a fill_value in range or use order=1"
        )
    return cast[()]


def output_dtype(volume: Volume, order: int) -> np.dtype:
    """float64 for trilinear samples, the volume's kernel dtype for nearest.

    The kernel dtype is the volume dtype in native byte order, float16 read as float32
    (:func:`kernel_dtype`).
    """
    return np.dtype(np.float64) if order == 1 else volume.kernel_dtype


def gather(
    volume: Volume,
    base: np.ndarray,
    dirs: np.ndarray,
    offs: np.ndarray,
    w2v: WorldToVoxel,
    order: int,
    fill_value,
    memory_budget: int | None,
    stats: ReadStats | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Sample ``volume`` at ``base[p] + offs[l] * dirs[p]`` (world) for all ``l``, ``p``.

    Parameters
    ----------
    volume : Volume
    base : ndarray, shape (N, 3), float64, C-contiguous
        World points; non-finite rows are outside (mask False).
    dirs : ndarray, shape (N, 3) or (1, 3), float64
        World directions (any length) the layer offsets move along.
    offs : ndarray, shape (L,), float64
        Layer offsets, world units along ``dirs``.
    w2v : WorldToVoxel
    order : {0, 1}
    fill_value : scalar
    memory_budget : int or None
        Bytes of chunks held at once (None: ``DEFAULT_CHUNK_BUDGET``).
    stats : ReadStats, optional
        Filled with what was read.

    Returns
    -------
    values : ndarray, shape (L, N, C)
        float64 (order 1) or the volume dtype (order 0); ``fill_value`` where not inside.
    mask : ndarray of bool, shape (L, N)
    """
    xf, has_aff = w2v.packed
    n_l, n = len(offs), len(base)
    dtype = output_dtype(volume, order)
    fill = fill_scalar(fill_value, dtype) if order == 0 else float(fill_value)
    # the kernels always write float64 (one specialization for both orders); nearest
    # samples are cast back to the volume dtype (exact: every value came from it)
    out = np.empty((n_l, n, volume.n_channels), np.float64)
    mask = np.empty((n_l, n), np.bool_)
    if volume.in_memory and volume.n_channels == 1 and n_l == 1 and offs[0] == 0:
        _kernels.gather_scalar(
            volume.array[..., 0], base, xf, has_aff, order, float(fill), out[0, :, 0], mask[0]
        )
    elif volume.in_memory:
        _kernels.gather_single(
            volume.array, base, dirs, offs, xf, has_aff, order, float(fill), out, mask
        )
    else:
        _gather_chunked(
            volume,
            base,
            dirs,
            offs,
            xf,
            has_aff,
            order,
            float(fill),
            memory_budget,
            stats,
            out,
            mask,
        )
    if volume.kernel_dtype.kind == "f":  # integer voxels are never NaN
        _mask_nonfinite(out, mask, float(fill), stats)
    return (out if out.dtype == dtype else out.astype(dtype)), mask


def _mask_nonfinite(out, mask, fill, stats) -> None:
    """Treat samples that interpolated a NaN/inf voxel as outside (mask False, ``fill``).

    NaN must never reach an image silently: such samples are counted in
    ``stats.nonfinite``.
    """
    if out.dtype.kind != "f" or not out.size:
        return
    # one sum per sample row is cheaper than a full mask when (as usual) all is finite
    bad = ~np.isfinite(out.sum(axis=-1))
    if not bad.any():
        return
    bad &= mask
    mask[bad] = False
    out[bad] = fill
    if stats is not None:
        stats.nonfinite += int(bad.sum())


def _gather_chunked(
    volume, base, dirs, offs, xf, has_aff, order, fill, memory_budget, stats, out, mask
) -> None:
    """The chunked path of :func:`gather`: mark touched chunks, read them in batches."""
    shape = np.asarray(volume.shape, np.int64)
    chunks = volume.chunks
    grid = tuple(len(ax) for ax in chunks)
    n_chunks = int(np.prod(grid, dtype=np.int64))
    if n_chunks > MAX_CHUNK_COUNT:
        raise ValueError(
            f"volume has {n_chunks} chunks, more than the {MAX_CHUNK_COUNT} supported; "
            "rechunk it with larger chunks"
        )
    starts = [np.concatenate([[0], np.cumsum(ax)[:-1]]).astype(np.int64) for ax in chunks]
    sizes = [np.asarray(ax, np.int64) for ax in chunks]
    lookup = [np.repeat(np.arange(len(ax), dtype=np.int64), ax) for ax in chunks]
    gy, gx = grid[1], grid[2]
    marks = np.zeros(n_chunks, np.uint8)
    _kernels.scan_chunks(base, dirs, offs, xf, has_aff, order, shape, *lookup, gy, gx, marks, mask)
    ids = np.flatnonzero(marks).astype(np.int64)
    del marks
    out[...] = 0 if order == 1 else fill
    kz, ky, kx = np.unravel_index(ids, grid)
    expect = np.stack([sizes[0][kz], sizes[1][ky], sizes[2][kx]], axis=1)
    per_chunk = expect.prod(axis=1) * volume.n_channels * volume.dtype.itemsize
    # a chunk is held as read and as packed: the larger of the two counts
    held = per_chunk // volume.dtype.itemsize * max(volume.dtype.itemsize, PACKED_DTYPE.itemsize)
    budget = DEFAULT_CHUNK_BUDGET if memory_budget is None else int(memory_budget)
    for lo, hi in plan_batches(held, budget):
        batch = ids[lo:hi]
        arrays = read_chunks(volume, kz[lo:hi], ky[lo:hi], kx[lo:hi], starts, sizes)
        if stats is not None:
            stats.add(batch, per_chunk[lo:hi].sum())
        check_blocks(volume, arrays, expect[lo:hi], (kz[lo:hi], ky[lo:hi], kx[lo:hi]))
        _gather_batch(
            arrays,
            batch,
            base,
            dirs,
            offs,
            xf,
            has_aff,
            order,
            shape,
            lookup,
            starts,
            sizes,
            gy,
            gx,
            PACKED_DTYPE,
            out,
        )
        del arrays
    if order == 1:
        out[~mask] = fill


def check_blocks(volume: Volume, arrays: list, expect: np.ndarray, index) -> None:
    """Raise ``ValueError`` unless every read block has its chunk's shape and the dtype.

    A dask array whose blocks do not match its declared chunks (e.g. a ``map_blocks``
    function returning another shape or dtype) would make the kernels read past a
    chunk's end: it is refused here, before anything is packed.
    """
    nc = volume.n_channels
    what = _describe(volume)
    for i, a in enumerate(arrays):
        want = (*(int(v) for v in expect[i]), nc)
        got = tuple(int(v) for v in np.shape(a))
        if len(got) == 3:
            got = (*got, 1)
        at = tuple(int(k[i]) for k in index)
        if got != want:
            raise ValueError(
                f"{what}: chunk {at} computed to shape {got[:3] if nc == 1 else got}, but the "
                f"array declares {want[:3] if nc == 1 else want}; fix the function that "
                "builds the array (e.g. map_blocks chunks=) so its blocks match its chunks"
            )
        dt = np.dtype(getattr(a, "dtype", None) or np.asarray(a).dtype)
        if dt != volume.dtype:
            raise ValueError(
                f"{what}: chunk {at} computed to dtype {dt}, but the array declares "
                f"{volume.dtype}; fix the function that builds the array (e.g. map_blocks "
                "dtype=) or cast it with .astype"
            )


def _describe(volume: Volume) -> str:
    name = getattr(volume.array, "name", None)
    kind = {"dask": "dask array", "sliced": "chunked array"}.get(volume.kind, "array")
    return f"volume ({kind} {name!r})" if isinstance(name, str) else f"volume ({kind})"


def plan_batches(per_chunk: np.ndarray, budget: int) -> list[tuple[int, int]]:
    """Split consecutive chunks into ``[lo, hi)`` runs whose byte sum is <= ``budget // 2``.

    A batch is held twice for a moment (as read, and packed into one flat buffer for the
    kernel, each chunk freed once copied), so half the budget goes to each.
    """
    half = budget // 2
    if len(per_chunk) and per_chunk.max() > half:
        raise ValueError(
            f"memory_budget={budget} bytes is too small: it must hold two chunks "
            f"({2 * int(per_chunk.max())} bytes; one read, one packed); raise memory_budget "
            "or rechunk the volume into smaller chunks"
        )
    budget = half
    out, lo, acc = [], 0, 0
    for i, b in enumerate(per_chunk.tolist()):
        if acc + b > budget:
            out.append((lo, i))
            lo, acc = i, 0
        acc += b
    if lo < len(per_chunk):
        out.append((lo, len(per_chunk)))
    return out


def read_chunks(volume: Volume, kz, ky, kx, starts, sizes) -> list:
    """Read the listed chunks (chunk indices along z, y, x), each exactly once.

    dask arrays: the blocks' keys are computed in one call of the active scheduler (the
    threaded default or a ``dask.distributed`` client), from the array's high-level graph
    culled to those keys (never materialized whole). Sliceable stores (zarr): one aligned
    slice per chunk, in a small thread pool (the store's own codecs release the GIL).
    """
    if volume.kind == "dask":
        from dask.base import get_scheduler

        arr = volume.array
        tail = (0,) if arr.ndim == 4 else ()
        keys = [
            (arr.name, int(a), int(b), int(c), *tail) for a, b, c in zip(kz, ky, kx, strict=True)
        ]
        # cull the high-level graph layer by layer: cost follows the touched chunks, never
        # the whole (possibly millions of chunks) graph
        graph = dict(arr.__dask_graph__().cull(set(keys)))
        get = get_scheduler(collections=[arr])
        blocks = list(get(graph, keys))
        if not tail:
            blocks = [b[..., None] if np.ndim(b) == 3 else b for b in blocks]
        return blocks
    from concurrent.futures import ThreadPoolExecutor

    arr = volume.array
    runs = _x_runs(kz, ky, kx)
    slices = [
        (
            slice(int(starts[0][z]), int(starts[0][z] + sizes[0][z])),
            slice(int(starts[1][y]), int(starts[1][y] + sizes[1][y])),
            slice(int(starts[2][x0]), int(starts[2][x1 - 1] + sizes[2][x1 - 1])),
        )
        for z, y, x0, x1 in runs
    ]
    with ThreadPoolExecutor(max_workers=min(READ_THREADS, max(len(slices), 1))) as pool:
        run_blocks = list(pool.map(arr.__getitem__, slices))
    blocks = []
    for (_, _, x0, x1), block in zip(runs, run_blocks, strict=True):
        block = np.asarray(block)
        if volume.channels is None:
            block = block[..., None]
        at = 0
        for x in range(x0, x1):
            blocks.append(block[:, :, at : at + int(sizes[2][x])])
            at += int(sizes[2][x])
    return blocks


def _x_runs(kz, ky, kx) -> list[tuple[int, int, int, int]]:
    """Group z-major chunk indices into runs ``(kz, ky, kx_start, kx_stop)`` of adjacent x.

    Each run is read with one aligned slice (fewer store calls); it still covers exactly
    the listed chunks.
    """
    runs = []
    for z, y, x in zip(kz.tolist(), ky.tolist(), kx.tolist(), strict=True):
        if runs and runs[-1][0] == z and runs[-1][1] == y and runs[-1][3] == x:
            runs[-1][3] = x + 1
        else:
            runs.append([z, y, x, x + 1])
    return [tuple(r) for r in runs]


def _gather_batch(
    arrays,
    ids,
    base,
    dirs,
    offs,
    xf,
    has_aff,
    order,
    shape,
    lookup,
    starts,
    sizes,
    gy,
    gx,
    dtype,
    out,
):
    """Pack the batch's chunks into one flat buffer of ``dtype`` (converting them, freeing
    each as it is copied), gather."""
    total = sum(int(np.prod(np.shape(a), dtype=np.int64)) for a in arrays)
    buf = np.empty(total, dtype)
    slot_off = np.empty(len(arrays), np.int64)
    pos = 0
    for i in range(len(arrays)):
        a = np.asarray(arrays[i])
        arrays[i] = None
        slot_off[i] = pos
        buf[pos : pos + a.size].reshape(a.shape)[...] = a
        pos += a.size
        del a
    _kernels.gather_chunks(
        buf,
        slot_off,
        ids,
        base,
        dirs,
        offs,
        xf,
        has_aff,
        order,
        shape,
        *lookup,
        *starts,
        sizes[1],
        sizes[2],
        gy,
        gx,
        out,
    )
