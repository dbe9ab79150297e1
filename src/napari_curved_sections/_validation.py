"""Argument validators shared by the public API.

Each raises ``ValueError`` naming the argument, what is wrong and what to do, so a console
user or a GUI notification can show the message as it is.
"""

from __future__ import annotations

import numpy as np

#: Largest coordinate magnitude accepted (squared lengths of larger ones overflow).
MAX_COORDINATE = 1e15


def as_points(points, name: str = "points", *, min_count: int = 1) -> np.ndarray:
    """Return ``points`` as a float64 ``(n, 3)`` array or raise ``ValueError``."""
    if np.iscomplexobj(points):
        raise ValueError(
            f"{name} must be real coordinates; got complex numbers (the imaginary part would "
            "be dropped): pass the real part explicitly if that is what you mean"
        )
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric (n, 3) coordinates (z, y, x): {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(
            f"{name} must have shape (n, 3) with columns (z, y, x); got shape {arr.shape}"
        )
    if arr.shape[0] < min_count:
        raise ValueError(
            f"{name} needs at least {min_count} points, got {arr.shape[0]}; add more points"
        )
    check_finite(arr, name)
    big = float(np.abs(arr).max(initial=0.0))
    if big > MAX_COORDINATE:
        raise ValueError(
            f"{name} has a coordinate of {big:g}; coordinates must lie within "
            f"±{MAX_COORDINATE:g} world units (lengths and areas of larger ones overflow): "
            "check the units"
        )
    return arr


def check_finite(arr: np.ndarray, name: str) -> None:
    """Raise ``ValueError`` if ``arr`` holds NaN or infinity, saying where."""
    bad = ~np.isfinite(arr)
    if bad.any():
        where = np.argwhere(bad)[0]
        raise ValueError(
            f"{name} contains a non-finite value (NaN or inf) at index {tuple(where.tolist())}; "
            "remove or fix that coordinate"
        )


def as_finite(value, name: str) -> float:
    """Return ``value`` as a finite float or raise ``ValueError``."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(out):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return out


def as_positive(value, name: str) -> float:
    """Return ``value`` as a finite float > 0 or raise ``ValueError``."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not np.isfinite(out) or out <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return out


def in_range(values, lo: float, hi: float, name: str) -> np.ndarray:
    """Return ``values`` as float64, clipped onto ``[lo, hi]``.

    Values a rounding error outside the interval are clipped; anything further out, or
    non-finite, raises ``ValueError``.
    """
    arr = np.asarray(values, dtype=np.float64)
    check_finite(arr, name)
    tol = 1e-9 * max(hi - lo, 1.0)
    if arr.size and (arr.min() < lo - tol or arr.max() > hi + tol):
        raise ValueError(
            f"{name} must lie in [{lo:g}, {hi:g}] (the surface's parameter range); "
            f"got values in [{arr.min():g}, {arr.max():g}]"
        )
    return np.clip(arr, lo, hi)


def as_faces(faces, n_vertices: int, name: str = "faces") -> np.ndarray:
    """Return ``faces`` as a C-contiguous int64 ``(F, 3)`` array indexing ``n_vertices``.

    The one guard every kernel taking triangle indices relies on: a negative or too-large
    index would read outside the vertex arrays (memory corruption, not an exception).
    """
    arr = np.asarray(faces)
    if arr.dtype.kind not in "iub" and arr.size:
        if arr.dtype.kind != "f" or not np.array_equal(arr, np.round(arr)):
            raise ValueError(f"{name} must hold integer vertex indices, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (F, 3), got {arr.shape}")
    if arr.size and (arr.min() < 0 or arr.max() >= n_vertices):
        bad = int(arr.min()) if arr.min() < 0 else int(arr.max())
        raise ValueError(
            f"{name} index vertex {bad}, but there are {n_vertices} vertices (valid: 0 to "
            f"{n_vertices - 1}); fix the triangle indices"
        )
    return arr


def as_vertex_array(values, n_vertices: int, columns: int, name: str) -> np.ndarray:
    """Return per-vertex ``values`` as a C-contiguous float64 ``(n_vertices, columns)``."""
    if np.iscomplexobj(values):
        raise ValueError(f"{name} must be real numbers, got a complex array")
    try:
        arr = np.ascontiguousarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, shape ({n_vertices}, {columns})") from None
    if arr.shape != (n_vertices, columns):
        raise ValueError(
            f"{name} must have shape ({n_vertices}, {columns}) (one row per vertex), got "
            f"{arr.shape}"
        )
    return arr
