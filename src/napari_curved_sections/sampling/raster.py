"""Rasterize a flat mesh onto a pixel grid: triangle id and barycentric attributes per pixel.

Flat coordinates are ``(row, col)`` = ``(y, x)`` of the flat image, world units (the
flatten package's ``FlatMesh.xy`` convention). Pixel ``(r, c)`` has its centre at
``origin + (r, c) * pixel_size``; by default ``origin`` is the mesh's lower bound plus half
a pixel and the grid just covers the mesh. A pixel belongs to the triangle containing its
centre; centres on a shared edge or vertex go to exactly one triangle (see
:func:`._kernels.rasterize` for the fill rule), so a mesh's pixel count × pixel area equals
its area up to a pixel row along the boundary. Coverage is decided with exact integer
arithmetic on vertices snapped to a subpixel grid (about 2**-20 pixel for a 1000-pixel
image), so the partition holds for any input, including vertices exactly on pixel
centres; the barycentric weights are computed in floating point from the unsnapped
vertices.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

import numpy as np

from .._budget import check_output_size
from .._validation import as_faces, as_positive, as_vertex_array, check_finite
from . import _kernels

#: Bytes per pixel of a raster with normals (face int32, xyz, uv, normals float64).
RASTER_BYTES_PER_PIXEL = 4 + 24 + 16 + 24


@dataclass(eq=False)
class Raster:
    """Per-pixel result of :func:`rasterize`.

    Attributes
    ----------
    face : ndarray of int32, shape (H, W)
        Triangle id per pixel, -1 outside the mesh.
    xyz : ndarray, shape (H, W, 3)
        Barycentric 3D position of each pixel centre (NaN outside).
    uv : ndarray, shape (H, W, 2)
        Barycentric surface parameters (NaN outside).
    normals : ndarray, shape (H, W, 3) or None
        Unit normal per pixel (NaN outside), when requested.
    origin : ndarray, shape (2,)
        Flat ``(row, col)`` position of pixel (0, 0)'s centre.
    pixel_size : float
        World units per pixel.
    """

    face: np.ndarray
    xyz: np.ndarray
    uv: np.ndarray
    normals: np.ndarray | None
    origin: np.ndarray
    pixel_size: float


def grid_for(xy: np.ndarray, pixel_size: float) -> tuple[np.ndarray, tuple[int, int]]:
    """``(origin (2,), (H, W))`` of the pixel grid covering flat points ``xy`` (V, 2)."""
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    h, w = (max(1, math.ceil((b - a) / pixel_size - 1e-9)) for a, b in zip(lo, hi, strict=True))
    return lo + 0.5 * pixel_size, (h, w)


def face_normals(xy: np.ndarray, xyz: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit 3D normal per face ``(F, 3)``, oriented by the flat triangle's orientation.

    ``n = (B - A) × (C - A)`` (``np.cross`` on the ``(z, y, x)`` arrays) for triangles whose
    flat signed area is positive, its negation otherwise, so every normal points to the same
    side of the surface as seen from the flat view. Degenerate faces get NaN.
    """
    a, b, c = (xyz[faces[:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    fa, fb, fc = (xy[faces[:, i]] for i in range(3))
    signed = (fb[:, 0] - fa[:, 0]) * (fc[:, 1] - fa[:, 1]) - (fb[:, 1] - fa[:, 1]) * (
        fc[:, 0] - fa[:, 0]
    )
    n *= np.where(signed < 0, -1.0, 1.0)[:, None]
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norm > 0, n / norm, np.nan)


def _integer_grid(xy, origin, ps, h, w) -> tuple[np.ndarray, int]:
    """Vertex positions as int64 in units of ``1 / unit`` pixel from ``origin``.

    ``unit`` is the largest power of two keeping every coordinate below 2**30 (so exact
    int64 edge functions cannot overflow): about 2**20 subpixel steps for a 1000-pixel
    image. Vertices move by at most half a step; coverage is then decided exactly.
    """
    px = (xy - origin) / ps
    extent = max(float(np.abs(px).max(initial=0.0)), float(h), float(w)) + 2.0
    bits = math.floor(math.log2(2.0**30 / extent))
    if bits < 0:
        raise ValueError(
            f"the flat mesh spans {extent:.3g} pixels, too many to rasterize; use a larger "
            "pixel_size"
        )
    unit = 1 << bits
    return np.rint(px * unit).astype(np.int64), unit


def rasterize(
    xy,
    faces,
    pixel_size: float,
    *,
    xyz=None,
    uv=None,
    normals=None,
    origin=None,
    shape=None,
) -> Raster:
    """Rasterize flat triangles; interpolate 3D positions, (u, v) and normals per pixel.

    Parameters
    ----------
    xy : array-like, shape (V, 2)
        Flat vertex positions ``(row, col)``, world units.
    faces : array-like of int, shape (F, 3)
    pixel_size : float
        World units per pixel (> 0).
    xyz : array-like, shape (V, 3), optional
        3D vertex positions (default zeros).
    uv : array-like, shape (V, 2), optional
        Surface parameters per vertex (default zeros).
    normals : {None, "face"} or array-like (V, 3)
        None: no normals; "face": :func:`face_normals`; an array: per-vertex normals,
        interpolated and renormalized.
    origin : (2,) float, optional
        Centre of pixel (0, 0); default from :func:`grid_for`.
    shape : (int, int), optional
        Grid ``(H, W)``; default from :func:`grid_for`.

    Returns
    -------
    Raster
    """
    xy, faces, xyz, uv, origin, (h, w), ps = _checked(
        xy, faces, xyz, uv, origin, shape, pixel_size
    )
    face = np.full((h, w), -1, np.int32)
    xyz_out = np.full((h, w, 3), np.nan)
    uv_out = np.full((h, w, 2), np.nan)
    if normals is None:
        mode, nrm, nrm_out = 0, np.zeros((1, 3)), np.zeros((1, 1, 3))
    else:
        if isinstance(normals, str):
            if normals != "face":
                raise ValueError(
                    f'normals must be None, "face" or a (V, 3) array, got {normals!r}'
                )
            mode, nrm = 1, face_normals(xy, xyz, faces)
        else:
            mode, nrm = 2, as_vertex_array(normals, len(xy), 3, "normals")
        nrm_out = np.full((h, w, 3), np.nan)
    q, unit = _integer_grid(xy, origin, ps, h, w)
    _kernels.rasterize(
        xy,
        q,
        unit,
        faces,
        origin,
        ps,
        xyz,
        uv,
        nrm,
        mode,
        face,
        xyz_out,
        uv_out,
        nrm_out,
    )
    return Raster(face, xyz_out, uv_out, nrm_out if mode else None, origin, ps)


def _checked(xy, faces, xyz, uv, origin, shape, pixel_size):
    """Validate :func:`rasterize`'s arrays at the kernel boundary (lengths and indices)."""
    ps = as_positive(pixel_size, "pixel_size")
    if np.iscomplexobj(xy):
        raise ValueError("xy must be real numbers, got a complex array")
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) == 0:
        raise ValueError(f"xy must have shape (V, 2) with V > 0, got {xy.shape}")
    check_finite(xy, "xy")
    n_v = len(xy)
    faces = as_faces(faces, n_v)
    xyz = np.zeros((n_v, 3)) if xyz is None else as_vertex_array(xyz, n_v, 3, "xyz")
    uv = np.zeros((n_v, 2)) if uv is None else as_vertex_array(uv, n_v, 2, "uv")
    g_origin, g_shape = grid_for(xy, ps)
    if origin is None:
        origin = g_origin
    else:
        origin = np.asarray(origin, dtype=np.float64)
        if origin.shape != (2,) or not np.isfinite(origin).all():
            raise ValueError(f"origin must be 2 finite numbers (row, col), got {origin!r}")
    if shape is None:
        h, w = g_shape
    else:
        try:
            h, w = (operator.index(v) for v in shape)
        except (TypeError, ValueError):
            raise ValueError(f"shape must be 2 integers (H, W), got {shape!r}") from None
        if h < 1 or w < 1:
            raise ValueError(f"shape must be positive (H, W), got {shape!r}")
    check_output_size(h * w * RASTER_BYTES_PER_PIXEL, "pixel_size", ps, "the raster")
    return xy, faces, xyz, uv, origin, (int(h), int(w)), ps
