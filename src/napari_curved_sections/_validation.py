"""Argument validators shared by the public API.

Each raises ``ValueError`` naming the argument, what is wrong and what to do, so a console
user or a GUI notification can show the message as it is.
"""

from __future__ import annotations

import numpy as np


def as_points(points, name: str = "points", *, min_count: int = 1) -> np.ndarray:
    """Return ``points`` as a float64 ``(n, 3)`` array or raise ``ValueError``."""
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
