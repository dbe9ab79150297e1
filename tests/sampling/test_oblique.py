"""Oblique scans: sample and extract_texture through a real scanner affine (example4d.nii.gz)
equal scipy's map_coordinates at the inverse-affine voxel coordinates."""

from __future__ import annotations

import importlib.resources

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from napari_curved_sections import CoonsSurface, MarkerCurve, flatten_parallel
from napari_curved_sections.io import open_volume
from napari_curved_sections.sampling import extract_texture, sample

EXAMPLE4D = str(importlib.resources.files("nibabel") / "tests" / "data" / "example4d.nii.gz")


@pytest.fixture(scope="module")
def oblique():
    vol = open_volume(EXAMPLE4D)
    assert vol.metadata["oblique"]
    return vol


def _voxel(affine, world):
    inv = np.linalg.inv(affine)
    return world @ inv[:3, :3].T + inv[:3, 3]


def _inside(vox, shape):
    return ((vox >= 0) & (vox <= np.asarray(shape) - 1)).all(axis=-1)


@pytest.mark.parametrize("order", [0, 1])
def test_sample_at_world_points_of_an_oblique_scan(oblique, order):
    arr = oblique.levels[0].compute().astype(np.float64)
    rng = np.random.default_rng(4)
    vox = rng.uniform(-3, np.asarray(arr.shape) + 2, size=(2000, 3))
    world = vox @ oblique.affine[:3, :3].T + oblique.affine[:3, 3]
    values, mask = sample(oblique.levels[0], world, order=order, affine=oblique.affine)
    back = _voxel(oblique.affine, world)
    np.testing.assert_array_equal(mask, _inside(back, arr.shape))
    ref = map_coordinates(arr, back[mask].T, order=order, mode="constant")
    np.testing.assert_allclose(values[mask], ref, rtol=1e-9, atol=1e-6)


def test_extract_texture_over_an_oblique_scan(oblique):
    """A Coons sheet across the brain, in world mm: every pixel equals scipy at its voxel."""
    lo = oblique.affine[:3, 3]
    far = oblique.affine @ np.r_[np.asarray(oblique.shape) - 1, 1.0]
    c0, c1 = lo[:3], far[:3]
    mid = 0.5 * (c0 + c1)
    span = c1 - c0
    rows = []
    for a in (-0.3, 0.3):
        pts = [mid + a * span * [1, 0, 0] + b * span * [0.1, 0.35, 0.3] for b in (-1, 0, 1)]
        rows.append(MarkerCurve(np.asarray(pts)))
    flat = flatten_parallel(CoonsSurface(rows), focus=(0.5, 0.5))
    img = extract_texture(flat, oblique.levels, pixel_size=1.0, order=1, affine=oblique.affine)
    assert img.mask.sum() > 1000
    vox = _voxel(oblique.affine, img.coords[img.mask])
    arr = oblique.levels[0].compute().astype(np.float64)
    ref = map_coordinates(arr, vox.T, order=1, mode="constant")
    np.testing.assert_allclose(img.data[img.mask], ref, rtol=1e-9, atol=1e-6)
    # the mask is exactly "inside the mesh and inside the volume" at those voxels
    on_mesh = img.face >= 0
    np.testing.assert_array_equal(
        img.mask[on_mesh], _inside(_voxel(oblique.affine, img.coords[on_mesh]), arr.shape)
    )
