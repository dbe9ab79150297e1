"""Shared helpers for the sampling tests: references are scipy / numpy, never our code."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from scipy import ndimage as ndi


def reference(volume: np.ndarray, voxels: np.ndarray, order: int, fill: float = 0.0):
    """``scipy.ndimage.map_coordinates`` (float64 input) at voxel coords ``(..., 3)``.

    Returns ``(values (...,) or (..., C), inside (...,))``; channels are sampled one by one.
    """
    vol = np.asarray(volume)
    coords = np.moveaxis(np.asarray(voxels, float), -1, 0).reshape(3, -1)
    n = np.array(vol.shape[:3], float)
    inside = np.all((coords >= 0) & (coords <= (n - 1)[:, None]), axis=0)
    if vol.ndim == 3:
        out = ndi.map_coordinates(
            vol.astype(np.float64), coords, order=order, mode="constant", cval=fill
        )
    else:
        out = np.stack(
            [
                ndi.map_coordinates(
                    vol[..., c].astype(np.float64), coords, order=order, mode="constant", cval=fill
                )
                for c in range(vol.shape[3])
            ],
            axis=-1,
        )
    lead = np.shape(voxels)[:-1]
    return out.reshape(lead + out.shape[1:]), inside.reshape(lead)


def assert_close(ours, ref, rtol=1e-6):
    """``|ours - ref| <= rtol * |ref| + rtol * 1e-6 * max|ref|`` (float64 reference)."""
    ours = np.asarray(ours, np.float64)
    ref = np.asarray(ref, np.float64)
    assert ours.shape == ref.shape
    scale = max(float(np.abs(ref).max(initial=0.0)), 1.0)
    np.testing.assert_allclose(ours, ref, rtol=rtol, atol=rtol * 1e-6 * scale)


def random_volume(rng, shape, dtype):
    """A random volume of ``dtype`` using a good part of its range."""
    dtype = np.dtype(dtype)
    if dtype == np.bool_:
        return rng.random(shape) > 0.5
    if dtype.kind in "iu":
        info = np.iinfo(dtype)
        return rng.integers(info.min, info.max, size=shape, endpoint=True, dtype=dtype)
    return (rng.standard_normal(shape) * 100).astype(dtype)


def grid_mesh(n_rows: int, n_cols: int, height: float, width: float):
    """A rectangle ``[0, height] × [0, width]`` triangulated as a regular grid.

    Returns ``(xy (V, 2), faces (F, 3))``; triangle orientation alternates in neither
    direction (both triangles of a cell are counter-clockwise in (row, col)).
    """
    r, c = np.meshgrid(
        np.linspace(0, height, n_rows), np.linspace(0, width, n_cols), indexing="ij"
    )
    xy = np.stack([r.ravel(), c.ravel()], axis=1)
    idx = np.arange(n_rows * n_cols).reshape(n_rows, n_cols)
    a, b, cc, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, cc], 1), np.stack([a, cc, d.ravel()], 1)])
    return xy, faces


def plane_frame():
    """An orthonormal tilted frame ``(p0, e_row, e_col, normal)`` in (z, y, x) world."""
    e_row = np.array([0.6, 0.8, 0.0])
    e_col = np.array([0.0, 0.0, 1.0])
    return np.array([5.0, 3.0, 4.0]), e_row, e_col, np.cross(e_row, e_col)


def flat_plane(n_rows=9, n_cols=13, height=16.0, width=24.0):
    """A flat rectangle isometrically mapped onto the tilted plane of :func:`plane_frame`."""
    xy, faces = grid_mesh(n_rows, n_cols, height, width)
    p0, er, ec, _ = plane_frame()
    xyz = p0 + xy[:, :1] * er + xy[:, 1:] * ec
    return SimpleNamespace(xy=xy, xyz=xyz, uv=xy / [height, width], faces=faces)
