"""Rotation-minimizing frames along a marker curve (double reflection, methods §8.2).

A frame ``(T, N, B)`` at arc length ``s`` is right-handed and orthonormal: ``T`` the unit
tangent, ``N`` the normal carried along the curve with no rotation about ``T`` (the
rotation-minimizing frame of Bishop), ``B = T × N``. Unlike the Frenet frame it is defined
on straight pieces and never flips at inflections. The normal is propagated over a fixed
fine grid of the curve (so a frame does not depend on which other ``s`` are asked for) and
carried from the grid node below each ``s`` by one more reflection step. The grid of a
curve and start direction is built once and cached with the curve (a slider moving a
cross-section along the curve does not rebuild it).

World vectors are napari ``(z, y, x)`` = ``(S, A, R)``; the default start normal is the
anterior direction ``(0, 1, 0)`` projected onto the plane normal to ``T(0)``.
"""

from __future__ import annotations

import math
import weakref

import numpy as np

from . import _frame_kernels
from .arclength import ArcLength, check_arc, check_curve

#: Default start normal: world anterior, napari (z, y, x) = (S, A, R).
ANTERIOR = np.array([0.0, 1.0, 0.0])
# Propagation grid: at least this many steps, each turning T by at most _MAX_TURN radians.
_MIN_STEPS = 256
_MAX_TURN = 0.02
_MAX_STEPS = 1 << 20
#: Bytes held per evaluated frame (point, T, N, B, curvature and the quadrature
#: temporaries of the arc-length inversion): what a straightened image costs per row
#: besides its pixels, for the budget estimate.
FRAME_ROW_BYTES = 1024
# |up × T| / |up| below this: up is taken as parallel to T (the fallback rule applies).
_PARALLEL = 1e-6
# Row sets kept per CurveFrames (:meth:`CurveFrames.rows`), and the most rows one may have.
_ROW_SETS = 4
_MAX_CACHED_ROWS = 1 << 18


def check_up(up) -> np.ndarray:
    """``up`` as a unit (3,) world vector (default anterior), else ``ValueError``."""
    if up is None:
        return ANTERIOR.copy()
    try:
        v = np.asarray(up, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"up must be a world direction (z, y, x), got {up!r}") from None
    if v.shape != (3,) or not np.isfinite(v).all():
        raise ValueError(f"up must be 3 finite numbers (z, y, x), got {up!r}")
    n = float(np.linalg.norm(v))
    if n == 0:
        raise ValueError("up must be a non-zero direction (z, y, x), e.g. (0, 1, 0) = anterior")
    return v / n


def start_normal(t0: np.ndarray, up: np.ndarray) -> np.ndarray:
    """``up`` projected onto the plane normal to ``t0``, normalized.

    When ``up`` is parallel to ``t0`` the world axis least aligned with ``t0`` (first of
    z, y, x on ties) is projected instead: a fixed, deterministic rule.
    """
    r = up - (up @ t0) * t0
    if np.linalg.norm(r) <= _PARALLEL:
        axis = np.eye(3)[int(np.argmin(np.abs(t0)))]
        r = axis - (axis @ t0) * t0
    return r / np.linalg.norm(r)


class CurveFrames:
    """Rotation-minimizing frames of one curve, precomputed on a fine arc-length grid.

    Parameters
    ----------
    curve : MarkerCurve
    up : array_like (3,), optional
        World direction the start normal is taken from (projected onto the plane normal
        to ``T(0)``); default anterior ``(0, 1, 0)``.

    Attributes
    ----------
    arc : ArcLength
    length : float
    grid : ndarray (n,)
        Arc lengths of the propagation grid (uniform in the chord parameter within each
        spline piece; steps turn ``T`` by at most about 0.02 rad).
    """

    def __init__(self, curve, up=None):
        self.arc = ArcLength(check_curve(curve))
        self.length = self.arc.length
        up = check_up(up)
        u, self.grid = self.arc.grid(_MAX_TURN, _MIN_STEPS, _MAX_STEPS)
        self._x = np.ascontiguousarray(self.arc.point(u))
        self._t = np.ascontiguousarray(self.arc.tangent(u))
        self._r = np.empty_like(self._x)
        _frame_kernels.double_reflection(self._x, self._t, start_normal(self._t[0], up), self._r)
        self._kernel_args = self.arc.kernel_tables() + (
            np.ascontiguousarray(self.grid, dtype=np.float64),
            self._x,
            self._t,
            self._r,
            1e-12 * max(float(np.abs(self.arc.curve.at_chord(u, 1)).max()), 1e-300),
        )
        self._rows: dict = {}  # (n, hash of s) -> (s, points, T, N, B, dT/ds)

    def at(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(points, T, N, B, u)`` at arc lengths ``s`` (validated, any shape)."""
        s = check_arc(s, self.length)
        out, u = self._evaluate(s.ravel())
        shape = (*s.shape, 3)
        return tuple(v.reshape(shape) for v in out[:4]) + (u.reshape(s.shape),)

    def _evaluate(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``out`` (5, n, 3): points, T, N, B and dT/ds at arc lengths ``flat`` (n,) in
        ``[0, length]``, and their chord parameters ``u`` (n,): one compiled pass
        (:func:`._frame_kernels.frames_at`)."""
        flat = np.ascontiguousarray(flat, dtype=np.float64)
        out = np.empty((5, len(flat), 3))
        u = np.empty(len(flat))
        _frame_kernels.frames_at(*self._kernel_args, flat, out, u)
        return out, u

    def rows(self, s) -> tuple[np.ndarray, ...]:
        """``(points, T, N, B, dT/ds)`` at the arc lengths ``s`` (n,), each ``(n, 3)``.

        The same as :meth:`at` plus the curvature vector, remembered for the last few
        ``s`` asked for (up to 2**18 rows each): a straightened CPR redone on the same rows
        (another angle, width, slab or volume frame) does not evaluate its frames again.
        Returns fresh, writable copies.
        """
        s = np.ascontiguousarray(check_arc(s, self.length).ravel())
        key = (s.shape, hash(s.tobytes()))
        hit = self._rows.get(key)
        if hit is None or not np.array_equal(hit[0], s):
            hit = (s.copy(), *self._evaluate(s)[0])
            if s.size <= _MAX_CACHED_ROWS:
                while len(self._rows) >= _ROW_SETS:
                    self._rows.pop(next(iter(self._rows)))
                self._rows[key] = hit
        return tuple(a.copy() for a in hit[1:])


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def frames_of(curve, up=None) -> CurveFrames:
    """The (cached) :class:`CurveFrames` of ``curve`` for start direction ``up``."""
    key = tuple(check_up(up).tolist())
    per_curve = _CACHE.setdefault(check_curve(curve), {})
    if key not in per_curve:
        if len(per_curve) >= 8:  # a few directions per curve, not an unbounded history
            per_curve.pop(next(iter(per_curve)))
        per_curve[key] = CurveFrames(curve, up)
    return per_curve[key]


def rotation_minimizing_frames(curve, s, *, up=None):
    """Rotation-minimizing frames ``(T, N, B)`` at arc lengths ``s`` of a marker curve.

    Parameters
    ----------
    curve : MarkerCurve
    s : float or array_like
        Arc lengths in ``[0, curve.length]`` (world units from the first control point).
    up : array_like (3,), optional
        World direction ``(z, y, x)`` the start normal ``N(0)`` is taken from, projected
        onto the plane normal to ``T(0)``. Default: the anterior direction ``(0, 1, 0)``.
        If it is parallel to ``T(0)``, the world axis least aligned with ``T(0)`` is
        projected instead.

    Returns
    -------
    T, N, B : ndarray, shape ``s.shape + (3,)``
        Unit tangent, rotation-minimizing normal and ``B = T × N`` (right-handed,
        orthonormal). ``N`` does not rotate about ``T``: ``N' = -(T'·N) T`` (double
        reflection, Wang et al. 2008, fourth order in the grid step, which turns ``T`` by at
        most 0.02 rad).

    Raises
    ------
    TypeError
        ``curve`` is not a MarkerCurve.
    ValueError
        ``s`` outside ``[0, curve.length]`` or not finite, ``up`` zero or malformed.

    Examples
    --------
    >>> from napari_curved_sections import MarkerCurve
    >>> c = MarkerCurve([[0, 0, 0], [10, 0, 0]])
    >>> T, N, B = rotation_minimizing_frames(c, [0.0, 5.0])
    >>> T[1].tolist(), N[1].tolist(), B[1].tolist()
    ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    """
    _, t, n, b, _ = frames_of(curve, up).at(s)
    return t, n, b


def turn(n: np.ndarray, b: np.ndarray, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """``(N, B)`` turned by ``angle`` degrees about ``T`` (N towards B)."""
    a = math.radians(angle)
    ca, sa = math.cos(a), math.sin(a)
    return ca * n + sa * b, ca * b - sa * n
