"""Issue 16, hangs: extract_texture's graph work follows the touched chunks, not the
volume's chunk count."""

import dask
import dask.array as da
import numpy as np

from napari_curved_sections import FlatMesh, extract_texture


# ---- extract_texture on millions of chunks ------------------------------------------------
def test_extract_texture_cost_follows_the_touched_chunks(monkeypatch):
    from dask.highlevelgraph import HighLevelGraph

    materialized = []
    to_dict = HighLevelGraph.to_dict

    def counting_to_dict(self):
        out = to_dict(self)
        materialized.append(len(out))
        return out

    monkeypatch.setattr(HighLevelGraph, "to_dict", counting_to_dict)
    vol = da.zeros((4096,) * 3, chunks=64, dtype=np.float32) + 1  # 262,144 chunks, lazy
    xy = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 90.0], [20.0, 90.0]])
    xyz = np.c_[np.full(4, 30.0), xy[:, 0] + 20.0, xy[:, 1] + 10.0]  # x 10..100: 2 chunks
    flat = FlatMesh(xy, xyz, xy, [[0, 1, 2], [1, 3, 2]])
    sizes = []

    def recording_get(dsk, keys, **kwargs):
        sizes.append(len(dsk))
        return dask.get(dsk, keys, **kwargs)

    with dask.config.set(scheduler=recording_get):
        img = extract_texture(flat, vol, pixel_size=1.0)
    assert img.read_stats.chunks == 2
    assert sizes and max(sizes) <= 2 * 3  # the touched blocks' tasks only, not 262k
    assert max(materialized, default=0) <= 2 * 3  # the whole graph is never built
    assert img.mask.all() and np.all(img.data == 1.0)
