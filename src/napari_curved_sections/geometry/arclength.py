"""Arc-length parameterization of a marker curve: points, tangents and curvature at ``s``.

A :class:`~napari_curved_sections.geometry.MarkerCurve` is parameterized by chord length
``u`` (``t = u / knots[-1]``); frames and the vessel tools work in arc length ``s`` (world
units, 0 at the first control point, ``curve.length`` at the last). :class:`ArcLength` inverts
``s(u) = ∫ |α'(u)| du`` with a composite Gauss-Legendre table and a few Newton steps,
exact to rounding (the same quadrature as ``MarkerCurve.length``).
"""

from __future__ import annotations

import numpy as np

from .curves import MarkerCurve

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
# Sub-intervals per spline piece: the same quadrature as MarkerCurve._arc_length.
_SUB = 16
_NEWTON = 8
_MAX_SPLITS = 40
# Frame grid: uniform steps per spline piece to start with, halvings at most, and the
# smallest step (relative to the parameter range) worth halving.
_START_STEPS = 32
_MAX_REFINE = 64
_U_RESOLUTION = 1e-13


def check_curve(curve, name: str = "curve") -> MarkerCurve:
    """Return ``curve`` if it is a :class:`MarkerCurve`, else raise ``TypeError``."""
    if not isinstance(curve, MarkerCurve):
        raise TypeError(
            f"{name} must be a MarkerCurve (e.g. MarkerCurve(points) from a Points layer's "
            f"data), got {type(curve).__name__}"
        )
    return curve


def check_arc(s, length: float, name: str = "s") -> np.ndarray:
    """``s`` as float64 inside ``[0, length]`` (rounding errors clipped), else ``ValueError``."""
    try:
        arr = np.asarray(s, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be arc lengths (numbers, world units)") from None
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf; pass arc lengths in [0, {length:g}]")
    tol = 1e-9 * max(length, 1.0)
    if arr.size and (arr.min() < -tol or arr.max() > length + tol):
        raise ValueError(
            f"{name} must lie in [0, curve.length] = [0, {length:g}] (world units along the "
            f"curve); got values in [{arr.min():g}, {arr.max():g}]"
        )
    return np.clip(arr, 0.0, length)


class ArcLength:
    """Evaluate a marker curve by arc length.

    Parameters
    ----------
    curve : MarkerCurve

    Attributes
    ----------
    length : float
        ``curve.length``.
    """

    def __init__(self, curve: MarkerCurve):
        self.curve = check_curve(curve)
        self._spline = curve.at_chord
        knots = curve.knots
        edges = np.linspace(knots[:-1], knots[1:], _SUB + 1, axis=1)
        a, b = edges[:, :-1].ravel(), edges[:, 1:].ravel()
        # near a cusp the speed is nearly kinked: bisect sub-intervals until 8-node
        # Gauss-Legendre agrees with its two halves (the table then resolves it)
        tol = 1e-13 * max(float(curve.length), 1e-300)
        for _ in range(_MAX_SPLITS):
            mid = 0.5 * (a + b)
            whole = self._integral(a, b)
            halves = self._integral(a, mid) + self._integral(mid, b)
            bad = np.abs(whole - halves) > tol
            if not bad.any():
                break
            a = np.sort(np.concatenate([a, mid[bad]]))
            b = np.concatenate([a[1:], knots[-1:]])
        self._a = a
        self._b = b
        self._cum = np.concatenate([[0.0], np.cumsum(self._integral(a, b))])
        self.length = float(curve.length)

    def _speed(self, u):
        return np.linalg.norm(self._spline(u, 1), axis=-1)

    def _integral(self, a, b):
        u = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * _GL_X
        return 0.5 * (b - a) * (self._speed(u) @ _GL_W)

    def u_at(self, s) -> np.ndarray:
        """Chord parameters ``u`` (``t * knots[-1]``) of arc lengths ``s`` (any shape)."""
        s = np.asarray(s, dtype=np.float64)
        flat = s.ravel()
        # the table's total can differ from curve.length by rounding only
        flat = flat * (self._cum[-1] / self.length) if self.length > 0 else flat
        j = np.clip(np.searchsorted(self._cum, flat, side="right") - 1, 0, len(self._a) - 1)
        a, b, s0 = self._a[j], self._b[j], self._cum[j]
        span = self._cum[j + 1] - s0
        frac = np.where(span > 0, (flat - s0) / np.where(span > 0, span, 1.0), 0.0)
        u = a + np.clip(frac, 0.0, 1.0) * (b - a)
        done = 1e-15 * max(float(self._b[-1]), 1.0)
        for _ in range(_NEWTON):
            f = s0 + self._integral(a, u) - flat
            speed = self._speed(u)
            step = np.where(speed > 0, f / np.where(speed > 0, speed, 1.0), 0.0)
            u = np.clip(u - step, a, b)
            if np.abs(step).max(initial=0.0) <= done:  # quadratic convergence: 2-3 steps
                break
        return u.reshape(s.shape)

    def kernel_tables(self) -> tuple:
        """What :func:`._frame_kernels.frames_at` needs to invert ``s``: ``(knots, coef, a,
        b, cum, cum[-1] / length, gl_x, gl_w)``, float64 and contiguous."""
        spline = self.curve._spline
        return (
            np.ascontiguousarray(spline.x, dtype=np.float64),
            np.ascontiguousarray(spline.c, dtype=np.float64),
            np.ascontiguousarray(self._a, dtype=np.float64),
            np.ascontiguousarray(self._b, dtype=np.float64),
            np.ascontiguousarray(self._cum, dtype=np.float64),
            float(self._cum[-1] / self.length) if self.length > 0 else 1.0,
            np.ascontiguousarray(_GL_X),
            np.ascontiguousarray(_GL_W),
        )

    def knot_arc_lengths(self) -> np.ndarray:
        """Arc lengths ``s`` of the control points, shape (n,): ``s[0] == 0``, ``s[-1] ==
        length`` (read off the table: every knot starts one of its sub-intervals)."""
        knots = self.curve.knots
        table = self._cum[np.searchsorted(self._a, knots[:-1])]
        return np.append(table * (self.length / self._cum[-1]), self.length)

    def point(self, u) -> np.ndarray:
        """Points ``(..., 3)`` at chord parameters ``u``."""
        return self._spline(u)

    def tangent(self, u) -> np.ndarray:
        """Unit tangents ``(..., 3)`` at chord parameters ``u``.

        At a cusp (zero speed) the tangent is the limit direction of the second derivative.
        """
        d1 = self._spline(u, 1)
        n = np.linalg.norm(d1, axis=-1, keepdims=True)
        scale = max(float(np.abs(d1).max(initial=0.0)), 1e-300)
        cusp = n[..., 0] <= 1e-12 * scale
        if np.any(cusp):
            d2 = self._spline(u, 2)
            d1 = np.where(cusp[..., None], d2, d1)
            n = np.linalg.norm(d1, axis=-1, keepdims=True)
        return d1 / np.where(n > 0, n, 1.0)

    def curvature_vector(self, u) -> np.ndarray:
        """``dT/ds`` ``(..., 3)`` at chord parameters ``u`` (length = curvature κ)."""
        d1 = self._spline(u, 1)
        d2 = self._spline(u, 2)
        sp2 = np.einsum("...i,...i", d1, d1)
        ok = sp2 > 0
        safe = np.where(ok, sp2, 1.0)
        perp = d2 - (np.einsum("...i,...i", d2, d1) / safe)[..., None] * d1
        return np.where(ok[..., None], perp / safe[..., None], 0.0)

    def grid(self, max_turn: float, min_steps: int, max_steps: int):
        """A fine sampling ``(u, s)`` whose steps turn ``T`` by at most about ``max_turn``.

        Starts uniform in ``u`` within each spline piece (32 steps, or the piece's share of
        ``min_steps`` if more) and halves every step whose tangent turns by more than
        ``max_turn`` (measured at its ends and middle) until none does, the step is at the
        resolution of ``u`` (a cusp: the tangent flips there) or ``max_steps`` is reached.
        The nodes thus follow the turning of the curve, and a hairpin costs a few hundred
        nodes, not ``max_steps``. ``s`` by the same quadrature as the table.
        """
        knots = self.curve.knots
        at_knots = self._cum[np.searchsorted(self._a, knots[:-1])]
        piece_len = np.diff(np.concatenate([at_knots, self._cum[-1:]]))
        share = np.ceil(min_steps * piece_len / max(self.length, 1e-300))
        steps = np.maximum(share, _START_STEPS).astype(np.int64)
        pieces = zip(knots[:-1], knots[1:], steps, strict=True)
        u = np.concatenate(
            [np.linspace(a, b, k, endpoint=False) for a, b, k in pieces] + [knots[-1:]]
        )
        finest = _U_RESOLUTION * max(float(knots[-1]), 1e-300)
        for _ in range(_MAX_REFINE):
            mid = 0.5 * (u[:-1] + u[1:])
            t, tm = self.tangent(u), self.tangent(mid)
            turn = _angle(t[:-1], tm) + _angle(tm, t[1:])
            bad = (turn > max_turn) & (np.diff(u) > finest)
            room = max_steps + 1 - len(u)
            if not bad.any() or room <= 0:
                break
            split = np.flatnonzero(bad)[:room]
            u = np.insert(u, split + 1, mid[split])
        s = np.concatenate([[0.0], np.cumsum(self._integral(u[:-1], u[1:]))])
        return u, s * (self.length / s[-1])


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles between rows of unit vectors ``a`` and ``b`` (radians, accurate when small)."""
    return 2.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))
