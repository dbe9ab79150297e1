"""Small vector helpers: a validated unit normal and a rotation about an axis."""

from __future__ import annotations

import numpy as np

__all__ = ["rotate_about", "unit_normal"]


def unit_normal(normal) -> np.ndarray:
    """A plane normal ``(z, y, x)`` as a unit float64 vector, else ``ValueError`` naming it."""
    try:
        n = np.asarray(normal, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"normal must be a 3-vector (z, y, x), got {normal!r}") from None
    if n.shape != (3,) or not np.isfinite(n).all():
        raise ValueError(f"normal must be a finite 3-vector (z, y, x), got {normal!r}")
    big = np.abs(n).max()
    if big == 0:
        raise ValueError("normal is the zero vector; give the plane normal N_p or None")
    n = n / big  # first scaled to <= 1: the norm of a 1e308 vector would overflow
    return n / np.linalg.norm(n)


def rotate_about(vec: np.ndarray, axis: np.ndarray, phi: float) -> np.ndarray:
    """Rodrigues rotation of ``vec`` about unit ``axis`` by ``phi`` radians."""
    if phi == 0:
        return vec
    c, s = np.cos(phi), np.sin(phi)
    out = vec * c + np.cross(axis, vec) * s + axis * np.dot(axis, vec) * (1 - c)
    return out / np.linalg.norm(out)
