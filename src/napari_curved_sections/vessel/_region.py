"""A box of a volume around some world points, read by slicing, with its voxel ↔ world maps.

The vessel tools that start without a segmentation (:mod:`.between`, :mod:`.segment`) work
on the part of the volume around a vessel only: the box is read by slicing the array, so a
dask or zarr volume reads just the chunks it overlaps. The box is checked against the
memory budget before it is read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage as ndi

from .._budget import default_budget, format_bytes
from ..sampling.chunks import as_volume
from ..sampling.transforms import WorldToVoxel

#: Bytes the vessel tools hold per voxel of a box (the float32 copy, a smoothed copy, the
#: float64 cost and the minimal-path arrays of scikit-image).
BYTES_PER_VOXEL = 48


def voxel_to_world(w2v: WorldToVoxel, v: np.ndarray) -> np.ndarray:
    """World points of voxel coordinates ``v`` (..., 3): the inverse of ``w2v``."""
    w = np.asarray(v, dtype=np.float64) * w2v.scale + w2v.translate
    if w2v.linear_inv is not None:
        w = w @ np.linalg.inv(w2v.linear_inv).T + w2v.offset
    return w


def scalar_volume(volume, name: str = "volume"):
    """``volume`` as a validated 3D scalar array (numpy, dask or zarr; not read)."""
    vol = as_volume(volume, name)
    if vol.channels is not None:
        raise ValueError(
            f"{name} must be a 3D scalar (z, y, x) volume, got {vol.channels} channels; pass "
            "one channel (e.g. volume[..., 0]) or a grey version"
        )
    arr = vol.array
    return arr[..., 0] if arr.ndim == 4 else arr


@dataclass
class Region:
    """A box ``[lo, hi)`` of a volume read as float32, and its world transform.

    Attributes
    ----------
    data : ndarray (float32)
        The box's voxels.
    lo : ndarray (3,) of int
        Index of the box's first voxel in the volume.
    w2v : WorldToVoxel
        The volume's world → voxel map (volume indices, not box indices).
    """

    data: np.ndarray
    lo: np.ndarray
    w2v: WorldToVoxel

    @property
    def voxel(self) -> np.ndarray:
        """World length of a voxel step along each axis."""
        return self.w2v.voxel_edges()

    def to_box(self, world) -> np.ndarray:
        """Box voxel coordinates of world points."""
        return self.w2v(world) - self.lo

    def to_world(self, box) -> np.ndarray:
        """World points of box voxel coordinates."""
        return voxel_to_world(self.w2v, np.asarray(box, float) + self.lo)

    def sample(self, field: np.ndarray, world, order: int = 1, cval: float = 0.0):
        """``field`` (a box-shaped array) at world points (trilinear by default)."""
        pts = np.asarray(world, float)
        box = self.to_box(pts.reshape(-1, 3))
        out = ndi.map_coordinates(field, box.T, order=order, mode="constant", cval=cval)
        return out.reshape(pts.shape[:-1])


def read_region(
    array, w2v: WorldToVoxel, world_points, margin_world: float, *, what: str, hint: str
) -> Region:
    """The box of ``array`` holding ``world_points`` plus ``margin_world`` on every side.

    Raises
    ------
    ValueError
        When the box would exceed the memory budget (``hint`` says what to change).
    """
    pts = np.asarray(world_points, float).reshape(-1, 3)
    vox = w2v(pts)
    pad = margin_world / w2v.voxel_edges()
    shape = np.asarray(array.shape[:3])
    lo = np.clip(np.floor(vox.min(axis=0) - pad).astype(np.int64), 0, shape)
    hi = np.clip(np.ceil(vox.max(axis=0) + pad).astype(np.int64) + 1, 0, shape)
    size = np.maximum(hi - lo, 0)
    nbytes = float(np.prod(size.astype(float))) * BYTES_PER_VOXEL
    limit = default_budget()
    if nbytes > limit:
        raise ValueError(
            f"{what} needs a region of {size.tolist()} voxels ({format_bytes(nbytes)}), more "
            f"than the memory budget of {format_bytes(limit)}; {hint}"
        )
    box = tuple(slice(int(a), int(b)) for a, b in zip(lo, hi, strict=True))
    data = np.asarray(array[box], dtype=np.float32)
    if not np.isfinite(data).all():
        data = np.where(np.isfinite(data), data, np.float32(np.nanmedian(data)))
    return Region(data=data, lo=lo, w2v=w2v)


def orthonormal(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``(n, b)`` perpendicular to each unit tangent of ``t`` (k, 3)."""
    helper = np.where(np.abs(t[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    n = np.cross(t, helper)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    b = np.cross(t, n)
    return n, b


def tangents(path: np.ndarray) -> np.ndarray:
    """Unit tangents of a polyline (central differences; one-sided at the ends)."""
    t = np.gradient(path, axis=0)
    norm = np.linalg.norm(t, axis=1, keepdims=True)
    return t / np.where(norm > 0, norm, 1.0)


def resample(path: np.ndarray, step: float) -> np.ndarray:
    """The polyline ``path`` at points ``step`` apart in arc length (ends kept)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    if arc[-1] <= 0:
        return path[[0, -1]]
    n = max(2, int(np.ceil(arc[-1] / step)) + 1)
    s = np.linspace(0.0, arc[-1], n)
    return np.stack([np.interp(s, arc, path[:, k]) for k in range(3)], axis=1)
