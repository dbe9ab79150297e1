"""Parallel-plane sections on a sample grid (methods §4.2): the arrays of a flattening.

:func:`parallel_sections` is the part of :func:`flatten_parallel` that the measured plane
search (``optimal_plane(objective="distortion")``) repeats for many plane normals on one
grid: the reference curve, the planes' sections and their flat layout, as ``(na, nb)``
grids — no :class:`FlatMesh` is assembled. See ``parallel.py`` for the method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _kernels

# |N_p × N_0| below this: the plane through the focus is tangent to the surface there.
_TANGENT = 1e-6
# |sin| of the crossing angle between section and reference below this: the plane contains
# the reference curve at the focus, so the sections cannot be laid across it.
_GRAZING = 1e-3


class FocusGrid:
    """Sample grid with lines through the focus (``SurfaceSamples.with_focus``).

    Keeps the grid in both orientations (the ``"v"`` reference marches the transposed
    grid), so repeated sections on one grid copy it once.
    """

    def __init__(self, u, v, points, normals, iu, iv):
        self.u = np.ascontiguousarray(u, dtype=np.float64)
        self.v = np.ascontiguousarray(v, dtype=np.float64)
        self.points = np.ascontiguousarray(points, dtype=np.float64)
        self.normals = normals
        self.iu, self.iv = int(iu), int(iv)
        self._oriented = {}

    @classmethod
    def of(cls, samples, focus) -> FocusGrid:
        return cls(*samples.with_focus(*focus))

    @property
    def n0(self) -> np.ndarray:
        """Unit surface normal at the focus."""
        return self.normals[self.iu, self.iv]

    def oriented(self, flip: bool):
        """``(grid, a params, b params, a0, j0, reference normals)``: curves ``grid[i]``
        run along b; the reference is ``grid[a0]``, the focus at ``j0`` on it."""
        if flip not in self._oriented:
            if flip:
                grid = np.ascontiguousarray(self.points.transpose(1, 0, 2))
                ref_n = self.normals[:, self.iv]
                out = (grid, self.v, self.u, self.iv, self.iu)
            else:
                ref_n = self.normals[self.iu]
                out = (self.points, self.u, self.v, self.iu, self.iv)
            self._oriented[flip] = (*out, np.ascontiguousarray(ref_n, dtype=np.float64))
        return self._oriented[flip]


@dataclass(eq=False)
class Sections:
    """Sections of a flattening on its (possibly transposed) grid, ``(na, nb)`` each.

    ``pts`` (na, nb, 3) the crossing of plane ``j`` with curve ``i``, ``xy`` its flat
    position, ``arc`` its signed arc length from the reference, ``valid`` (uint8) where a
    section reached, ``bout`` its b parameter; curve ``i`` has parameter ``agrid[i]``.
    ``flip``: a is v (the ``"v"`` reference).
    """

    pts: np.ndarray
    xy: np.ndarray
    arc: np.ndarray
    valid: np.ndarray
    bout: np.ndarray
    agrid: np.ndarray
    a0: int
    flip: bool
    reference: str
    crossing_angle: float


def parallel_sections(g: FocusGrid, n_p: np.ndarray, reference: str = "auto") -> Sections:
    """Sections of the planes with unit normal ``n_p`` on ``g`` and their flat layout.

    Raises
    ------
    ValueError
        A plane tangent to the surface at the focus or containing the reference curve
        there; a bad ``reference``; a reference with fewer than 2 samples.
    """
    n0 = g.n0
    n_p = np.ascontiguousarray(n_p, dtype=np.float64)
    (px, py, pz), (nx, ny, nz) = n_p.tolist(), n0.tolist()
    if math.hypot(py * nz - pz * ny, pz * nx - px * nz, px * ny - py * nx) < _TANGENT:
        raise ValueError(
            "the plane through the focus is tangent to the surface there (N_p is parallel "
            "to the surface normal); choose another plane normal or angle, or move the focus"
        )
    if reference not in ("auto", "u", "v"):
        raise ValueError(f'reference must be "auto", "u" or "v", got {reference!r}')
    if reference == "auto":
        reference = "u" if _alignment(g.points, 1, n_p) >= _alignment(g.points, 0, n_p) else "v"

    flip = reference == "v"
    grid, agrid, bgrid, a0, j0, ref_normals = g.oriented(flip)
    if grid.shape[1] < 2:
        raise ValueError("the reference curve needs at least 2 samples; use a smaller step")
    # the reference by curve flattening; the tangent plane at the focus → flat plane by the
    # rotation taking the reference's central chord at the focus (its tangent to second
    # order; one-sided at an end) to its flat image — the in and out chords map exactly,
    # their turning angle being preserved; the sections by plane marching, laid out along
    # parallel lines
    frame = np.empty(3)
    pts, bout, valid, xy, arc = _kernels.lay_sections(
        grid, bgrid, ref_normals, a0, j0, n_p, n0, flip, _GRAZING, frame
    )
    if frame[0] == 1:
        raise ValueError(
            "the reference curve runs along the surface normal at the focus; move the focus"
        )
    cos_c, sin_c = frame[1], frame[2]
    if frame[0] == 2:
        raise ValueError(
            "the plane through the focus (nearly) contains the reference curve, so sections "
            "cannot be laid across it; choose another plane normal or angle"
        )
    return Sections(
        pts=pts,
        xy=xy,
        arc=arc,
        valid=valid,
        bout=bout,
        agrid=agrid,
        a0=a0,
        flip=flip,
        reference=reference,
        crossing_angle=math.degrees(math.atan2(abs(sin_c), cos_c)),
    )


def _alignment(points: np.ndarray, axis: int, n_p: np.ndarray) -> float:
    """Mean ``|cos|`` between the chords along ``axis`` of the grid and ``n_p``."""
    # a strided subset of a few hundred chords estimates the mean well at a fraction of the cost
    s0, s1 = (max(n // 16, 1) for n in points.shape[:2])
    return _kernels.chord_alignment(points, axis, n_p, s0, s1)
