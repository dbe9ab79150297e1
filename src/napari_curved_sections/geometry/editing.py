"""Curve-editing geometry behind the marker-curve layers (pure numpy).

Where a clicked point joins an ordered curve, and where a curve crosses a slice plane.
Points are ``(..., 3)`` world ``(z, y, x)``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["insertion_index", "slice_crossings"]


def insertion_index(points, new) -> int:
    """Index at which to insert ``new`` into the ordered ``points`` so the polyline grows least.

    Parameters
    ----------
    points : array_like, shape (n, 3)
        The existing control points, in order.
    new : array_like, shape (3,)

    Returns
    -------
    int
        ``0`` (before the first), ``n`` (after the last) or ``i`` in ``1..n-1`` (between
        ``points[i-1]`` and ``points[i]``).

    Examples
    --------
    >>> insertion_index([[0, 0, 0], [0, 0, 10]], [0, 1, 5])
    1
    >>> insertion_index([[0, 0, 0], [0, 0, 10]], [0, 0, 12])
    2
    """
    pts = np.asarray(points, dtype=float)
    p = np.asarray(new, dtype=float)
    if len(pts) == 0:
        return 0
    d = np.linalg.norm(pts - p, axis=1)
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    costs = np.concatenate([[d[0]], d[:-1] + d[1:] - chords, [d[-1]]])
    return int(np.argmin(costs))


def slice_crossings(polyline, axis: int, value: float) -> np.ndarray:
    """Points where a polyline crosses the plane ``x[axis] == value``.

    Parameters
    ----------
    polyline : array_like, shape (m, 3)
    axis : int
    value : float

    Returns
    -------
    ndarray, shape (k, 3)
        Crossings by linear interpolation along each crossing segment (a vertex exactly on
        the plane counts once; segments lying in the plane are not crossings — their
        control points are visible on the slice anyway).
    """
    p = np.asarray(polyline, dtype=float)
    if len(p) < 2:
        return np.zeros((0, 3))
    s = p[:, axis] - value
    a, b = s[:-1], s[1:]
    hit = ((a <= 0) & (b > 0)) | ((a >= 0) & (b < 0))
    i = np.flatnonzero(hit)
    w = a[i] / np.where(a[i] - b[i] == 0, 1.0, a[i] - b[i])
    out = p[i] + w[:, None] * (p[i + 1] - p[i])
    if s[-1] == 0 and s[-2] != 0:  # ends on the plane (a curve lying in it is not marked)
        out = np.vstack([out, p[-1:]])
    out[:, axis] = value
    return out
