"""Ruled (generalized cylinder) surfaces: curved planar reformation (methods §2).

``σ(t, v) = α(t) + v·p`` with ``α`` a :class:`MarkerCurve` (the directrix), ``p`` a unit
ruling, ``t ∈ [0, 1]``, ``v ∈ [-width/2, width/2]`` in world units.
"""

from __future__ import annotations

import warnings

import numpy as np

from .._validation import MAX_COORDINATE, as_positive
from .curves import MarkerCurve
from .surface import Surface

# PCA samples along the directrix (uniform in t); a planar curve gives its plane exactly.
_PCA_SAMPLES = 512
# Middle/largest eigenvalue ratio under which the directrix counts as straight.
_STRAIGHT = 1e-10


class DegenerateDirectrixWarning(UserWarning):
    """The directrix is straight, so the ruling direction had to be chosen by rule."""


class RuledSurface(Surface):
    """Ruled surface swept by a constant ruling along a marker curve.

    Parameters
    ----------
    curve : MarkerCurve or array_like (n, 3)
        The directrix.
    width : float
        Extent along the ruling, world units, > 0; ``v`` spans ``[-width/2, width/2]``.
    theta : float, default 0
        Rotation of the ruling in degrees: ``p = cos θ·x_c + sin θ·x_b`` (corrected, methods §2:
        ``θ = 0`` is the PCA default, the normal of the directrix's best-fit plane).

    Attributes
    ----------
    ruling : ndarray, shape (3,)
        The unit ruling ``p``.
    axes : ndarray, shape (3, 3)
        PCA frame, rows ``x_a, x_b, x_c`` by decreasing variance of the directrix.
    degenerate : bool
        True when the directrix is straight (``x_b``, ``x_c`` undetermined by PCA). Then
        ``x_c`` is the world axis (z, y or x, first in that order on ties) most
        perpendicular to the line, made orthogonal to it, and ``x_b = x_c × x_a``; a
        :class:`DegenerateDirectrixWarning` says so. For a line lying in an axial slice
        this makes the ruling the slice normal (z).

    Notes
    -----
    Sign convention: ``x_a`` points from the curve's start towards its end; ``x_c`` has
    a non-negative component on the world axis it is most aligned with; ``x_b = x_c × x_a``
    completes a right-handed frame.
    """

    def __init__(self, curve, width: float, theta: float = 0.0):
        self.curve = curve if isinstance(curve, MarkerCurve) else MarkerCurve(curve)
        self.width = as_positive(width, "width")
        length = self.curve.length
        if not 1e-9 * length <= self.width <= MAX_COORDINATE:
            raise ValueError(
                f"width={self.width:g} is degenerate for a curve {length:g} long: the surface "
                f"would be {'flat as a line' if self.width < length else 'overflowing'}; use a "
                f"width between {1e-9 * length:.3g} and {MAX_COORDINATE:g} world units"
            )
        try:
            self.theta = float(theta)
        except (TypeError, ValueError):
            raise ValueError(f"theta must be a number of degrees, got {theta!r}") from None
        if not np.isfinite(self.theta):
            raise ValueError(f"theta must be finite, got {theta!r}")
        self.axes, self.degenerate = _pca_frame(self.curve)
        if self.degenerate:
            warnings.warn(
                "the directrix is straight: the ruling was chosen perpendicular to it along "
                f"{np.round(self.axes[2], 6).tolist()} (see RuledSurface.degenerate); set "
                "theta to turn it",
                DegenerateDirectrixWarning,
                stacklevel=2,
            )
        th = np.deg2rad(self.theta)
        p = np.cos(th) * self.axes[2] + np.sin(th) * self.axes[1]
        self.ruling = p / np.linalg.norm(p)
        self.u_range = (0.0, 1.0)
        self.v_range = (-0.5 * self.width, 0.5 * self.width)

    def __repr__(self) -> str:
        return f"RuledSurface(width={self.width:g}, theta={self.theta:g}, curve={self.curve!r})"

    def _evaluate(self, u, v, order):
        spline, scale = self.curve._spline, self.curve.knots[-1]
        s = u * scale
        p = spline(s)[..., :] + v[..., None] * self.ruling
        if order == 0:
            return [p]
        shape = p.shape
        pu = np.broadcast_to(spline(s, 1) * scale, shape)
        pv = np.broadcast_to(self.ruling, shape)
        if order == 1:
            return [p, pu, pv]
        puu = np.broadcast_to(spline(s, 2) * scale**2, shape)
        zero = np.zeros(shape)
        return [p, pu, pv, puu, zero, zero]

    def _step_probes(self):
        # every isocurve in u is the directrix translated: one probe is exact
        return np.array([0.0]), np.array([0.0])


def _pca_frame(curve: MarkerCurve) -> tuple[np.ndarray, bool]:
    pts = curve(np.linspace(0.0, 1.0, _PCA_SAMPLES))
    cov = np.cov(pts.T)
    w, vec = np.linalg.eigh(cov)  # ascending
    xa = vec[:, 2]
    if np.dot(xa, curve.points[-1] - curve.points[0]) < 0:
        xa = -xa
    degenerate = w[1] <= _STRAIGHT * max(w[2], 1e-300)
    if degenerate:
        # the line's direction is the PCA axis (start → end may be zero: a straight curve
        # that doubles back to its start), oriented by the first chord
        first = curve.points[1] - curve.points[0]
        xa = vec[:, 2] if np.dot(vec[:, 2], first) >= 0 else -vec[:, 2]
        axis = np.eye(3)[int(np.argmin(np.round(np.abs(xa), 12)))]
        xc = axis - np.dot(axis, xa) * xa
        xc /= np.linalg.norm(xc)
    else:
        xc = vec[:, 0]
        xc = xc - np.dot(xc, xa) * xa
        xc /= np.linalg.norm(xc)
        if xc[int(np.argmax(np.abs(xc)))] < 0:
            xc = -xc
    xb = np.cross(xc, xa)
    return np.stack([xa, xb, xc]), bool(degenerate)
