"""Which volumes the plugin samples in memory and which by chunks (the warm-up's
``chunked`` stages follow the same rule as the sampling itself)."""

import dask.array as da
import numpy as np
import zarr
from napari.layers import Image

from napari_curved_sections.plugin import volume as vs


def test_in_memory_or_chunked_as_sampled(monkeypatch, tmp_path):
    vol = np.random.default_rng(0).random((8, 9, 10)).astype(np.float32)
    src = vs.VolumeSource.from_layer(Image(vol))
    assert not src.chunked and src.array is vol
    small = vs.VolumeSource.from_layer(Image(da.from_array(vol, chunks=4)))
    assert not small.chunked and isinstance(small.array, np.ndarray)
    monkeypatch.setattr(vs, "IN_MEMORY_VOLUME_BYTES", vol.nbytes - 1)
    big = vs.VolumeSource.from_layer(Image(da.from_array(vol, chunks=4)))
    assert big.chunked and isinstance(big.array, da.Array)
    z = zarr.open(str(tmp_path / "v.zarr"), mode="w", shape=vol.shape, chunks=4, dtype="f4")
    z[:] = vol
    on_disk = vs.VolumeSource.from_layer(Image(z))
    assert on_disk.chunked and on_disk.array is z
    assert "chunked" in on_disk.warm_stages("build")  # one chunked stage for every dtype
    assert "chunked" not in src.warm_stages("build")
