"""The surface protocol shared by ruled, Coons and parametric surfaces (methods §2–§3).

A surface maps parameters ``(u, v)`` in ``u_range × v_range`` to world points ``(..., 3)``
in napari order ``(z, y, x)``. ``u`` and ``v`` broadcast against each other, so
``surface(u[:, None], v[None, :])`` evaluates a grid. Subclasses implement
``_evaluate(u, v, order)``; everything else (normals, fundamental forms, curvature,
meshes, step sizes) is derived here once.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from .._budget import MESH_BYTES_PER_VERTEX, check_output_size
from .._validation import as_positive, in_range
from .grids import grid_faces

# |P_u × P_v| below this fraction of |P_u|² + |P_v|² marks a degenerate parameterization
# (e.g. the pole of a latitude/longitude sphere); normals/curvature are then taken at a
# point nudged into the domain by a fraction of the parameter range: tiny for the normal
# (a limit direction), larger for curvature, which divides by |P_u × P_v|² and so needs
# the derivatives well resolved (curvature is continuous, so a nearby value is the limit).
_DEGENERATE = 1e-12
_NUDGE_NORMAL = 1e-7
_NUDGE_CURVATURE = 2e-3


@dataclass(frozen=True)
class Curvature:
    """Curvature of a surface at parameter points (methods §3, thesis §2.3.2).

    Attributes
    ----------
    mean : ndarray
        Mean curvature H (sign follows the normal ``P_u × P_v``), 1/world unit.
    gaussian : ndarray
        Gaussian curvature K, 1/world unit².
    k1, k2 : ndarray
        Principal curvatures ``H ∓ sqrt(H² − K)`` (``k1 <= k2``).
    curvedness : ndarray
        ``sqrt(4H² − 2K) = sqrt(k1² + k2²)``, the weight of the optimal plane (methods §4.5).
    """

    mean: np.ndarray
    gaussian: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    curvedness: np.ndarray


class Surface(ABC):
    """Base class: a parametric surface over a rectangle of parameters."""

    u_range: tuple[float, float]
    v_range: tuple[float, float]
    #: True when some parameters are not backed by data (holes, see :meth:`mask`)
    masked: bool = False

    def mask(self, u, v) -> np.ndarray:
        """True where ``(u, v)`` is backed by data (everywhere, unless ``masked``)."""
        u, v = np.asarray(u, float), np.asarray(v, float)
        return np.ones(np.broadcast_shapes(u.shape, v.shape), dtype=bool)

    # ---- evaluation ------------------------------------------------------------------
    @abstractmethod
    def _evaluate(self, u: np.ndarray, v: np.ndarray, order: int) -> list[np.ndarray]:
        """Return ``[P]`` (order 0), ``[P, Pu, Pv]`` (1) or ``[P, Pu, Pv, Puu, Puv, Pvv]`` (2).

        ``u`` and ``v`` are validated float arrays that broadcast together; every output
        has the broadcast shape plus a trailing axis of 3.
        """

    def _check(self, u, v) -> tuple[np.ndarray, np.ndarray]:
        u = in_range(u, *self.u_range, "u")
        v = in_range(v, *self.v_range, "v")
        try:
            np.broadcast_shapes(u.shape, v.shape)
        except ValueError:
            raise ValueError(
                f"u of shape {u.shape} and v of shape {v.shape} do not broadcast together"
            ) from None
        return u, v

    def __call__(self, u, v) -> np.ndarray:
        """World points ``(..., 3)`` at parameters ``(u, v)`` (broadcast together)."""
        return self._evaluate(*self._check(u, v), 0)[0]

    def derivatives(self, u, v) -> tuple[np.ndarray, ...]:
        """Partial derivatives ``(P_u, P_v, P_uu, P_uv, P_vv)``, each ``(..., 3)``."""
        return tuple(self._evaluate(*self._check(u, v), 2)[1:])

    def normal(self, u, v) -> np.ndarray:
        """Unit normals ``P_u × P_v / |P_u × P_v|`` ``(..., 3)``.

        Where the parameterization degenerates (a pole), the limit from inside the
        domain is returned instead of NaN.
        """
        _, pu, pv = self._regular(*self._check(u, v), 1, _NUDGE_NORMAL)
        n = np.cross(pu, pv)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def curvature(self, u, v) -> Curvature:
        """Mean, Gaussian and principal curvatures and curvedness at ``(u, v)``."""
        return curvature_from_derivatives(
            *self._regular(*self._check(u, v), 2, _NUDGE_CURVATURE)[1:]
        )

    def _regular(self, u, v, order: int, nudge: float) -> list[np.ndarray]:
        """``_evaluate`` with degenerate points (see ``_DEGENERATE``) re-evaluated at a
        point nudged into the domain by ``nudge`` of the parameter range."""
        out = self._evaluate(u, v, order)
        pu, pv = out[1], out[2]
        cross = np.linalg.norm(np.cross(pu, pv), axis=-1)
        scale = np.einsum("...i,...i", pu, pu) + np.einsum("...i,...i", pv, pv)
        bad = cross <= _DEGENERATE * scale
        if not bad.any():
            return out
        ub, vb = (np.broadcast_to(a, bad.shape)[bad].copy() for a in (u, v))
        for arr, (lo, hi) in ((ub, self.u_range), (vb, self.v_range)):
            mid, step = 0.5 * (lo + hi), nudge * (hi - lo)
            arr += np.where(arr < mid, step, -step)
        fixed = self._evaluate(ub, vb, order)
        full = [np.array(np.broadcast_to(a, bad.shape + (3,))) for a in out]
        for a, f in zip(full, fixed, strict=True):
            a[bad] = f
        return full

    # ---- sampling --------------------------------------------------------------------
    def grid(self, steps) -> tuple[np.ndarray, np.ndarray]:
        """Parameter samples ``(u (nu,), v (nv,))`` no coarser than ``steps = (du, dv)``.

        Each range is split into ``ceil(range / step)`` equal intervals, so both ends are
        always included.
        """
        try:
            du, dv = (float(s) for s in steps)
        except (TypeError, ValueError):
            raise ValueError(f"steps must be a pair (du, dv) of numbers, got {steps!r}") from None
        du, dv = as_positive(du, "steps[0] (du)"), as_positive(dv, "steps[1] (dv)")
        counts = [
            max(math.ceil((hi - lo) / d - 1e-9), 1)
            for (lo, hi), d in ((self.u_range, du), (self.v_range, dv))
        ]
        for n, d in zip(counts, (du, dv), strict=True):
            if n > 1_000_000:
                raise ValueError(f"step {d:g} gives {n} intervals; use a larger step")
        # the one size estimate of every flattening built on this grid, before allocating
        vertices = float(counts[0] + 1) * float(counts[1] + 1)
        check_output_size(
            vertices * MESH_BYTES_PER_VERTEX, "steps", (du, dv), "the surface grid", exponent=-2
        )
        return tuple(
            np.linspace(lo, hi, n + 1)
            for (lo, hi), n in zip((self.u_range, self.v_range), counts, strict=True)
        )

    def mesh(self, nu: int, nv: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Triangulate a regular ``nu × nv`` grid of parameter samples.

        Returns
        -------
        vertices : ndarray, shape (nu*nv, 3)
            Vertex ``i * nv + j`` is the surface at ``(u_i, v_j)``.
        faces : ndarray, shape (2*(nu-1)*(nv-1), 3), int
            Counter-clockwise in (u, v), so face normals agree with ``P_u × P_v``.
        uv : ndarray, shape (nu*nv, 2)
            The parameters of each vertex.
        """
        nu, nv = int(nu), int(nv)
        if nu < 2 or nv < 2:
            raise ValueError(f"mesh needs at least 2 samples per direction, got {nu} × {nv}")
        u = np.linspace(*self.u_range, nu)
        v = np.linspace(*self.v_range, nv)
        return self.mesh_from_grid(u, v)

    def mesh_from_grid(self, u, v) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Like :meth:`mesh`, on given increasing parameter samples ``u`` (nu,), ``v`` (nv,)."""
        u, v = self._check(np.asarray(u, float)[:, None], np.asarray(v, float)[None, :])
        nu, nv = u.shape[0], v.shape[1]
        vertices = self._evaluate(u, v, 0)[0].reshape(-1, 3)
        uv = np.stack(np.broadcast_arrays(u, v), axis=-1).reshape(-1, 2)
        return vertices, grid_faces(nu, nv), uv

    def optimal_steps(self, voxel_size: float) -> tuple[float, float]:
        """Largest parameter steps ``(du, dv)`` faithful at ``voxel_size`` (methods §3, §5.5).

        The isoparametric curves at the probe parameters (the boundary curves for a Coons
        surface) are sampled with halving steps until every triangle of three consecutive
        samples has a height below ``voxel_size``; the smallest step over all probes wins.
        """
        h = as_positive(voxel_size, "voxel_size")
        probe_u, probe_v = self._step_probes()
        probe_u, probe_v = np.asarray(probe_u, float), np.asarray(probe_v, float)
        # all isocurves of one direction in one evaluation: samples (n+1, probes, 3)
        du = _halving_step(
            lambda s: self._evaluate(s[:, None], probe_v[None, :], 0)[0], self.u_range, h
        )
        dv = _halving_step(
            lambda s: self._evaluate(probe_u[None, :], s[:, None], 0)[0], self.v_range, h
        )
        return du, dv

    def _step_probes(self) -> tuple[np.ndarray, np.ndarray]:
        """Parameters ``(u values, v values)`` of the isocurves that set the steps."""
        return np.linspace(*self.u_range, 5), np.linspace(*self.v_range, 5)


def curvature_from_derivatives(pu, pv, puu, puv, pvv) -> Curvature:
    """Curvatures from the first and second fundamental forms (thesis §2.3)."""
    e = np.einsum("...i,...i", pu, pu)
    f = np.einsum("...i,...i", pu, pv)
    g = np.einsum("...i,...i", pv, pv)
    n = np.cross(pu, pv)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    ll = np.einsum("...i,...i", puu, n)
    mm = np.einsum("...i,...i", puv, n)
    nn = np.einsum("...i,...i", pvv, n)
    det1 = e * g - f * f
    k = (ll * nn - mm * mm) / det1
    h = (e * nn + g * ll - 2.0 * f * mm) / (2.0 * det1)
    root = np.sqrt(np.maximum(h * h - k, 0.0))
    return Curvature(
        mean=h,
        gaussian=k,
        k1=h - root,
        k2=h + root,
        curvedness=np.sqrt(np.maximum(4.0 * h * h - 2.0 * k, 0.0)),
    )


def _halving_step(curves, span: tuple[float, float], height: float) -> float:
    """Smallest over the isocurves of the step at which each first passes the height test.

    ``curves(s)`` evaluates every isocurve at parameters ``s`` (k,) → (k, probes, 3). Each
    curve's step is the first of span/2, span/4, ... whose sample triangles are all lower
    than ``height``; all curves are halved together until each has passed once.
    """
    lo, hi = span
    n, first = 2, None  # first: per curve, the first n that passed (0: not yet)
    while n < 2**20:
        ok = _triple_heights(curves(np.linspace(lo, hi, n + 1))).max(axis=0) < height
        first = np.where(ok, n, 0) if first is None else np.where((first == 0) & ok, n, first)
        if (first > 0).all():
            return float((hi - lo) / first.max())
        n *= 2
    return float((hi - lo) / n)


def _triple_heights(p: np.ndarray) -> np.ndarray:
    """Height over the base ``p[i-1] p[i+1]`` of each triangle of consecutive samples."""
    a, m, b = p[:-2], p[1:-1], p[2:]
    ab = b - a
    base = np.linalg.norm(ab, axis=-1)
    area2 = np.linalg.norm(np.cross(m - a, ab), axis=-1)
    # a zero base (a curve doubling back onto itself) counts as the full excursion
    return np.where(
        base > 0, area2 / np.where(base > 0, base, 1.0), np.linalg.norm(m - a, axis=-1)
    )
