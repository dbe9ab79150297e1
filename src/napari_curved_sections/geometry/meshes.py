"""Surfaces from control points and their display meshes (pure numpy).

:func:`build_surface` makes a ruled or Coons surface from world control points (the live
surfaces of the plugin), :func:`grid_shape_for_spacing` its display grid at a vertex
spacing, :func:`boundary_loops` the boundary polylines of a triangle mesh and
:func:`barycentric_3d` the barycentric coordinates of a point in a 3D triangle.
:func:`isocurve_lengths` is the one probe of a surface's extent in world units that every
mesh density (flattening steps, display grid, texture atlas) is derived from.
"""

from __future__ import annotations

import warnings

import numpy as np

from .coons import CoonsSurface
from .curves import MarkerCurve
from .ruled import RuledSurface

__all__ = [
    "barycentric_3d",
    "boundary_loops",
    "build_surface",
    "grid_shape_for_spacing",
    "isocurve_lengths",
]

# probe grid of the display-mesh density estimate
_PROBE = 33

#: cap on the vertices of a surface's display mesh (the spacing is coarsened to fit)
MAX_SURFACE_VERTICES = 400_000


def build_surface(kind: str, curves, *, width: float = 40.0, theta: float = 0.0):
    """Core surface from world control points; returns ``(surface, warning messages)``.

    Raises
    ------
    ValueError
        From the core constructors (too few points or curves, degenerate input).
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        splines = [MarkerCurve(c, merge_duplicates=True) for c in curves]
        if kind == "ruled":
            if len(splines) != 1:
                raise ValueError(f"a ruled surface takes 1 curve, got {len(splines)}")
            surface = RuledSurface(splines[0], width=width, theta=theta)
        elif kind == "coons":
            surface = CoonsSurface(splines)
        else:
            raise ValueError(f"kind must be 'ruled' or 'coons', got {kind!r}")
    messages = [str(w.message) for w in caught]
    if kind == "coons" and surface.reversed.any():
        flipped = [int(i) for i in np.flatnonzero(surface.reversed)]
        messages.append(f"curve(s) {flipped} (0-based, in surface order) were reversed")
    return surface, messages


def isocurve_lengths(surface, *, samples: int, lines: int) -> tuple[np.ndarray, np.ndarray]:
    """World lengths of isoparametric curves, measured as polylines.

    Parameters
    ----------
    surface : Surface
    samples : int
        Points per curve (>= 2), evenly spaced in the parameter.
    lines : int
        Curves per family, evenly spaced over the other parameter's range including both
        ends; ``1``: the middle curve only.

    Returns
    -------
    along_u : ndarray, shape (lines,)
        Lengths of the curves running along ``u`` (``v`` fixed), world units.
    along_v : ndarray, shape (lines,)
        Lengths of the curves running along ``v`` (``u`` fixed).

    Examples
    --------
    >>> from napari_curved_sections import MarkerCurve, RuledSurface
    >>> flat = RuledSurface(MarkerCurve([[0, 0, 0], [0, 30.0, 0], [0, 30.0, 40.0]]), 10.0)
    >>> along_u, along_v = isocurve_lengths(flat, samples=2, lines=3)
    >>> along_v.round(6).tolist()
    [10.0, 10.0, 10.0]
    """
    (u0, u1), (v0, v1) = surface.u_range, surface.v_range
    s = np.linspace(0.0, 1.0, int(samples))
    at = np.linspace(0.0, 1.0, int(lines)) if lines > 1 else np.array([0.5])
    along_u = surface(u0 + s[None, :] * (u1 - u0), v0 + at[:, None] * (v1 - v0))
    along_v = surface(u0 + at[:, None] * (u1 - u0), v0 + s[None, :] * (v1 - v0))
    return (
        np.linalg.norm(np.diff(along_u, axis=1), axis=-1).sum(axis=1),
        np.linalg.norm(np.diff(along_v, axis=1), axis=-1).sum(axis=1),
    )


def grid_shape_for_spacing(surface, spacing: float, max_vertices: int = MAX_SURFACE_VERTICES):
    """``(nu, nv)`` so neighbouring vertices are at most about ``spacing`` apart.

    The longest u- and v-isocurve of a coarse probe grid set the counts, refined so the
    core's curvature criterion (:meth:`Surface.optimal_steps` at ``spacing``) holds too;
    both are scaled down together if the mesh would exceed ``max_vertices``.
    """
    along_u, along_v = isocurve_lengths(surface, samples=_PROBE, lines=_PROBE)
    len_u, len_v = along_u.max(), along_v.max()
    nu = int(np.ceil(len_u / spacing)) + 1
    nv = int(np.ceil(len_v / spacing)) + 1
    du, dv = surface.optimal_steps(spacing)
    nu = max(nu, int(np.ceil((surface.u_range[1] - surface.u_range[0]) / du)) + 1)
    nv = max(nv, int(np.ceil((surface.v_range[1] - surface.v_range[0]) / dv)) + 1)
    if nu * nv > max_vertices:
        f = np.sqrt(max_vertices / (nu * nv))
        nu, nv = max(int(nu * f), 2), max(int(nv * f), 2)
    return max(nu, 2), max(nv, 2)


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Boundary edges of a triangle mesh chained into vertex-index polylines."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    edges = e[counts[inv.ravel()] == 1]
    nxt: dict = {}
    for a, b in edges.tolist():
        nxt.setdefault(a, []).append(b)
    loops, seen = [], set()
    for start in list(nxt):
        if start in seen:
            continue
        loop, cur = [start], start
        seen.add(start)
        while True:
            cand = [n for n in nxt.get(cur, []) if n not in seen]
            if not cand:
                break
            cur = cand[0]
            seen.add(cur)
            loop.append(cur)
        if len(loop) > 1:
            loop.append(loop[0]) if start in nxt.get(cur, []) else None
            loops.append(np.asarray(loop))
    return loops


def barycentric_3d(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Barycentric coordinates ``(3,)`` of point ``p`` in the plane of triangle ``tri`` (3, 3)."""
    a, b, c = tri
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = v0 @ v0, v0 @ v1, v1 @ v1
    d20, d21 = v2 @ v0, v2 @ v1
    den = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.array([1.0 - v - w, v, w])
