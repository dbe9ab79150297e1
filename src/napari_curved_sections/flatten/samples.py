"""Surface samples on a parameter grid, computed once and reused by the flattenings.

A :class:`SurfaceSamples` holds the grid points of a surface and, on first use, their unit
normals, curvedness and area weights. The UI keeps one per surface (and per steps) so a
re-flattening while the focus is dragged, or an optimal-plane / ROI computation, reads
cached arrays instead of re-evaluating the surface. Points are ``(nu, nv, 3)`` world
``(z, y, x)``; sample ``(i, j)`` is the surface at ``(u[i], v[j])``.
"""

from __future__ import annotations

import numpy as np

from ..geometry._kernels import curvedness as _curvedness
from ..geometry._kernels import unit_normals as _unit_normals
from ..geometry.meshes import isocurve_lengths
from ..geometry.surface import Surface

# Default resolution of every flattening: about this many triangles over the surface.
DEFAULT_TRIANGLES = 20_000
# Samples per probe isocurve used to measure the surface's extent along u and v.
_PROBE_SAMPLES = 65
# A focus closer than this fraction of the parameter range to a sample snaps onto it.
_SNAP = 1e-9
# An interior sample within this fraction of the local spacing is moved onto the focus
# (instead of inserting a sliver row next to it).
_MOVE = 0.25
# |P_u × P_v| below this fraction of |P_u|² + |P_v|²: degenerate parameterization (a pole).
_DEGENERATE = 1e-12


def default_steps(surface: Surface, n_triangles: int = DEFAULT_TRIANGLES) -> tuple[float, float]:
    """Parameter steps ``(du, dv)`` giving about ``n_triangles`` near-square triangles.

    The mean lengths ``L_u``, ``L_v`` of the u- and v-isocurves (5 probes each) set the
    number of intervals ``n_u ≈ sqrt(n/2 · L_u/L_v)``, ``n_v ≈ n / (2 n_u)`` so cells are
    about as long as wide in world units; each count is clamped to ``[2, 4096]``.

    Parameters
    ----------
    surface : Surface
    n_triangles : int, default 20_000
        Target triangle count (two per grid cell).

    Returns
    -------
    (du, dv) : tuple of float
        Parameter steps for :meth:`Surface.grid`.
    """
    if not isinstance(surface, Surface):
        raise ValueError(f"surface must be a Surface, got {type(surface).__name__}")
    n = int(n_triangles)
    if n < 2:
        raise ValueError(f"n_triangles must be >= 2, got {n_triangles!r}")
    (u0, u1), (v0, v1) = surface.u_range, surface.v_range
    along_u, along_v = isocurve_lengths(surface, samples=_PROBE_SAMPLES, lines=5)
    lu, lv = float(along_u.mean()), float(along_v.mean())
    cells = 0.5 * n
    if lu <= 0 or lv <= 0:
        ratio = 1.0
    else:
        ratio = lu / lv
    nu = int(np.clip(round(np.sqrt(cells * ratio)), 2, 4096))
    nv = int(np.clip(round(cells / nu), 2, 4096))
    return (u1 - u0) / nu, (v1 - v0) / nv


class SurfaceSamples:
    """A surface sampled on a parameter grid, with cached normals and curvedness.

    Parameters
    ----------
    surface : Surface
    steps : (float, float), optional
        Parameter steps ``(du, dv)`` (see :meth:`Surface.grid`); default
        :func:`default_steps` (about 20,000 triangles).

    Attributes
    ----------
    surface : Surface
    steps : (float, float)
    u : ndarray, shape (nu,)
    v : ndarray, shape (nv,)
    points : ndarray, shape (nu, nv, 3)
        World positions ``(z, y, x)``.

    Notes
    -----
    ``normals`` ``(nu, nv, 3)``, ``curvedness`` ``(nu, nv)`` (1/world unit) and
    ``area_weights`` ``(nu, nv)`` (world units², trapezoid rule on ``|P_u × P_v|``, summing
    to the surface area) are computed on first access from one evaluation of the
    derivatives; degenerate points (a pole) take the surface's regularized limits.
    """

    def __init__(self, surface: Surface, steps=None):
        if not isinstance(surface, Surface):
            raise ValueError(
                f"surface must be a Surface (ruled, Coons or parametric), got "
                f"{type(surface).__name__}"
            )
        self.surface = surface
        self.steps = tuple(default_steps(surface) if steps is None else steps)
        self.u, self.v = surface.grid(self.steps)
        self.points, self.normals, self._size, self._bad = self._evaluate(
            self.u[:, None], self.v[None, :]
        )
        if not np.isfinite(self.normals).all(axis=-1).any():
            # every flattening needs normals somewhere: refuse here, in one place, instead of
            # a LinAlgError (or 0 faces) deep inside a method
            raise ValueError(
                "the surface is degenerate: it has no well-defined normal anywhere (its curves "
                "are collinear or it collapses to a line); place the curves apart"
            )
        self._curvedness = self._area = None

    @property
    def shape(self) -> tuple[int, int]:
        """``(nu, nv)``."""
        return len(self.u), len(self.v)

    def _evaluate(self, u, v):
        """Points, unit normals, ``|P_u × P_v|`` and the degenerate-point mask at broadcast
        parameters (one evaluation).

        Degenerate points (a pole) take the surface's regularized normal.
        """
        u, v = self.surface._check(u, v)
        p, pu, pv = self.surface._evaluate(u, v, 1)
        shape = p.shape[:-1]
        normals = np.empty(p.shape)
        size = np.empty(shape)
        bad = np.empty(shape, dtype=np.bool_)
        _unit_normals(
            *(np.require(d.reshape(-1, 3), np.float64, "CW") for d in (pu, pv)),  # 1 signature
            _DEGENERATE,
            normals.reshape(-1, 3),
            size.reshape(-1),
            bad.reshape(-1),
        )
        if bad.any():
            uu, vv = np.broadcast_arrays(u, v)
            normals[bad] = self.surface.normal(uu[bad], vv[bad])
        return np.ascontiguousarray(p), normals, size, bad

    def _second_order(self) -> None:
        # u, v broadcast (not a full grid each): a surface evaluates its curves once per line
        derivs = self.surface.derivatives(self.u[:, None], self.v[None, :])
        curved = np.empty(self.shape)
        _curvedness(
            *(np.ascontiguousarray(d.reshape(-1, 3), dtype=np.float64) for d in derivs),
            curved.reshape(-1),
        )
        bad = self._bad | ~np.isfinite(curved)
        if bad.any():
            u, v = np.broadcast_arrays(self.u[:, None], self.v[None, :])
            curved[bad] = self.surface.curvature(u[bad], v[bad]).curvedness
        self._curvedness = np.nan_to_num(curved, nan=0.0, posinf=0.0)

    @property
    def curvedness(self) -> np.ndarray:
        """Curvedness ``sqrt(k1² + k2²)``, shape ``(nu, nv)``, 1/world unit (cached)."""
        if self._curvedness is None:
            self._second_order()
        return self._curvedness

    @property
    def area_weights(self) -> np.ndarray:
        """Surface area represented by each sample, shape ``(nu, nv)``, world units²."""
        if self._area is None:
            self._area = self._size * _trapezoid(self.u)[:, None] * _trapezoid(self.v)[None, :]
        return self._area

    def with_focus(self, u0: float, v0: float):
        """Grid arrays with sample lines through the focus ``(u0, v0)``.

        A focus within ``1e-9`` of the range from a sample line uses it; an interior line
        within a quarter spacing is moved onto the focus; otherwise a line is inserted.
        The new lines cost one surface evaluation (none when the focus is on the grid).

        Returns
        -------
        u : ndarray (nu',)
        v : ndarray (nv',)
        points : ndarray (nu', nv', 3)
        normals : ndarray (nu', nv', 3)
        iu, iv : int
            Indices of the focus: ``u[iu] == u0``, ``v[iv] == v0``.
        """
        u, iu, mode_u = _place(self.u, float(u0))
        v, iv, mode_v = _place(self.v, float(v0))
        points, normals = self.points, self.normals
        if mode_u is None and mode_v is None:
            return u, v, points, normals, iu, iv
        for mode, k, axis in ((mode_u, iu, 0), (mode_v, iv, 1)):
            if mode == "insert":
                points = np.insert(points, k, 0.0, axis=axis)
                normals = np.insert(normals, k, 0.0, axis=axis)
        if points is self.points:
            points, normals = points.copy(), normals.copy()
        # one evaluation for the new row (u = u0, all v) and/or column (all u, v = v0)
        pu, pv = [], []
        if mode_u is not None:
            pu.append(np.full(len(v), u[iu]))
            pv.append(v)
        if mode_v is not None:
            pu.append(u)
            pv.append(np.full(len(u), v[iv]))
        p_new, n_new, _, _ = self._evaluate(np.concatenate(pu), np.concatenate(pv))
        if mode_u is not None:
            points[iu], normals[iu] = p_new[: len(v)], n_new[: len(v)]
            p_new, n_new = p_new[len(v) :], n_new[len(v) :]
        if mode_v is not None:
            points[:, iv], normals[:, iv] = p_new, n_new
        return u, v, points, normals, iu, iv


def _place(grid, x):
    """New grid containing ``x``, its index and how: None (on grid), "move" or "insert"."""
    span = grid[-1] - grid[0]
    k = int(np.argmin(np.abs(grid - x)))
    if abs(grid[k] - x) <= _SNAP * span:
        return grid, k, None
    spacing = np.diff(grid)
    if 0 < k < len(grid) - 1 and abs(grid[k] - x) <= _MOVE * min(spacing[k - 1], spacing[k]):
        grid = grid.copy()
        grid[k] = x
        return grid, k, "move"
    k = int(np.searchsorted(grid, x))
    return np.insert(grid, k, x), k, "insert"


def _trapezoid(x: np.ndarray) -> np.ndarray:
    w = np.zeros(len(x))
    d = np.diff(x)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    return w


def as_samples(surface, steps) -> SurfaceSamples:
    """``surface`` itself when it is a :class:`SurfaceSamples`, else new samples of it."""
    if isinstance(surface, SurfaceSamples):
        if steps is not None and tuple(float(s) for s in steps) != tuple(surface.steps):
            raise ValueError(
                "steps are fixed by the SurfaceSamples passed as surface; pass steps=None "
                "or build new SurfaceSamples(surface, steps)"
            )
        return surface
    return SurfaceSamples(surface, steps)
