"""Shared references of the vessel tests: scipy / numpy / closed forms, never our code.

The only package object used is the :class:`MarkerCurve` under test (its public ``__call__``
and ``derivative``): arc lengths are re-integrated here with ``scipy.integrate.quad``.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import ndimage as ndi
from scipy.integrate import IntegrationWarning, quad
from scipy.optimize import brentq
from scipy.spatial import cKDTree

from napari_curved_sections import MarkerCurve


def speed(curve, t):
    return float(np.linalg.norm(curve.derivative(np.array([t]))[0]))


def arc_of_t(curve, t):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationWarning)  # round-off at 1e-11: fine
        return quad(lambda x: speed(curve, x), 0.0, t, epsabs=1e-11, epsrel=1e-11, limit=400)[0]


def t_of_arc(curve, s):
    """Curve parameter ``t`` at arc length ``s`` (quad + brentq)."""
    if s <= 0:
        return 0.0
    if s >= curve.length:
        return 1.0
    return brentq(lambda t: arc_of_t(curve, t) - s, 0.0, 1.0, xtol=1e-14)


def helix(a, c, theta, center=(0.0, 0.0, 0.0)):
    """Helix of radius ``a`` and pitch ``2πc`` about the world z axis: (z, y, x) points."""
    th = np.asarray(theta, float)
    z0, y0, x0 = center
    return np.stack([z0 + c * th, y0 + a * np.sin(th), x0 + a * np.cos(th)], axis=-1)


def world_grid(shape, scale):
    axes = [np.arange(n) * s for n, s in zip(shape, scale, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def distance_to_curve(curve, shape, scale, n=4000, cap=8.0):
    """World distance of every voxel centre to ``curve``, capped at ``cap``.

    Nearest of ``n`` samples (a KD-tree): samples ``h`` apart overestimate a distance ``d``
    by at most ``h² / (8 d)`` (1e-5 mm for the tubes here).
    """
    dense = curve(np.linspace(0.0, 1.0, n))
    grid = world_grid(shape, scale).reshape(-1, 3)
    d, _ = cKDTree(dense).query(grid, distance_upper_bound=cap)
    return np.minimum(d, cap).reshape(shape)


def ramp(d, r, width):
    """0.5 exactly at distance ``r``, linear over ``width`` across it, clipped to [0, 1]."""
    return np.clip((r - d) / width + 0.5, 0.0, 1.0)


def map_coords(volume, world, scale, order=1):
    """``scipy.ndimage.map_coordinates`` at world points ``(..., 3)`` (scale only)."""
    v = np.asarray(world, float) / np.asarray(scale, float)
    out = ndi.map_coordinates(
        np.asarray(volume, np.float64), np.moveaxis(v, -1, 0).reshape(3, -1), order=order
    )
    return out.reshape(v.shape[:-1])


def crossings(profile, positions, level=0.5):
    """First and last ``level`` crossings of a 1D profile (linear interpolation)."""
    above = profile >= level
    idx = np.flatnonzero(above)
    i0, i1 = idx[0], idx[-1]
    x = positions

    def cross(a, b):
        fa, fb = profile[a], profile[b]
        return x[a] + (level - fa) / (fb - fa) * (x[b] - x[a])

    return cross(i0 - 1, i0), cross(i1, i1 + 1)


def helix_curve(a=6.0, c=3.0, theta=(0.3, 2 * np.pi * 1.6), center=(4.0, 16.0, 21.0), n=40):
    """A marker curve through ``n`` points of a helix (axis along world z)."""
    return MarkerCurve(helix(a, c, np.linspace(*theta, n), center))
