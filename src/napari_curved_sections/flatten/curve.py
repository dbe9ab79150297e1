"""Curve flattening with arc length and geodesic curvature preservation (methods §4.1).

Bennis et al. (thesis §4.4.2): a surface polyline ``M_0..M_n`` maps to a plane polyline
``P_0..P_n`` with ``|P_{j-1}P_j| = |M_{j-1}M_j|`` and, at every ``P_{j-1}``, the signed
turning angle of the surface curve measured in the tangent plane at ``M_{j-1}`` (sign from
the surface normal). A geodesic has zero turning angles and maps to a straight line.
Flat coordinates are ``(..., 2)``; turning counter-clockwise in the flat plane corresponds
to turning counter-clockwise about the surface normal.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_points
from . import _kernels


def flatten_curve(points, normals, *, start=(0.0, 0.0), direction=(1.0, 0.0)) -> np.ndarray:
    """Map a surface polyline onto the plane keeping lengths and geodesic curvature.

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Polyline samples on the surface, world ``(z, y, x)``, ``n >= 1``.
    normals : array_like, shape (n, 3)
        Surface normals at the samples (any non-zero length; normalized here).
    start : (float, float), default (0, 0)
        Flat position of ``points[0]``.
    direction : (float, float), default (1, 0)
        Flat direction of the first segment (any non-zero length).

    Returns
    -------
    ndarray, shape (n, 2)
        Flat polyline: every segment keeps its 3D length, every vertex its turning angle
        in the surface's tangent plane.

    Raises
    ------
    ValueError
        On shapes that do not match, non-finite values or zero normals/direction.

    Examples
    --------
    A great circle is a geodesic of the sphere, so it flattens to a straight line:

    >>> t = np.linspace(0, 1, 5)
    >>> p = np.stack([np.zeros_like(t), np.sin(t), np.cos(t)], 1)
    >>> flatten_curve(p, p).round(6)[:, 1].tolist()
    [0.0, 0.0, 0.0, 0.0, 0.0]
    """
    pts = as_points(points, "points", min_count=1)
    nrm = as_points(normals, "normals", min_count=1)
    if nrm.shape != pts.shape:
        raise ValueError(
            f"normals must have the shape of points {pts.shape}, got {nrm.shape}; give one "
            "normal per sample"
        )
    size = np.linalg.norm(nrm, axis=1)
    if (size == 0).any():
        k = int(np.flatnonzero(size == 0)[0])
        raise ValueError(f"normals[{k}] is zero; give the surface normal at every sample")
    nrm = nrm / size[:, None]
    start = _pair(start, "start")
    d = _pair(direction, "direction")
    if np.hypot(*d) == 0:
        raise ValueError("direction must be a non-zero 2D vector")
    out = np.empty((len(pts), 2))
    din = pts[1] - pts[0] if len(pts) > 1 else np.zeros(3)
    _kernels.flatten_polyline(
        pts, nrm, float(start[0]), float(start[1]), float(np.arctan2(d[1], d[0])), din, out
    )
    return out


def _pair(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (2,) or not np.isfinite(arr).all():
        raise ValueError(f"{name} must be two finite numbers, got {value!r}")
    return arr
