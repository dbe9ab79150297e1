"""Analytic test surfaces for the flattening tests (world order (z, y, x)).

The thesis (§6.4) does not give sizes for its Fig. 6-2 surfaces; these are ours, chosen so
that its axes come out as it states (bump: N_p along y, saddle: N_p along x) and the
mix has a curved region off-centre (so curvedness weighting matters).
"""

from __future__ import annotations

import numpy as np

from napari_curved_sections import ParametricSurface

HALF_PI = np.pi / 2


def hemisphere(radius: float = 1.0) -> ParametricSurface:
    """(λ, φ) ∈ [−π/2, π/2]² ↦ R (sin φ, cos φ sin λ, cos φ cos λ); the pole axis is z."""

    def f(lam, phi):
        return radius * np.stack(
            np.broadcast_arrays(np.sin(phi), np.cos(phi) * np.sin(lam), np.cos(phi) * np.cos(lam)),
            -1,
        )

    return ParametricSurface(f, (-HALF_PI, HALF_PI), (-HALF_PI, HALF_PI))


def height_field(fz, x_range, y_range) -> ParametricSurface:
    """Graph ``z = fz(x, y)`` with ``(u, v) = (x, y)``; world point ``(z, y, x)``."""
    return ParametricSurface(
        lambda u, v: np.stack(np.broadcast_arrays(fz(u, v), v, u), -1), x_range, y_range
    )


def bump() -> ParametricSurface:
    """Gaussian bump z = 20 exp(−(x² + y²)/25²) on [−50, 50] × [−35, 35]."""
    return height_field(lambda x, y: 20.0 * np.exp(-(x**2 + y**2) / 25.0**2), (-50, 50), (-35, 35))


def saddle() -> ParametricSurface:
    """Saddle z = 0.01 (x² − y²) on [−45, 45] × [−50, 50]."""
    return height_field(lambda x, y: 0.01 * (x**2 - y**2), (-45, 45), (-50, 50))


def mix() -> ParametricSurface:
    """A bump at x = −45 and, switched on smoothly for x > 0, a saddle centred at x = 30."""

    def fz(x, y):
        b = 25.0 * np.exp(-((x + 45.0) ** 2 + y**2) / 20.0**2)
        s = 0.01 * ((x - 30.0) ** 2 - y**2) * 0.5 * (1.0 + np.tanh(x / 15.0))
        return b + s

    return height_field(fz, (-90, 90), (-45, 45))


def centre(surface) -> tuple[float, float]:
    return 0.5 * sum(surface.u_range), 0.5 * sum(surface.v_range)


def coons():
    """A wavy 4-curve Coons surface, about 100 × 90 world units."""
    from napari_curved_sections import CoonsSurface

    curves = []
    for k in range(4):
        x = np.linspace(0, 100, 6)
        z = 10 * np.sin(x / 30 + k) + k * 5
        y = np.full(6, k * 30.0) + 5 * np.cos(x / 20)
        curves.append(np.stack([z, y, x], 1))
    return CoonsSurface(curves)


def kabsch_residual(a, b) -> tuple[float, float]:
    """Max distance between ``a`` (n, 2) and ``b`` after the best rigid motion a → b, and det."""
    a0, b0 = a - a.mean(0), b - b.mean(0)
    u, _, vt = np.linalg.svd(a0.T @ b0)
    r = u @ vt
    if np.linalg.det(r) < 0:  # best proper rotation
        u[:, -1] *= -1
        r = u @ vt
    return float(np.abs(a0 @ r - b0).max()), float(np.linalg.det(r))
