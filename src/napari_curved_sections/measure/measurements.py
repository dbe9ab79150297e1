"""Measurements on a flat view, reported in 3D (methods §6).

The flat mesh maps every flat triangle affinely onto its 3D triangle, so the 3D image of
a flat polyline is piecewise linear: its length is the sum, over the pieces of each
segment inside each triangle, of ``|J_f d|`` times the piece's parameter length, with
``J_f`` the face's flat → 3D Jacobian. Likewise an enclosed flat region's 3D area is the
sum over faces of (flat area of region ∩ face) × (3D area / flat area of the face).
Both are exact on the mesh — no sampling step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..flatten.flatmesh import FlatMesh
from ._kernels import polygon_triangle_areas, segment_face_intervals

# A measurement may leave the flat mesh by this fraction of its length/area (rounding on
# the boundary) before it is refused.
_OUTSIDE_TOLERANCE = 1e-6


class MeasurementError(ValueError):
    """A measurement that cannot be made on this flat view (outside it, degenerate)."""


@dataclass(frozen=True)
class LengthMeasurement:
    """Length of a flat polyline and of its 3D image (world units)."""

    length_3d: float
    length_flat: float
    segments_3d: np.ndarray  # (m-1,) 3D length of each flat segment


@dataclass(frozen=True)
class AreaMeasurement:
    """Area of a closed flat region and of its 3D image on the surface (world units²)."""

    area_3d: float
    area_flat: float


def _jacobians(flat: FlatMesh) -> np.ndarray:
    """Flat → 3D Jacobian of each face, (F, 3, 2); zero for degenerate flat faces."""
    f = flat.faces
    x0, x1, x2 = (flat.xy[f[:, i]] for i in range(3))
    p0, p1, p2 = (flat.xyz[f[:, i]] for i in range(3))
    e2 = np.stack([x1 - x0, x2 - x0], axis=-1)
    e3 = np.stack([p1 - p0, p2 - p0], axis=-1)
    det = np.linalg.det(e2)
    ok = np.abs(det) > 1e-300
    inv = np.zeros_like(e2)
    inv[ok] = np.linalg.inv(e2[ok])
    return e3 @ inv


def _cache(flat: FlatMesh) -> dict:
    cache = flat.__dict__.setdefault("_measure_cache", {})
    if not cache:
        tri = flat.xy[flat.faces]  # (F, 3, 2)
        cache["tri"] = np.ascontiguousarray(tri)
        cache["lo"], cache["hi"] = tri.min(axis=1), tri.max(axis=1)
        cache["jac"] = _jacobians(flat)
        cache["ratio"] = flat.areas_3d() / np.maximum(np.abs(flat.signed_areas()), 1e-300)
    return cache


def _as_xy(points, name: str, min_count: int) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise MeasurementError(f"{name} must be (m, 2) flat coordinates, got shape {pts.shape}")
    if len(pts) < min_count:
        raise MeasurementError(f"{name} needs at least {min_count} points, got {len(pts)}")
    if not np.isfinite(pts).all():
        raise MeasurementError(f"{name} contains NaN or inf")
    return pts


def polyline_length(flat: FlatMesh, points_xy, *, closed: bool = False) -> LengthMeasurement:
    """Length of the 3D image of a polyline drawn on the flat view.

    Parameters
    ----------
    flat : FlatMesh
    points_xy : array_like, shape (m, 2)
        Polyline vertices in flat coordinates (world units), m >= 2.
    closed : bool
        Also measure the closing segment back to the first point.

    Returns
    -------
    LengthMeasurement
        ``length_3d`` (on the surface mesh), ``length_flat`` and per-segment 3D lengths.

    Raises
    ------
    MeasurementError
        If a part of the polyline lies outside the flat mesh, or the input is malformed.
    """
    pts = _as_xy(points_xy, "points_xy", 2)
    if closed:
        pts = np.concatenate([pts, pts[:1]])
    c = _cache(flat)
    seg3d = np.zeros(len(pts) - 1)
    for i in range(len(pts) - 1):
        a, b = pts[i], pts[i + 1]
        d = b - a
        flat_len = float(np.hypot(*d))
        if flat_len == 0:
            continue
        cand = np.flatnonzero(
            np.all(c["lo"] <= np.maximum(a, b) + 1e-12, axis=1)
            & np.all(c["hi"] >= np.minimum(a, b) - 1e-12, axis=1)
        )
        iv = np.empty((len(cand), 2))
        segment_face_intervals(a, b, c["tri"][cand], iv)
        span = np.maximum(iv[:, 1] - iv[:, 0], 0.0)
        covered = span.sum()
        if covered < 1 - _OUTSIDE_TOLERANCE:
            raise MeasurementError(
                f"segment {i} leaves the flattened surface ({100 * (1 - covered):.1f}% of it "
                "is outside); keep the measurement inside the flat view"
            )
        stretch = np.linalg.norm(c["jac"][cand] @ d, axis=1)  # |J_f d|
        seg3d[i] = float((stretch * span).sum() / covered)  # /covered: shared edges
    return LengthMeasurement(
        length_3d=float(seg3d.sum()),
        length_flat=float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()),
        segments_3d=seg3d,
    )


def enclosed_area(flat: FlatMesh, polygon_xy) -> AreaMeasurement:
    """3D surface area enclosed by a closed polygon drawn on the flat view.

    Parameters
    ----------
    flat : FlatMesh
    polygon_xy : array_like, shape (m, 2)
        Closed polygon in flat coordinates (first vertex not repeated), m >= 3; it may be
        non-convex but must not self-intersect.

    Returns
    -------
    AreaMeasurement

    Raises
    ------
    MeasurementError
        If the polygon has no area, or part of it lies outside the flat mesh.
    """
    poly = _as_xy(polygon_xy, "polygon_xy", 3)
    if np.allclose(poly[0], poly[-1]) and len(poly) > 3:
        poly = poly[:-1]
    x, y = poly[:, 0], poly[:, 1]
    area_flat = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    scale = max(float(np.ptp(poly, axis=0).max()), 1e-300)
    if area_flat <= 1e-12 * scale * scale:
        raise MeasurementError("the shape encloses no area; draw a closed shape with an inside")
    c = _cache(flat)
    cand = np.flatnonzero(
        np.all(c["lo"] <= poly.max(axis=0), axis=1) & np.all(c["hi"] >= poly.min(axis=0), axis=1)
    )
    parts = np.empty(len(cand))
    polygon_triangle_areas(np.ascontiguousarray(poly), c["tri"][cand], parts)
    inside = parts.sum()
    if inside < area_flat * (1 - 1e-6) - 1e-12 * scale * scale:
        raise MeasurementError(
            f"{100 * (1 - inside / area_flat):.1f}% of the shape lies outside the flattened "
            "surface; keep the shape inside the flat view"
        )
    return AreaMeasurement(area_3d=float((parts * c["ratio"][cand]).sum()), area_flat=area_flat)


def distance_from_focus(flat: FlatMesh, point_xy) -> float:
    """Flat distance of a point from the focus (radial planes: the on-surface distance
    along the radial line through it; a circle of this radius around the focus)."""
    if flat.focus_xy is None:
        raise MeasurementError(f"this flat view ({flat.method or 'unknown'}) has no focus")
    p = _as_xy(np.atleast_2d(point_xy), "point_xy", 1)[0]
    return float(np.hypot(*(p - np.asarray(flat.focus_xy, float))))
