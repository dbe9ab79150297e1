"""Triangle meshes for the mesh-flattening tests (world order (z, y, x))."""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay


def disk_points(n_rings: int) -> np.ndarray:
    """Points of the unit disk on concentric rings (about equal spacing), centre first."""
    pts = [(0.0, 0.0)]
    for r in range(1, n_rings + 1):
        rho = r / n_rings
        k = max(6, round(2 * np.pi * rho * n_rings))
        a = np.linspace(0, 2 * np.pi, k, endpoint=False) + 0.5 * r
        pts += list(zip(rho * np.cos(a), rho * np.sin(a), strict=True))
    return np.array(pts)


def hemisphere_mesh(n_rings: int = 40, radius: float = 1.0):
    """The unit hemisphere x >= 0 (pole axis z), triangulated independently of (λ, φ).

    A Delaunay triangulation of the disk is mapped by colatitude from the x pole (radius
    ρ → angle ρ π/2), so its boundary is the great circle x = 0 and its triangles are near
    equilateral on the sphere. Faces are oriented with outward normals.
    """
    pts = disk_points(n_rings)
    tri = Delaunay(pts).simplices
    rho, ang = np.hypot(*pts.T), np.arctan2(pts[:, 1], pts[:, 0])
    col = rho * np.pi / 2
    v = radius * np.stack([np.sin(col) * np.sin(ang), np.sin(col) * np.cos(ang), np.cos(col)], 1)
    a, b, c = (v[tri[:, i]] for i in range(3))
    outward = (np.cross(b - a, c - a) * (a + b + c)).sum(axis=1) > 0
    tri[~outward] = tri[~outward][:, ::-1]
    return v, tri


def sinusoidal(xyz: np.ndarray) -> np.ndarray:
    """Sinusoidal projection (φ, λ cos φ) of points of the unit hemisphere x >= 0."""
    p = xyz / np.linalg.norm(xyz, axis=1, keepdims=True)
    phi = np.arcsin(np.clip(p[:, 0], -1, 1))
    lam = np.arctan2(p[:, 1], np.maximum(p[:, 2], 0.0))
    return np.stack([phi, lam * np.cos(phi)], 1)
