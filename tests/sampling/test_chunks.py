"""Only the chunks the samples touch are read, each exactly once (dask and zarr)."""

from __future__ import annotations

import itertools
import threading
from collections import Counter

import dask
import dask.array as da
import numpy as np
import pytest
import zarr
from _sampling_refs import assert_close, reference

from napari_curved_sections.sampling import sample


def _field(z, y, x):
    return np.sin(0.37 * z) * 50 + np.cos(0.21 * y) * 30 + 0.5 * x


def counting_volume(shape, chunks):
    """A dask array computed block by block from ``_field``; counts each block's reads."""
    calls = Counter()
    lock = threading.Lock()

    def block(block_info=None):
        info = block_info[None]
        with lock:
            calls[tuple(info["chunk-location"])] += 1
        (z0, z1), (y0, y1), (x0, x1) = info["array-location"]
        z, y, x = np.ogrid[z0:z1, y0:y1, x0:x1]
        return _field(z, y, x).astype(np.float32)

    norm = da.core.normalize_chunks(chunks, shape)
    arr = da.map_blocks(block, chunks=norm, dtype=np.float32, meta=np.empty((0, 0, 0), np.float32))
    z, y, x = np.ogrid[: shape[0], : shape[1], : shape[2]]
    return arr, calls, _field(z, y, x).astype(np.float32), norm


def touched_chunks(voxels, shape, norm_chunks, order):
    """Chunks holding a voxel with non-zero interpolation weight, computed with numpy."""
    v = np.asarray(voxels, float)
    n = np.array(shape)
    inside = np.all((v >= 0) & (v <= n - 1), axis=1)
    v = v[inside]
    bounds = [np.cumsum(c) for c in norm_chunks]
    out = set()
    for p in v:
        per_axis = []
        for a in range(3):
            if order == 0:
                idx = [int(np.floor(p[a] + 0.5))]
            else:
                lo = int(np.floor(p[a]))
                idx = [lo] + ([lo + 1] if p[a] > lo else [])
            per_axis.append({int(np.searchsorted(bounds[a], i, side="right")) for i in idx})
        out.update(itertools.product(*per_axis))
    return out


def _points(rng, shape, chunks, n=300):
    """A curved sheet of points plus some exactly on chunk borders and outside."""
    t = rng.uniform(0, 1, size=(n, 2))
    sheet = np.stack(
        [
            shape[0] * (0.5 + 0.2 * np.sin(4 * t[:, 0])),
            t[:, 0] * (shape[1] - 1),
            t[:, 1] * (shape[2] - 1),
        ],
        axis=1,
    )
    borders = np.stack(
        [
            rng.choice(np.arange(0, s, c), size=50).astype(float)
            for s, c in zip(shape, chunks, strict=True)
        ],
        axis=1,
    )
    outside = rng.uniform(-20, -2, size=(20, 3))
    return np.concatenate([sheet, borders, borders - 0.5, outside])


@pytest.mark.parametrize("order", [0, 1])
@pytest.mark.parametrize("chunks", [(4, 5, 6), (1, 7, 16), (3, 3, 1)])
@pytest.mark.parametrize("budget", [None, 6000])
def test_reads_only_touched_chunks_once(rng, order, chunks, budget):
    shape = (20, 17, 16)
    arr, calls, full, norm = counting_volume(shape, chunks)
    pts = _points(rng, shape, chunks)
    with dask.config.set(scheduler="threads"):
        values, mask = sample(arr, pts, order=order, memory_budget=budget)
    expected = touched_chunks(pts, shape, norm, order)
    assert set(calls) == expected
    assert all(c == 1 for c in calls.values()), calls.most_common(3)
    ref, inside = reference(full, pts, order)
    np.testing.assert_array_equal(mask, inside)
    assert_close(values, ref)


def test_no_point_inside_reads_nothing(rng):
    arr, calls, _, _ = counting_volume((8, 8, 8), 4)
    values, mask = sample(arr, rng.uniform(20, 30, size=(10, 3)), fill_value=7)
    assert not calls and not mask.any() and np.all(values == 7)


class CountingStore(zarr.storage.WrapperStore):
    """Counts ``get``/``get_sync`` calls per chunk key (metadata keys excluded)."""

    def __init__(self, store, counts=None):
        super().__init__(store)
        self.counts = Counter() if counts is None else counts

    def _with_store(self, store):  # zarr re-wraps the store (read-only): share the counter
        return type(self)(store, self.counts)

    async def get(self, key, prototype, byte_range=None):
        if not key.endswith("zarr.json"):
            self.counts[key] += 1
        return await self._store.get(key, prototype, byte_range)

    def get_sync(self, key, *, prototype=None, byte_range=None):  # zarr's synchronous path
        if not key.endswith("zarr.json"):
            self.counts[key] += 1
        return self._store.get_sync(key, prototype=prototype, byte_range=byte_range)


def test_zarr_store_reads_touched_chunks_once(rng, tmp_path):
    shape, chunks = (20, 17, 16), (4, 5, 6)
    z, y, x = np.ogrid[: shape[0], : shape[1], : shape[2]]
    full = _field(z, y, x).astype(np.float32)
    zarr.create_array(store=str(tmp_path / "v.zarr"), shape=shape, chunks=chunks, dtype="float32")[
        ...
    ] = full
    store = CountingStore(zarr.storage.LocalStore(str(tmp_path / "v.zarr")))
    arr = zarr.open_array(store=store, mode="r")
    store.counts.clear()
    pts = _points(rng, shape, chunks)
    values, mask = sample(arr, pts, memory_budget=10_000)
    expected = touched_chunks(pts, shape, da.core.normalize_chunks(chunks, shape), 1)
    keys = {"c/" + "/".join(map(str, k)) for k in expected}
    assert set(store.counts) == keys
    assert all(c == 1 for c in store.counts.values())
    ref, inside = reference(full, pts, 1)
    np.testing.assert_array_equal(mask, inside)
    assert_close(values, ref)
