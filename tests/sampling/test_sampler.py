"""The one volume sampler: slab reduction against numpy, the fitting-value search."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from napari_curved_sections._budget import fitting_value
from napari_curved_sections.sampling.sampler import VolumeSampler, reduce_layers


@pytest.mark.parametrize("slab", ["mean", "max", "min"])
@pytest.mark.parametrize("dtype", [np.float64, np.int16, np.uint8])
def test_reduce_layers_matches_masked_numpy(slab, dtype):
    rng = np.random.default_rng(0)
    values = rng.integers(0, 100, size=(5, 200, 2)).astype(dtype)
    mask = rng.random((5, 200)) < 0.6
    mask[:, :10] = False  # no layer inside
    data, valid = reduce_layers(values, mask, slab, 7)
    ref = np.ma.masked_array(values, np.repeat(~mask[..., None], 2, axis=2))
    want = {"mean": ref.mean(axis=0), "max": ref.max(axis=0), "min": ref.min(axis=0)}[slab]
    np.testing.assert_array_equal(valid, mask.any(axis=0))
    np.testing.assert_allclose(data[valid], want.filled(7)[valid], rtol=1e-12)
    assert (data[~valid] == 7).all()


def test_layers_follow_the_voxel_of_the_chosen_level():
    vol = np.zeros((8, 8, 8))
    pyramid = [np.zeros((16, 16, 16)), vol]
    smp = VolumeSampler(pyramid, pixel_size=2.0, thickness=4.0)
    assert smp.level == 1 and smp.voxel == 2.0 and smp.n_layers == 3
    assert VolumeSampler(vol, pixel_size=1.0).n_layers == 1


@given(
    scale=st.floats(1e-6, 1e9),
    limit=st.floats(1e3, 1e12),
    exponent=st.sampled_from([1.0, 2.0, 3.0]),
)
def test_the_fitting_pixel_size_fits_and_is_near_the_boundary(scale, limit, exponent):
    def need(p):
        return scale / p**exponent + 100.0

    value = (scale / (10 * limit)) ** (1 / exponent)  # refused: needs ~10x the limit
    fit = fitting_value(need, value, limit, larger=True)
    assert need(fit) <= limit
    assert need(fit / 1.01) > limit or fit <= value


@given(per_layer=st.floats(1.0, 1e6), limit=st.floats(1e3, 1e9))
def test_the_fitting_thickness_fits(per_layer, limit):
    def need(t):
        return (math.ceil(t) + 1) * per_layer

    fit = fitting_value(need, 1e6, limit, larger=False)
    assert fit == 0 or need(fit) <= limit
