"""The same extraction under dask's threaded scheduler and a dask.distributed client."""

from __future__ import annotations

import dask
import dask.array as da
import numpy as np
import pytest
import zarr
from _sampling_refs import flat_plane, random_volume

from napari_curved_sections.sampling import extract_texture, sample

distributed = pytest.importorskip("distributed")


@pytest.mark.slow
def test_threaded_and_distributed_identical(rng, tmp_path):
    vol = random_volume(rng, (24, 26, 30), "uint16")
    path = str(tmp_path / "v.zarr")
    zarr.create_array(store=path, shape=vol.shape, chunks=(5, 7, 6), dtype=vol.dtype)[...] = vol
    on_disk = da.from_zarr(path)
    in_graph = da.from_array(vol, chunks=(4, 26, 3))
    flat = flat_plane()
    pts = rng.uniform(-2, 28, size=(500, 3))

    def run():
        return [
            extract_texture(flat, on_disk, pixel_size=0.4, memory_budget=40_000_000),
            extract_texture(flat, in_graph, pixel_size=0.4, thickness=1.0, slab="max"),
            sample(on_disk, pts, order=0),
        ]

    with dask.config.set(scheduler="threads"):
        threaded = run()
    with (
        distributed.LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster),
    ):
        dist = run()
    for a, b in zip(threaded[:2], dist[:2], strict=True):
        np.testing.assert_array_equal(a.data, b.data)
        np.testing.assert_array_equal(a.mask, b.mask)
        assert a.read_stats.chunks == b.read_stats.chunks
    np.testing.assert_array_equal(threaded[2][0], dist[2][0])
    np.testing.assert_array_equal(threaded[2][1], dist[2][1])
