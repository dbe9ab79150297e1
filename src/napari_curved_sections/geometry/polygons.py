"""Closed 2D polygons: validation, signed area, centroid and point-in-polygon.

A polygon is ``(m, 2)`` vertices, first vertex not repeated (a repeated closing vertex is
dropped by :func:`as_polygon`); coordinates are whatever plane it lives in — flat ``(row,
col)`` world units or surface parameters ``(u, v)``. Inside is the even-odd rule.
"""

from __future__ import annotations

import numpy as np

from . import _kernels


def as_polygon(polygon, name: str = "roi", what: str = "(u, v) parameters") -> np.ndarray:
    """``polygon`` as a C-contiguous float64 ``(m, 2)`` array with ``m >= 3``, or
    ``ValueError`` naming ``name``; a repeated closing vertex is dropped."""
    try:
        p = np.asarray(polygon, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (m, 2) polygon of {what}") from None
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise ValueError(
            f"{name} must be an (m, 2) polygon of {what} with m >= 3; got shape {p.shape}"
        )
    if not np.isfinite(p).all():
        raise ValueError(f"{name} contains NaN or inf; give finite vertices")
    if len(p) > 3 and np.array_equal(p[0], p[-1]):
        p = p[:-1]
    return np.ascontiguousarray(p)


def polygon_area(polygon: np.ndarray) -> float:
    """Signed area of a closed polygon ``(m, 2)`` (shoelace; > 0 counter-clockwise in the
    plane's first two axes)."""
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def has_area(polygon: np.ndarray, area: float | None = None) -> bool:
    """Whether the polygon encloses more than rounding (relative to its extent squared)."""
    a = polygon_area(polygon) if area is None else area
    scale = max(float(np.ptp(polygon, axis=0).max()), 1e-300) ** 2
    return abs(a) > 1e-12 * scale


def polygon_centroid(polygon) -> tuple[float, float]:
    """Area centroid of a closed simple polygon ``(m, 2)`` (shoelace formula).

    Raises
    ------
    ValueError
        If the polygon encloses no area.

    Examples
    --------
    >>> polygon_centroid([(0, 0), (2, 0), (2, 1), (0, 1)])
    (1.0, 0.5)
    """
    p = as_polygon(polygon)
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    if not has_area(p, area):
        raise ValueError("the region of interest encloses no area; draw a closed region")
    cx = ((x + xn) * cross).sum() / (6.0 * area)
    cy = ((y + yn) * cross).sum() / (6.0 * area)
    return float(cx), float(cy)


def points_in_polygon(points, polygon) -> np.ndarray:
    """Even-odd rule: which of ``points`` (N, 2) lie inside the closed ``polygon`` (m, 2).

    Examples
    --------
    >>> points_in_polygon([[0.5, 0.5], [2.0, 0.5]], [(0, 0), (1, 0), (1, 1), (0, 1)]).tolist()
    [True, False]
    """
    pts = np.ascontiguousarray(np.reshape(points, (-1, 2)), dtype=np.float64)
    poly = np.ascontiguousarray(polygon, dtype=np.float64)
    out = np.empty(len(pts), dtype=bool)
    _kernels.inside_polygon(pts, poly, out)
    return out
