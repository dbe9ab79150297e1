"""Region of interest for optimal parallel-planes flattening (methods §4.6, thesis §7.4.3).

A closed curve drawn on the flat view → :func:`roi_to_uv` (flat → surface parameters
through the flat mesh) → :func:`flatten_roi`: the focus at the polygon's ``(u, v)`` area
centroid, the plane of least measured distortion over the faces inside the polygon (or
the thesis's heuristic from the samples inside), and a re-flattening.
:func:`roi_face_mask` selects the faces inside, for ``distortion(flat).region(mask)``
(mean ``D`` inside the ROI before and after).
"""

from __future__ import annotations

import numpy as np

from ..geometry.polygons import as_polygon, points_in_polygon
from .flatmesh import FlatMesh
from .optimal import optimal_plane
from .parallel import flatten_parallel
from .samples import as_samples

# Flat polygon edges are subdivided to about this many points over the perimeter, so the
# (u, v) image of a straight flat edge (a curve in general) is followed closely.
_DENSIFY = 256


def roi_to_uv(flat: FlatMesh, polygon_xy, *, n_points: int = _DENSIFY) -> np.ndarray:
    """Map a closed polygon drawn on a flat view into surface parameters.

    Parameters
    ----------
    flat : FlatMesh
        The flat mesh the polygon was drawn on.
    polygon_xy : array_like, shape (m, 2)
        Closed polygon in the flat mesh's ``xy`` (world units), ``m >= 3``.
    n_points : int, default 256
        The polygon is resampled to about this many points along its perimeter first.

    Returns
    -------
    ndarray, shape (k, 2)
        The ``(u, v)`` polygon (points off the flat mesh are left out).

    Raises
    ------
    ValueError
        If the polygon is malformed, or fewer than 3 of its points lie on the mesh.
    """
    if not isinstance(flat, FlatMesh):
        raise ValueError(f"flat must be a FlatMesh, got {type(flat).__name__}")
    poly = as_polygon(polygon_xy)
    closed = np.vstack([poly, poly[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    total = float(seg.sum())
    if total <= 0:
        raise ValueError("the ROI polygon has no extent; draw a closed region")
    n = max(int(n_points), len(poly))
    pieces = []
    for k in range(len(poly)):
        m = max(int(np.ceil(n * seg[k] / total)), 1)
        s = np.arange(m)[:, None] / m
        pieces.append(closed[k] + s * (closed[k + 1] - closed[k]))
    dense = np.vstack(pieces)
    uv, inside = flat.to_uv(dense)
    if inside.sum() < 3:
        raise ValueError(
            "fewer than 3 points of the ROI polygon lie on the flat surface; draw the region "
            "over the flattened surface"
        )
    return uv[inside]


def roi_face_mask(flat: FlatMesh, roi_uv) -> np.ndarray:
    """Faces of ``flat`` whose ``(u, v)`` centroid lies inside the polygon ``roi_uv``.

    Returns
    -------
    ndarray of bool, shape (F,)
    """
    poly = as_polygon(roi_uv)
    return points_in_polygon(flat.uv[flat.faces].mean(axis=1), poly)


def flatten_roi(
    surface,
    roi,
    *,
    angle: float = 0.0,
    weighted: bool = True,
    steps=None,
    objective: str = "distortion",
) -> FlatMesh:
    """Optimal parallel-planes flattening for a region of interest.

    Parameters
    ----------
    surface : Surface or SurfaceSamples
    roi : array_like, shape (m, 2)
        Closed polygon in ``(u, v)`` (e.g. from :func:`roi_to_uv`).
    angle : float, default 0
        Degrees, turns the ROI's ``N_p`` about its ``u_3`` (see :meth:`OptimalPlane.rotated`).
    weighted : bool, default True
        Curvedness weights in the heuristic (the search's seed).
    steps : (float, float), optional
        As for :func:`flatten_parallel`.
    objective : {"distortion", "curvedness"}, default "distortion"
        As for :func:`optimal_plane`: the least mean D over the ROI's faces (so the ROI's
        mean D is never above what the heuristic's plane gives it), or the heuristic.

    Returns
    -------
    FlatMesh
        As :func:`flatten_parallel`, focused at the ROI's ``(u, v)`` centroid, with
        ``info["plane"]`` the ROI's :class:`OptimalPlane` and ``info["roi"]`` the polygon.
    """
    samples = as_samples(surface, steps)
    plane = optimal_plane(samples, objective=objective, roi=roi, weighted=weighted)
    flat = flatten_parallel(samples, plane.focus, normal=plane, angle=angle)
    flat.info["roi"] = plane.roi
    return flat
