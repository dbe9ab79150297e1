"""Chunks a volume's reader returns are checked before the kernels index them (issue 16):
blocks of the wrong shape or dtype are refused naming the array."""

import dask.array as da
import numpy as np
import pytest

from napari_curved_sections import sample


# ---- lying dask blocks --------------------------------------------------------------------
@pytest.mark.parametrize("block", [(1, 1, 1), (9, 9, 9), (8, 8, 7)])
def test_blocks_of_the_wrong_shape_are_refused_naming_the_array(block):
    base = da.zeros((16, 16, 16), chunks=8, dtype=np.float32)
    lying = base.map_blocks(lambda b: np.ones(block, np.float32), dtype=np.float32)
    pts = np.array([[3.5, 3.5, 3.5], [12.2, 3.0, 9.0]])
    with pytest.raises(ValueError, match=rf"volume \(dask array '{lying.name}'\).*shape"):
        sample(lying, pts)


def test_blocks_of_the_wrong_dtype_are_refused():
    base = da.zeros((16, 16, 16), chunks=8, dtype=np.float32)
    lying = base.map_blocks(lambda b: b.astype(np.float64), dtype=np.float32)
    with pytest.raises(ValueError, match="dtype float64, but the array declares float32"):
        sample(lying, [[3.5, 3.5, 3.5]])


def test_honest_map_blocks_still_samples_like_numpy():
    ref = np.random.default_rng(0).random((16, 16, 16))
    lazy = da.from_array(ref, chunks=5).map_blocks(lambda b: b * 1.0, dtype=ref.dtype)
    pts = np.random.default_rng(1).uniform(0, 15, (200, 3))
    np.testing.assert_allclose(sample(lazy, pts)[0], sample(ref, pts)[0], rtol=0, atol=1e-12)
