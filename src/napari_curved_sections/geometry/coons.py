"""Free-form Coons surfaces through an ordered set of marker curves (methods §3).

Between consecutive boundary curves ``C_k``, ``C_{k+1}`` (u ∈ [0, 1] by normalized chord
length) and the two side splines ``S_0`` (through every curve's start) and ``S_1``
(through every end), patch ``k`` is the Hermite-blended Coons patch

    P(u, w) = C_k(u) f0(w) + C_{k+1}(u) f1(w) + S_0(v) f0(u) + S_1(v) f1(u)
              - [f0(u) f1(u)] [[P00, P01], [P10, P11]] [f0(w) f1(w)]ᵀ

with ``f0(t) = 1 - 3t² + 2t³``, ``f1 = 1 - f0`` and ``w`` the local v of the patch.

**A correction to the thesis — the side parameterization.** The thesis (methods §3)
builds ``S_0`` and ``S_1`` with their own chord-length knots and maps each patch's local
``w`` linearly onto their segments.
Then ``∂P/∂v`` at a join is ``f0(u) S_0' Δ0_k + f1(u) S_1' Δ1_k`` on one side and the same
with ``Δ0_{k+1}, Δ1_{k+1}`` on the other: unless the two sides' chords keep the same ratio,
the surface tangent — and the normal — jump at every join (not even G¹). Here both side
splines share one knot vector, the mean of the two sides' chord lengths, rescaled so that
``v ∈ [0, n-1]``; ``S_0`` and ``S_1`` are C² in that common ``v``, and since ``f0'``,
``f1'`` vanish at ``w = 0, 1``, the surface is exactly C¹ across joins. The joins sit at
``patch_knots`` (equal to 0, 1, …, n−1 when the curves are evenly spaced).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from ._kernels import coons_combine, coons_combine_grid, cubic_splines, hermite_blends
from .curves import MarkerCurve
from .surface import Surface

_NO_PATCH = np.empty(0, dtype=np.int64)  # hermite_blends over [0, 1] itself


class CoonsSurface(Surface):
    """Coons surface interpolating n ≥ 2 ordered boundary curves.

    Parameters
    ----------
    curves : sequence of MarkerCurve or array_like (n_i, 3)
        Boundary curves in order across the surface. Each curve after the first is
        reversed when its start is nearer to the previous curve's end than to that
        curve's start (automatic orientation).

    Attributes
    ----------
    curves : list of MarkerCurve
        The boundary curves after orientation.
    reversed : ndarray of bool, shape (n,)
        Which input curves were flipped.
    n_patches : int
        ``n - 1``.
    patch_knots : ndarray, shape (n,)
        Global ``v`` of each boundary curve (``patch_knots[0] == 0``,
        ``patch_knots[-1] == n - 1``).
    sides : tuple of CubicSpline
        ``S_0(v)`` and ``S_1(v)``, natural cubic splines in the global ``v``.

    Notes
    -----
    Parameters: ``u ∈ [0, 1]`` along the curves, ``v ∈ [0, n-1]`` across them.
    Derivatives are analytic (spline and blend derivatives), evaluated by numba kernels
    over the splines' coefficients.
    """

    def __init__(self, curves):
        try:
            items = list(curves)
        except TypeError:
            raise ValueError("curves must be a sequence of MarkerCurve objects") from None
        if len(items) < 2:
            raise ValueError(
                f"a Coons surface needs at least 2 boundary curves, got {len(items)}; "
                "add another curve"
            )
        items = [c if isinstance(c, MarkerCurve) else MarkerCurve(c) for c in items]
        self.reversed = np.zeros(len(items), dtype=bool)
        for k in range(1, len(items)):
            prev, cur = items[k - 1], items[k]
            start, end = prev.points[0], prev.points[-1]
            if np.linalg.norm(cur.points[0] - end) < np.linalg.norm(cur.points[0] - start):
                items[k] = cur.reversed()
                self.reversed[k] = True
        self.curves = items
        self.n_patches = len(items) - 1
        c0 = np.array([c.points[0] for c in items])
        c1 = np.array([c.points[-1] for c in items])
        chord = 0.5 * (
            np.linalg.norm(np.diff(c0, axis=0), axis=1)
            + np.linalg.norm(np.diff(c1, axis=0), axis=1)
        )
        scale = max(float(np.abs(np.concatenate([c0, c1])).max()), 1.0)
        if (chord <= 1e-12 * scale).any():
            k = int(np.flatnonzero(chord <= 1e-12 * scale)[0])
            raise ValueError(
                f"curves {k} and {k + 1} share both end points, so the patch between them "
                "has no width; move one curve or remove it"
            )
        tau = np.concatenate([[0.0], np.cumsum(chord)])
        self.patch_knots = tau * (self.n_patches / tau[-1])
        self.patch_knots[-1] = float(self.n_patches)
        self.sides = (
            CubicSpline(self.patch_knots, c0, bc_type="natural"),
            CubicSpline(self.patch_knots, c1, bc_type="natural"),
        )
        self._corners = np.stack([c0, c1])  # (2, n, 3): [start/end, curve]
        # the splines' coefficients for the evaluation kernels (curves in normalized u)
        self._curve_coef = _packed([c._spline for c in items], [c.knots[-1] for c in items])
        self._side_coef = _packed(self.sides, [1.0, 1.0])
        self.u_range = (0.0, 1.0)
        self.v_range = (0.0, float(self.n_patches))

    def __repr__(self) -> str:
        return f"CoonsSurface(n_curves={len(self.curves)}, reversed={self.reversed.tolist()})"

    def patch_of(self, v) -> tuple[np.ndarray, np.ndarray]:
        """Patch index ``k`` and local parameter ``w ∈ [0, 1]`` of global ``v``."""
        v = np.asarray(v, dtype=np.float64)
        k = np.clip(np.searchsorted(self.patch_knots, v, side="right") - 1, 0, self.n_patches - 1)
        width = self.patch_knots[k + 1] - self.patch_knots[k]
        return k, (v - self.patch_knots[k]) / width

    def _evaluate(self, u, v, order):
        shape = np.broadcast_shapes(u.shape, v.shape)
        uf = np.ascontiguousarray(u, dtype=np.float64).ravel()
        vf = np.ascontiguousarray(v, dtype=np.float64).ravel()
        k, _ = self.patch_of(vf)
        k = np.ascontiguousarray(k, dtype=np.int64)
        # every boundary curve once per u sample, every side once per v sample
        n_d = order + 1
        curve_d = np.empty((n_d, len(self.curves), uf.size, 3))
        cubic_splines(*self._curve_coef, uf, order, curve_d)
        side_d = np.empty((n_d, 2, vf.size, 3))
        cubic_splines(*self._side_coef, vf, order, side_d)
        fu = np.empty((n_d, 2, uf.size))
        hermite_blends(uf, _NO_PATCH, self.patch_knots, order, fu)
        fw = np.empty((n_d, 2, vf.size))
        hermite_blends(vf, k, self.patch_knots, order, fw)
        n_out = (1, 3, 6)[order]
        out = np.empty((n_out, int(np.prod(shape)), 3))
        if u.shape == (uf.size, 1) and v.shape == (1, vf.size):  # a grid u[:, None], v[None]
            coons_combine_grid(curve_d, side_d, fu, fw, k, self._corners, n_out, out)
        else:  # which u / v sample each output point uses (the broadcast as index maps)
            iu = np.broadcast_to(np.arange(uf.size).reshape(u.shape), shape).ravel()
            iv = np.broadcast_to(np.arange(vf.size).reshape(v.shape), shape).ravel()
            coons_combine(curve_d, side_d, fu, fw, k, self._corners, iu, iv, n_out, out)
        return [o.reshape(shape + (3,)) for o in out]

    def _step_probes(self):
        # methods §3: the boundary curves set du, the side curves S_0, S_1 set dv
        return np.array([0.0, 1.0]), self.patch_knots.copy()


def _packed(splines, scales) -> tuple[np.ndarray, ...]:
    """Breakpoints, coefficients, offsets and parameter scales of ``CubicSpline`` objects
    in the layout of :func:`._kernels.cubic_splines`."""
    knots = np.concatenate([s.x for s in splines])
    coef = np.ascontiguousarray(np.concatenate([s.c for s in splines], axis=1), dtype=np.float64)
    starts = np.concatenate([[0], np.cumsum([len(s.x) for s in splines])]).astype(np.int64)
    return knots, coef, starts, np.asarray(scales, dtype=np.float64)
