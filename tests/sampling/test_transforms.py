"""Bad input gives a ValueError that names the argument; odd-but-valid input works."""

from __future__ import annotations

import dask.array as da
import numpy as np
import pytest

from napari_curved_sections.sampling import sample
from napari_curved_sections.sampling.transforms import WorldToVoxel

VOL = np.zeros((4, 5, 6), np.float32)
PTS = np.ones((3, 3))


@pytest.mark.parametrize(
    ("volume", "match"),
    [
        (np.zeros((4, 5)), "3D"),
        (np.zeros((2, 3, 4, 5, 6)), "3D"),
        (np.zeros((4, 5, 6, 7)), "channels"),
        (np.zeros((4, 5, 6), complex), "dtype"),
        (np.zeros((4, 5, 6), object), "dtype"),
        ([np.zeros((4, 4, 4))], "pyramid"),
    ],
)
def test_bad_volume(volume, match):
    with pytest.raises(ValueError, match=match):
        sample(volume, PTS)


@pytest.mark.parametrize("order", [2, -1, 0.5, True, "linear", None])
def test_bad_order(order):
    with pytest.raises(ValueError, match="order"):
        sample(VOL, PTS, order=order)


@pytest.mark.parametrize(
    "points",
    [np.array([[0, 0, np.nan]]), np.array([[np.inf, 0, 0]]), np.ones((3, 2)), np.ones(4), "x"],
)
def test_bad_points(points):
    with pytest.raises(ValueError, match="points"):
        sample(VOL, points)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scale": (1, 1)}, "scale"),
        ({"scale": (1, 0, 1)}, "scale"),
        ({"scale": (1, np.nan, 1)}, "scale"),
        ({"translate": (1, 1, 1, 1)}, "translate"),
        ({"affine": np.eye(5)}, "affine"),
        ({"affine": np.eye(2)}, "affine"),
        ({"affine": np.zeros((4, 4))}, "affine"),
        ({"affine": np.diag([1.0, 1.0, 0.0, 1.0])}, "singular"),
        ({"memory_budget": -1}, "memory_budget"),
        ({"memory_budget": "lots"}, "memory_budget"),
    ],
)
def test_bad_transforms(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sample(VOL, PTS, **kwargs)


def test_order0_fill_must_fit_dtype():
    vol = np.zeros((3, 3, 3), np.uint8)
    with pytest.raises(ValueError, match="fill_value"):
        sample(vol, PTS, order=0, fill_value=-1)
    values, mask = sample(vol, [[9.0, 9.0, 9.0]], order=0, fill_value=255)
    assert values[0] == 255 and values.dtype == np.uint8 and not mask[0]


def test_outside_points_never_raise():
    values, mask = sample(da.zeros((4, 4, 4), chunks=2), np.full((5, 3), 1e300), fill_value=2)
    assert not mask.any() and np.all(values == 2)


def test_unknown_dask_chunks():
    x = da.ones((10, 2, 2), chunks=5)
    x = x[x[:, 0, 0] > 0]
    with pytest.raises(ValueError, match="compute_chunk_sizes"):
        sample(x, PTS)


def test_voxel_edges_and_inverse():
    lin = np.array([[0.0, 2.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 3.0]])
    aff = np.eye(4)
    aff[:3, :3] = lin
    w2v = WorldToVoxel.from_layer(scale=(1, 2, 1), translate=(0, 0, 0), affine=aff)
    np.testing.assert_allclose(w2v.voxel_edges(), [1.0, 4.0, 3.0])
    vox = np.array([[1.0, 2.0, 3.0]])
    world = (vox * [1, 2, 1]) @ lin.T
    np.testing.assert_allclose(w2v(world), vox)
