"""Marker curves: C² natural cubic splines through control points (methods §1).

Points are ``(n, 3)`` world coordinates in napari order ``(z, y, x)``. The spline is
parameterized by cumulative chord length ``u`` (``knots``); the public parameter is the
normalized ``t = u / knots[-1]`` in ``[0, 1]``.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
from scipy.interpolate import CubicSpline

from .._budget import check_output_size
from .._validation import as_points, in_range

# Gauss-Legendre nodes for arc length (|α'| of a cubic is smooth except at cusps).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_SUB = 16
# spline pieces integrated per vectorized block; intervals per side of a cusp
_PIECES_PER_BLOCK = 4096
#: Bytes one adaptive polyline sample costs while it is refined (t, points, midpoints,
#: distances and the sorted copy).
POLYLINE_BYTES_PER_SAMPLE = 160
_GRADED = 16


class Polyline(NamedTuple):
    """Adaptive samples of a curve: parameters ``t`` (m,) and ``points`` (m, 3)."""

    t: np.ndarray
    points: np.ndarray


class MarkerCurve:
    """Interpolating C² cubic spline through ordered control points.

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Control points in world coordinates ``(z, y, x)``, ``n >= 2``, in curve order.
    merge_duplicates : bool, default False
        Consecutive identical points make a zero chord, which chord-length
        parameterization cannot represent. By default they are an error; with ``True``
        they are merged and a ``UserWarning`` says so (useful for a GUI where a
        double click adds the same point twice).

    Attributes
    ----------
    points : ndarray, shape (n, 3)
        The control points (after merging, if requested).
    knots : ndarray, shape (n,)
        Cumulative chord lengths, ``knots[0] == 0``.
    length : float
        Arc length of the spline (world units).

    Notes
    -----
    Identical to ``scipy.interpolate.CubicSpline(knots, points, bc_type="natural")``, which
    it wraps; two points give the straight segment.

    Examples
    --------
    >>> c = MarkerCurve([[0, 0, 0], [0, 1, 1], [0, 0, 2]])
    >>> c(np.array([0.0, 1.0])).round(6).tolist()
    [[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]]
    """

    def __init__(self, points, *, merge_duplicates: bool = False):
        pts = as_points(points, "points", min_count=2)
        chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        scale = max(float(np.abs(pts).max()), 1.0)
        zero = chords <= 1e-12 * scale
        if zero.any():
            first = int(np.flatnonzero(zero)[0])
            if not merge_duplicates:
                raise ValueError(
                    f"points {first} and {first + 1} coincide (a zero-length chord); remove "
                    "the duplicate or pass merge_duplicates=True"
                )
            warnings.warn(
                f"merged {int(zero.sum())} duplicate consecutive marker point(s)",
                UserWarning,
                stacklevel=2,
            )
            pts = pts[np.concatenate([[True], ~zero])]
            if len(pts) < 2:
                raise ValueError("all marker points coincide; place at least 2 distinct points")
            chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        self.points = pts
        self.knots = np.concatenate([[0.0], np.cumsum(chords)])
        self._spline = CubicSpline(self.knots, pts, bc_type="natural")
        self.length = self._arc_length()

    def __repr__(self) -> str:
        return f"MarkerCurve(n_points={len(self.points)}, length={self.length:.4g})"

    def __len__(self) -> int:
        return len(self.points)

    def __call__(self, t) -> np.ndarray:
        """Evaluate at normalized chord parameters ``t`` in ``[0, 1]`` (any shape) -> (..., 3)."""
        t = in_range(t, 0.0, 1.0, "t")
        return self._spline(t * self.knots[-1])

    def derivative(self, t, nu: int = 1) -> np.ndarray:
        """Derivative of order ``nu`` (1 or 2) with respect to ``t`` -> (..., 3)."""
        if nu not in (1, 2):
            raise ValueError(f"nu must be 1 or 2, got {nu!r}")
        t = in_range(t, 0.0, 1.0, "t")
        return self._spline(t * self.knots[-1], nu) * self.knots[-1] ** nu

    def at_chord(self, u, nu: int = 0) -> np.ndarray:
        """The spline or its ``nu``-th derivative (0–3) at chord parameters ``u`` -> (..., 3).

        ``u = t · knots[-1]`` in ``[0, knots[-1]]`` (world units of chord length), not
        range-checked: the unchecked fast path for arc-length tables and frames
        (:mod:`napari_curved_sections.geometry.arclength`), which evaluate it millions of
        times. Derivatives are with respect to ``u``.
        """
        return self._spline(u, nu)

    def reversed(self) -> MarkerCurve:
        """The same curve traversed backwards (same shape: chord lengths are symmetric)."""
        return MarkerCurve(self.points[::-1])

    def polyline(self, max_height: float, *, max_depth: int = 20) -> Polyline:
        """Adaptive samples whose consecutive triples have triangle height < ``max_height``.

        Starting from the control points, every interval whose midpoint lies farther than
        ``max_height`` from its chord is bisected, until the triangle of every three
        consecutive samples has its height (distance of the middle sample from the line
        through its neighbours) below ``max_height`` — faithful at the data's resolution
        (pass the voxel size), no finer (methods §1).

        Parameters
        ----------
        max_height : float
            Tolerance in world units, > 0.
        max_depth : int
            Bisection limit per control interval (2**max_depth pieces at most).

        Returns
        -------
        Polyline
            ``t`` (m,) increasing in [0, 1] and ``points`` (m, 3).
        """
        if not (np.isfinite(max_height) and max_height > 0):
            raise ValueError(f"max_height must be a finite number > 0, got {max_height!r}")
        t = self.knots / self.knots[-1]
        for _ in range(max_depth):
            mid = 0.5 * (t[:-1] + t[1:])
            p, pm = self(t), self(mid)
            split = _segment_distance(pm, p[:-1], p[1:]) >= max_height
            # the triple test of methods §1 on the current samples
            if len(t) >= 3:
                h = _segment_distance(p[1:-1], p[:-2], p[2:], line=True)
                bad = np.flatnonzero(h >= max_height)
                split[bad] = True
                split[bad + 1] = True
            if not split.any():
                break
            # each level may double the samples: estimated before the next is allocated
            check_output_size(
                float(len(t) + int(split.sum())) * POLYLINE_BYTES_PER_SAMPLE,
                "max_height",
                float(max_height),
                "the polyline",
                exponent=-0.5,
            )
            t = np.sort(np.concatenate([t, mid[split]]))
        return Polyline(t, self(t))

    def _arc_length(self) -> float:
        # composite Gauss-Legendre on each piece's own polynomial (local parameter, so
        # long curves lose no precision), in blocks of pieces: bounded time and memory
        coef, h = self._spline.c, np.diff(self.knots)
        frac = ((np.arange(_SUB)[:, None] + 0.5 + 0.5 * _GL_X) / _SUB).ravel()
        weights = np.tile(_GL_W, _SUB) / (2 * _SUB)
        total = 0.0
        for lo in range(0, len(h), _PIECES_PER_BLOCK):
            c, hb = coef[:, lo : lo + _PIECES_PER_BLOCK], h[lo : lo + _PIECES_PER_BLOCK]
            speed = _speed(c, frac[None, :] * hb[:, None])
            pieces = hb * (speed @ weights)
            # a cusp (speed through 0, the curve doubling back) makes |α'| kinked, which
            # Gauss-Legendre integrates poorly: integrate on a mesh graded to the kink
            cusp = np.flatnonzero(speed.min(axis=1) < 0.05 * speed.max(axis=1))
            if len(cusp):
                first = frac[np.argmin(speed[cusp], axis=1)] * hb[cusp]
                pieces[cusp] = _graded(c[:, cusp], hb[cusp], first)
            total += float(pieces.sum())
        return total


def _speed(c, s):
    """|α'| at local parameters ``s`` (P, m) of pieces with coefficients ``c`` (4, P, 3)."""
    c0, c1, c2 = (c[k][:, None, :] for k in range(3))
    s = s[..., None]
    d = (3.0 * c0 * s + 2.0 * c1) * s + c2
    return np.sqrt(np.einsum("...i,...i", d, d))


def _graded(c, h, s0) -> np.ndarray:
    """∫|α'| over pieces (4, P, 3) of lengths ``h`` holding a cusp near ``s0``.

    The slowest point ``m`` (Newton on d|α'|²/ds = 2 α'·α'' from ``s0``) splits the piece;
    each side is cut into intervals halving ``_GRADED`` times towards both of its ends
    (``m`` and the piece end, where a zigzag's other slow point sits), so a kink of |α'|
    lies on an interval end and every interval is smooth relative to its size (8-node
    Gauss-Legendre converges): fixed work per piece, vectorized.
    """
    c0, c1, c2 = c[0], c[1], c[2]
    m = s0
    for _ in range(8):
        sm = m[:, None]
        d1 = (3.0 * c0 * sm + 2.0 * c1) * sm + c2
        d2 = 6.0 * c0 * sm + 2.0 * c1
        g, dg = (d1 * d2).sum(-1), (d2 * d2 + d1 * 6.0 * c0).sum(-1)
        step = np.divide(g, dg, out=np.zeros_like(g), where=dg > 0)
        m = np.clip(m - step, 0.0, h)
    half_grade = np.concatenate([[0.0], 2.0 ** -np.arange(_GRADED, 0, -1)])  # 0 ... 1/2
    unit = np.concatenate([half_grade, 1.0 - half_grade[-2::-1]])  # 0 ... 1, both ends
    left = m[:, None] * unit
    right = m[:, None] + (h - m)[:, None] * unit[1:]
    ends = np.concatenate([left, right], axis=1)  # 0 ... m ... h
    a, b = ends[:, :-1], ends[:, 1:]
    half = 0.5 * (b - a)
    nodes = (0.5 * (a + b))[..., None] + half[..., None] * _GL_X  # (P, I, 8)
    speed = _speed(c, nodes.reshape(len(h), -1)).reshape(nodes.shape)
    return (half * (speed @ _GL_W)).sum(axis=1)


def _segment_distance(p, a, b, *, line: bool = False) -> np.ndarray:
    """Distance from ``p`` to segment ``ab`` (or to the infinite line when ``line``)."""
    ab = b - a
    ap = p - a
    denom = np.einsum("...i,...i", ab, ab)
    s = np.where(denom > 0, np.einsum("...i,...i", ap, ab) / np.where(denom > 0, denom, 1), 0)
    if not line:
        s = np.clip(s, 0.0, 1.0)
    return np.linalg.norm(ap - s[..., None] * ab, axis=-1)
