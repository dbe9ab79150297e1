"""The result of an optimal-plane search (:func:`.optimal.optimal_plane`), in its own module
so that every flattener can return one without importing the search."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import as_finite

__all__ = ["OptimalPlane"]


@dataclass(eq=False)
class OptimalPlane:
    """Result of :func:`optimal_plane`.

    Attributes
    ----------
    normal : ndarray, shape (3,)
        ``N_p``, world ``(z, y, x)``, unit: the measured optimum (``objective="distortion"``)
        or ``u_1`` (``"curvedness"``).
    eigenvalues : ndarray, shape (3,)
        ``λ_1 <= λ_2 <= λ_3`` of ``AᵀA`` (curvedness² × area when weighted).
    eigenvectors : ndarray, shape (3, 3)
        Row ``i`` is ``u_{i+1}``; each ``u_1``, ``u_2`` has its largest-magnitude component
        positive and ``u_3 = u_1 × u_2``.
    focus : (float, float)
        The focus the distortion was measured at: the ``focus`` given, else the ROI's
        ``(u, v)`` area centroid, else the centre of the parameter rectangle.
    weighted : bool
        Whether curvedness weights were used (False also when they were requested but
        the surface is flat everywhere).
    n_samples : int
        Samples that entered ``AᵀA``.
    roi : ndarray (m, 2) or None
        The ``(u, v)`` polygon used.
    mean_distortion : float or None
        The objective reached: area-weighted mean ``D`` of ``flatten_parallel`` at ``focus``
        with ``normal`` (over the ROI's faces with a ROI); None for ``"curvedness"``
        (not measured).
    info : dict
        ``objective``, ``area_weighted``, ``steps``, ``weight_fallback``, ``evaluations``
        (flattenings measured, the whole surface's search included with a ROI; 0 for
        ``"curvedness"``); with ``"distortion"`` also
        ``heuristic_normal`` (``u_1``), ``heuristic_distortion`` (its mean D), ``phi``,
        ``psi`` (degrees: ``N_p = cos ψ (cos φ u_1 + sin φ u_2) + sin ψ u_3``) and
        ``levels`` (the search grids' shapes, coarse to full).
    """

    normal: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    focus: tuple[float, float]
    weighted: bool
    n_samples: int
    roi: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    mean_distortion: float | None = None

    def rotated(self, angle: float) -> np.ndarray:
        """``normal`` turned by ``angle = φ`` degrees about ``u_3``, shape (3,).

        For the heuristic (``normal = u_1``) this is ``N_p(φ) = cos φ·u_1 + sin φ·u_2``
        (methods §4.5); a measured normal turns about the same axis.
        """
        phi = np.deg2rad(as_finite(angle, "angle"))
        if phi == 0:
            return self.normal.copy()
        axis, n = self.eigenvectors[2], self.normal
        out = np.cos(phi) * n + np.sin(phi) * np.cross(axis, n)
        out = out + (1.0 - np.cos(phi)) * np.dot(axis, n) * axis
        return out / np.linalg.norm(out)


def plane_basis(moments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(eigenvalues, rows u_1, u_2, u_3)`` of the normals' moment matrix ``Σ w n nᵀ``
    (ascending), with a fixed sign convention: the largest component of ``u_1`` and ``u_2``
    is positive and ``u_3 = u_1 × u_2`` (a right-handed, reproducible frame)."""
    lam, vec = np.linalg.eigh(moments)
    vec = vec.T.copy()  # rows u_1, u_2, u_3
    for r in range(2):
        if vec[r, int(np.argmax(np.abs(vec[r])))] < 0:
            vec[r] = -vec[r]
    vec[2] = np.cross(vec[0], vec[1])
    return np.maximum(lam, 0.0), vec
