"""Sampling benchmarks (issue 4): in-memory trilinear and chunked extraction from zarr.

Rows:

* ``sample trilinear`` — :func:`sample` of 10⁷ random points (10⁶ with ``--quick``) in a
  256³ float32 numpy volume vs ``scipy.ndimage.map_coordinates(order=1)`` on the same
  voxel coordinates (goal ≥ 3×).
* ``extract_texture zarr`` — a 1024² flat image (256² quick) of a curved sheet through a
  512³ uint8 zarr volume on disk (64³ chunks, tmp dir) vs
  ``dask_image.ndinterp.map_coordinates(order=1)`` on the same points (goal ≥ 10×; the
  peer is benchmark-only and printed n/a when missing). The note reports samples/s,
  chunk reads (counted at the store) against the independently computed touched chunks,
  bytes fetched over the touched chunks' bytes on disk, and the peak traced (tracemalloc)
  memory of one extraction next to its output size. Ours is timed on a plain zarr array
  (the counting store wraps a separate, untimed run).
"""

from __future__ import annotations

import shutil
import tempfile
import tracemalloc
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from benchmarks._harness import Row, median_time


def run(quick: bool) -> list[Row]:
    return [_row_sample(quick), _row_extract(quick)]


def _row_sample(quick: bool) -> Row:
    from scipy import ndimage as ndi

    from napari_curved_sections.sampling import sample

    rng = np.random.default_rng(0)
    vol = rng.random((256, 256, 256), dtype=np.float32)
    n = 10**6 if quick else 10**7
    pts = rng.uniform(0, 255, size=(n, 3))
    coords = np.ascontiguousarray(pts.T)
    repeat = 3 if quick else 5
    ours = median_time(lambda: sample(vol, pts), repeat=repeat)
    peer = median_time(
        lambda: ndi.map_coordinates(vol, coords, order=1, mode="constant", output=np.float64),
        repeat=repeat,
    )
    a, _ = sample(vol, pts[:100_000])
    b = ndi.map_coordinates(vol.astype(np.float64), coords[:, :100_000], order=1)
    err = float(np.max(np.abs(a - b)))
    return Row(
        f"sample trilinear {n:.0e} pts (numpy 256³ f32)",
        ours,
        "scipy map_coordinates o1",
        peer,
        f"{n / ours / 1e6:.1f} M samples/s; max |diff| {err:.1e}",
    )


def _curved_flat(size: int, ps: float):
    """A (size × size)-pixel flat grid mapped onto a wavy sheet z = 256 + 60 sin(x / 80)."""
    side = size * ps
    r, c = np.meshgrid(np.linspace(0, side, 65), np.linspace(0, side, 65), indexing="ij")
    xy = np.stack([r.ravel(), c.ravel()], 1)
    y = 1.0 + xy[:, 0] * (509.0 / side)
    x = 1.0 + xy[:, 1] * (509.0 / side)
    z = 256.0 + 60.0 * np.sin(x / 80.0) + 20.0 * np.cos(y / 50.0)
    idx = np.arange(65 * 65).reshape(65, 65)
    a, b, cc, d = (idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:])
    faces = np.concatenate(
        [
            np.stack([a.ravel(), b.ravel(), cc.ravel()], 1),
            np.stack([a.ravel(), cc.ravel(), d.ravel()], 1),
        ]
    )
    return SimpleNamespace(xy=xy, xyz=np.stack([z, y, x], 1), uv=xy / side, faces=faces)


def _out_bytes(img) -> int:
    return sum(a.nbytes for a in (img.data, img.coords, img.uv, img.face, img.mask))


def _touched(coords: np.ndarray, shape, chunk: int) -> set:
    """Chunks with a non-zero trilinear weight at voxel coords (N, 3), numpy only."""
    v = coords[np.all((coords >= 0) & (coords <= np.array(shape) - 1), axis=1)]
    lo = np.floor(v).astype(np.int64)
    hi = np.where(v > lo, lo + 1, lo)
    keys = set()
    for dz in (lo[:, 0], hi[:, 0]):
        for dy in (lo[:, 1], hi[:, 1]):
            for dx in (lo[:, 2], hi[:, 2]):
                k = np.stack([dz, dy, dx], 1) // chunk
                keys.update(map(tuple, np.unique(k, axis=0).tolist()))
    return keys


def _row_extract(quick: bool) -> Row:
    import zarr

    from napari_curved_sections.sampling import extract_texture

    size = 256 if quick else 1024
    shape, chunk = (512, 512, 512), 64
    tmp = Path(tempfile.mkdtemp(prefix="bench_sampling_"))
    try:
        path = str(tmp / "vol.zarr")
        z = zarr.create_array(store=path, shape=shape, chunks=(chunk,) * 3, dtype="uint8")
        zz = np.arange(chunk)
        for k in range(0, shape[0], chunk):  # write slab by slab: a smooth-ish pattern
            slab = np.add.outer(np.add.outer(zz + k, np.arange(512) // 3), np.arange(512) // 5)
            z[k : k + chunk] = slab.astype(np.uint8)
        flat = _curved_flat(size, 512.0 / size)
        ps = 512.0 / size

        counts, sizes = Counter(), Counter()

        class CountingStore(zarr.storage.WrapperStore):
            def _with_store(self, store):
                return type(self)(store)

            async def get(self, key, prototype, byte_range=None):
                return self._count(key, await self._store.get(key, prototype, byte_range))

            def get_sync(self, key, *, prototype=None, byte_range=None):
                buf = self._store.get_sync(key, prototype=prototype, byte_range=byte_range)
                return self._count(key, buf)

            @staticmethod
            def _count(key, buf):
                if not key.endswith((".json", ".zarray", ".zattrs", ".zgroup")):
                    counts[key] += 1
                    sizes[key] += 0 if buf is None else len(buf)
                return buf

        def counted():
            arr = zarr.open_array(store=CountingStore(zarr.storage.LocalStore(path)), mode="r")
            return extract_texture(flat, arr, pixel_size=ps, memory_budget=256 * 2**20)

        plain = zarr.open_array(path, mode="r")

        def ours_fn():
            return extract_texture(flat, plain, pixel_size=ps, memory_budget=256 * 2**20)

        ours_fn()  # compile / warm up
        counts.clear()
        sizes.clear()
        tracemalloc.start()
        img = counted()
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        reads = dict(counts)
        fetched = sum(sizes.values())
        ours = median_time(ours_fn, repeat=5, warmup=0)

        pts = img.coords[img.face >= 0]
        touched = _touched(pts, shape, chunk)
        touched_keys = {"c/" + "/".join(map(str, k)) for k in touched}
        disk = sum((Path(path) / k).stat().st_size for k in touched_keys)
        same_set = set(reads) == touched_keys and max(reads.values()) == 1
        n_samples = int(img.mask.sum())
        note = (
            f"{n_samples / ours / 1e6:.1f} M samples/s; chunks read {len(reads)} "
            f"(touched {len(touched)}, each once: {same_set}); bytes {fetched / 1e6:.1f} MB = "
            f"{fetched / max(disk, 1):.2f}x touched ({img.read_stats.bytes / 1e6:.0f} MB raw); "
            f"peak traced memory {peak / 1e6:.0f} MB (output {_out_bytes(img) / 1e6:.0f} MB)"
        )
        peer = None
        try:
            import dask.array as da
            from dask_image.ndinterp import map_coordinates

            coords = np.ascontiguousarray(pts.T)
            darr = da.from_zarr(path)

            def peer_fn():
                return map_coordinates(darr, coords, order=1, mode="constant").compute()

            peer = median_time(peer_fn, repeat=1, warmup=0)
        except ImportError:
            note += "; dask-image not installed"
        return Row(
            f"extract_texture zarr {size}² (512³ u8, 64³ chunks)",
            ours,
            "dask_image map_coordinates",
            peer,
            note,
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
