"""Argument validators shared by the public API.

Each raises ``ValueError`` naming the argument, what is wrong and what to do, so a console
user or a GUI notification can show the message as it is.
"""

from __future__ import annotations

import math

import numpy as np

SLAB_MODES = ("mean", "max", "min")
#: Largest coordinate magnitude accepted (squared lengths of larger ones overflow).
MAX_COORDINATE = 1e15


def as_points(points, name: str = "points", *, min_count: int | None = None) -> np.ndarray:
    """Return world ``points`` as float64 with finite values, or raise ``ValueError``.

    Without ``min_count`` any ``(..., 3)`` array (sampling positions); with it an ``(n, 3)``
    array of at least ``min_count`` points (control points, polylines).
    """
    if np.iscomplexobj(points):
        raise ValueError(
            f"{name} must be real coordinates; got complex numbers (the imaginary part would "
            "be dropped): pass the real part explicitly if that is what you mean"
        )
    shape = "(..., 3)" if min_count is None else "(n, 3)"
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric {shape} world coordinates (z, y, x)") from None
    if min_count is None:
        if arr.ndim < 1 or arr.shape[-1] != 3:
            raise ValueError(
                f"{name} must have shape (..., 3) with a last axis (z, y, x); got {arr.shape}"
            )
        # one sum is far cheaper than an elementwise mask; it is non-finite iff some value
        # is (or on overflow of huge finite values, which the exact check then clears)
        if not np.isfinite(arr.sum()):
            check_finite(arr, name)
        return arr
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


def check_order(order) -> int:
    """Return ``order`` if it is 0 (nearest) or 1 (trilinear), else raise."""
    if isinstance(order, bool) or order not in (0, 1):
        raise ValueError(f"order must be 0 (nearest) or 1 (trilinear), got {order!r}")
    return int(order)


def check_slab(slab) -> str:
    """Return ``slab`` if it is a known slab mode, else raise."""
    if slab not in SLAB_MODES:
        raise ValueError(f"slab must be one of {SLAB_MODES}, got {slab!r}")
    return slab


def check_nonnegative(value, name: str) -> float:
    """Return ``value`` as a finite float >= 0, else raise."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number >= 0, got {value!r}") from None
    if not math.isfinite(out) or out < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return out


def check_budget(memory_budget) -> int | None:
    """Return ``memory_budget`` as a positive int of bytes (or None), else raise."""
    if memory_budget is None:
        return None
    try:
        b = float(memory_budget)
    except (TypeError, ValueError):
        raise ValueError(
            f"memory_budget must be a number of bytes, got {memory_budget!r}"
        ) from None
    if not math.isfinite(b) or b <= 0:
        raise ValueError(
            f"memory_budget must be a positive number of bytes, got {memory_budget!r}"
        )
    return int(b)
