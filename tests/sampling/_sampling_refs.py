"""Shared helpers for the sampling tests: references are scipy / numpy, never our code."""

from __future__ import annotations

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
        out = ndi.map_coordinates(vol.astype(np.float64), coords, order=order, mode="constant",
                                  cval=fill)
    else:
        out = np.stack(
            [
                ndi.map_coordinates(vol[..., c].astype(np.float64), coords, order=order,
                                    mode="constant", cval=fill)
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
