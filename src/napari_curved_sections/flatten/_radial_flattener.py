"""The radial planes flattener (methods §4.3): :class:`RadialFlattener` and its focus frame.

Kept apart from :mod:`.radial`'s entry points (:func:`~.radial.flatten_radial`,
:func:`~.radial.coarse_steps`) so that the mesh flattener (:mod:`.mesh`), which builds on
this class, and ``flatten_radial``, which hands a mesh to it, do not import each other.
See :mod:`.radial` for the method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._budget import check_output_size
from .._validation import as_positive
from ..geometry.surface import Surface
from . import _radial_kernels as _k
from ._holes import drop_holes
from .flatmesh import FlatMesh
from .samples import default_steps

#: bytes per ray sample (xyz, uv, radius) and its stitched share
_RAY_BYTES = 6 * 8 + 64
#: full-quality angular step (degrees, thesis §5.5)
FULL_DTHETA = 0.5
#: coarsest angular step while dragging (degrees, thesis §5.5)
MAX_COARSE_DTHETA = 6.0
#: default mesh size when ``steps`` is not given (triangles)

# a focus within this fraction of a mesh edge of a vertex (or barycentric coordinate
# of an edge) starts from that vertex's (edge's) star
_SNAP = 1e-9
# points closer than this fraction of the mesh size are one point
_TOL = 1e-12
# fan limit at ray ends and the smallest 3D/flat area ratio of a face, see
# ``_radial_kernels.stitch``
_GAP_FACTOR = 4.0
_MIN_AREA_RATIO = 1e-3


def reference_direction(base: np.ndarray, n0: np.ndarray, reference) -> np.ndarray:
    """The unit tangent ``V_a`` at the focus: ``base`` (unit, ⟂ ``n0``) for no
    ``reference``, turned by an angle in degrees about ``n0``, or a 3D vector projected onto
    the tangent plane."""
    if reference is None:
        return base
    ref = np.asarray(reference, dtype=np.float64)
    if ref.ndim == 0:
        a = np.deg2rad(float(ref))
        if not np.isfinite(a):
            raise ValueError(f"reference angle must be finite degrees, got {reference!r}")
        return np.cos(a) * base + np.sin(a) * np.cross(n0, base)
    if ref.shape != (3,) or not np.isfinite(ref).all():
        raise ValueError(
            "reference must be None, an angle in degrees, or a finite 3D vector (z, y, x); "
            f"got {reference!r}"
        )
    t = ref - (ref @ n0) * n0
    if np.linalg.norm(t) <= 1e-9 * max(np.linalg.norm(ref), 1e-300):
        raise ValueError(
            "reference vector is (anti)parallel to the surface normal at the focus; "
            "give a direction along the surface"
        )
    return t / np.linalg.norm(t)


@dataclass(frozen=True)
class _Frame:
    """The focus as the traces see it: a point inside one mesh face."""

    star_face: np.ndarray  # (m,) faces around the focus ...
    star_edge: np.ndarray  # (m,) ... and their local edges not touching it
    point: np.ndarray  # (3,) on the mesh
    uv: np.ndarray  # (2,)
    normal: np.ndarray  # (3,) N_0, unit
    va: np.ndarray  # (3,) unit tangent reference direction
    vb: np.ndarray  # (3,) N_0 × V_a


class RadialFlattener:
    """Radial planes flattening of one surface at fixed mesh steps, reusable.

    Building it triangulates the surface and its edge adjacency (``O(F)``); each call
    then only traces rays, so interactive re-flattening while the focus moves is cheap.

    Parameters
    ----------
    surface : Surface
        The surface to flatten (treated as immutable).
    steps : (float, float), optional
        Parameter steps ``(du, dv)`` of the mesh the planes are traced through. Default:
        about :data:`DEFAULT_TRIANGLES` triangles, split between ``u`` and ``v`` in
        proportion to the surface's extent along each (cells of near-equal 3D aspect).
    dr : float, optional
        Sampling step along each ray, world units. Default: the mean mesh edge length.

    Attributes
    ----------
    steps : (float, float)
    vertices, faces, uv : ndarray
        The mesh ``(V, 3)``, ``(F, 3)``, ``(V, 2)``.
    dr : float
    """

    def __init__(self, surface: Surface, steps=None, *, dr=None):
        if not isinstance(surface, Surface):
            raise ValueError(
                f"surface must be a Surface (ruled, Coons or parametric), got {type(surface)}"
            )
        self.surface = surface
        self.steps = default_steps(surface) if steps is None else _as_steps(steps)
        gu, gv = surface.grid(self.steps)
        self._gu, self._gv = gu, gv
        self.vertices, self.faces, self.uv = surface.mesh_from_grid(gu, gv)
        self.nbr, self.nbr_edge = _k.edge_neighbours(self.faces, len(self.vertices))
        span = np.ptp(self.vertices, axis=0)
        self.scale = float(np.linalg.norm(span))
        if not np.isfinite(self.scale) or self.scale <= 0:
            raise ValueError("the surface is a single point (zero extent); nothing to flatten")
        ev = self.vertices.reshape(len(gu), len(gv), 3)
        edge_u = np.linalg.norm(np.diff(ev, axis=0), axis=-1)
        edge_v = np.linalg.norm(np.diff(ev, axis=1), axis=-1)
        self.edge_length = float(0.5 * (edge_u.mean() + edge_v.mean()))
        self.dr = self.edge_length if dr is None else as_positive(dr, "dr")
        if self.dr <= 0:
            raise ValueError("the mesh edges have zero length; the surface is degenerate")
        rays = math.ceil(360.0 / 45.0)  # the fewest rays a call can ask for
        check_output_size(
            rays * (8 + 2 * self.scale / self.dr) * _RAY_BYTES,
            "dr",
            self.dr,
            "the ray samples",
            exponent=-1,
        )
        self._cap = 8 + int(2 * self.scale / self.dr)

    @property
    def n_triangles(self) -> int:
        return len(self.faces)

    # ---- the focus frame ---------------------------------------------------------------
    def frame(self, focus, reference=None) -> _Frame:
        """Locate the focus in the mesh and build ``(N_0, V_a, V_b)`` (see ``flatten_radial``)."""
        u0, v0 = _as_focus(focus)
        s = self.surface
        u0, v0 = (float(x) for x in s._check(u0, v0))
        n0 = np.asarray(s.normal(u0, v0), dtype=np.float64)
        if not np.isfinite(n0).all():
            raise ValueError(f"the surface normal at the focus ({u0:g}, {v0:g}) is undefined")
        face, bary = self._locate(u0, v0)
        tri = self.faces[face]
        bary = np.where(bary <= _SNAP, 0.0, bary)
        bary /= bary.sum()
        point = bary @ self.vertices[tri]
        quv = bary @ self.uv[tri]
        point, star_face, star_edge = self._star(face, bary, point)
        va = self._reference(u0, v0, n0, reference)
        vb = np.cross(n0, va)
        return _Frame(star_face, star_edge, point, quv, n0, va, vb / np.linalg.norm(vb))

    def _locate(self, u0, v0) -> tuple[int, np.ndarray]:
        gu, gv = self._gu, self._gv
        nu, nv = len(gu), len(gv)
        i = int(np.clip(np.searchsorted(gu, u0, "right") - 1, 0, nu - 2))
        j = int(np.clip(np.searchsorted(gv, v0, "right") - 1, 0, nv - 2))
        al = float(np.clip((u0 - gu[i]) / (gu[i + 1] - gu[i]), 0.0, 1.0))
        be = float(np.clip((v0 - gv[j]) / (gv[j + 1] - gv[j]), 0.0, 1.0))
        cell = i * (nv - 1) + j
        # grid_faces: first block (a, b, c) covers al >= be, second (a, c, d) be >= al
        if al >= be:
            face, bary = cell, np.array([1.0 - al, al - be, be])
        else:
            face, bary = cell + (nu - 1) * (nv - 1), np.array([1.0 - be, al, be - al])
        return face, bary

    def _star(self, face, bary, point) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The focus point and the outer edges ``(faces (m,), local edges (m,))`` around it.

        At (or within ``_SNAP`` of) a vertex, the star is every face touching a vertex at
        that 3D position (a pole of a latitude/longitude sphere has a whole row of them),
        its outer edges those touching none of them; on an edge, the two faces sharing it
        minus that edge; inside a face, that face's three edges.
        """
        tol = _SNAP * self.edge_length
        near = np.flatnonzero(np.linalg.norm(self.vertices - point, axis=1) <= tol)
        faces = self.faces
        if len(near):
            hit = np.isin(faces, near)
            star = np.flatnonzero(hit.any(axis=1))
            h = hit[star]
            touch = h | np.roll(h, -1, axis=1)  # edge k touches the focus
            f, k = np.nonzero(~touch)
            return self.vertices[near[0]].copy(), star[f].astype(np.int64), k.astype(np.int64)
        zero = np.flatnonzero(bary <= _SNAP)
        if len(zero):
            # on the edge opposite the zero coordinate: local edge (z+1, z+2)
            k_on = (int(zero[0]) + 1) % 3
            fs, ks = [face, face], [(k_on + 1) % 3, (k_on + 2) % 3]
            g = int(self.nbr[face, k_on])
            if g >= 0:
                m = int(self.nbr_edge[face, k_on])
                fs += [g, g]
                ks += [(m + 1) % 3, (m + 2) % 3]
            return point, np.array(fs, dtype=np.int64), np.array(ks, dtype=np.int64)
        return point, np.full(3, face, dtype=np.int64), np.arange(3, dtype=np.int64)

    def _reference(self, u0, v0, n0, reference) -> np.ndarray:
        s = self.surface
        pu, pv = (np.asarray(x, float) for x in s._evaluate(*s._check(u0, v0), 1)[1:3])
        base = None
        # P_u, else P_u just inside the domain (a pole; evaluated only then), else P_v
        for cand in (pu, None, pv):
            if cand is None:
                cand = _nudged_pu(s, u0, v0)
            t = cand - (cand @ n0) * n0
            if np.linalg.norm(t) > 1e-9 * max(np.linalg.norm(cand), 1e-300):
                base = t / np.linalg.norm(t)
                break
        if base is None:  # no usable derivative: any tangent direction
            t = np.cross(n0, np.eye(3)[int(np.argmin(np.abs(n0)))])
            base = t / np.linalg.norm(t)
        return reference_direction(base, n0, reference)

    # ---- flattening ----------------------------------------------------------------------
    def __call__(self, focus, dtheta: float = FULL_DTHETA, reference=None) -> FlatMesh:
        """Flatten around ``focus``; see :func:`flatten_radial` for the parameters."""
        dtheta = as_positive(dtheta, "dtheta")
        if dtheta > 45.0:
            raise ValueError(f"dtheta must be at most 45 degrees, got {dtheta:g}")
        fr = self.frame(focus, reference)
        n_rays = int(np.ceil(360.0 / dtheta - 1e-9))
        check_output_size(
            float(n_rays) * self._cap * _RAY_BYTES,
            "dtheta",
            dtheta,
            "the radial rays",
            exponent=-1,
        )
        thetas = np.deg2rad(dtheta) * np.arange(n_rays)
        tol = _TOL * self.scale
        while True:
            cap = self._cap
            oxyz = np.empty((n_rays, cap, 3))
            ouv = np.empty((n_rays, cap, 2))
            orr = np.empty((n_rays, cap))
            on = np.empty(n_rays, dtype=np.int64)
            ostop = np.empty(n_rays, dtype=np.int64)
            _k.trace_rays(
                self.vertices,
                self.uv,
                self.faces,
                self.nbr,
                self.nbr_edge,
                fr.star_face,
                fr.star_edge,
                fr.point,
                fr.uv,
                fr.va,
                fr.vb,
                thetas,
                self.dr,
                tol,
                len(self.faces) + 8,
                oxyz,
                ouv,
                orr,
                on,
                ostop,
            )
            if not (ostop == _k.STOP_OVERFLOW).any():
                break
            self._cap = 2 * cap
        self._cap = int(1.25 * on.max()) + 8  # next call: about this long (retry if not)
        if on.sum() == 0:
            raise ValueError(
                "no radial curve leaves the focus into the surface (the focus is on a corner "
                "or the surface is degenerate there); move the focus inside"
            )
        offsets = np.empty(n_rays, dtype=np.int64)
        offsets[0] = 1
        np.cumsum(on[:-1], out=offsets[1:])
        offsets[1:] += 1
        nv = 1 + int(on.sum())
        xy, xyz, uv = np.empty((nv, 2)), np.empty((nv, 3)), np.empty((nv, 2))
        _k.gather(fr.point, fr.uv, thetas, oxyz, ouv, orr, on, offsets, xy, xyz, uv)
        faces = _k.stitch(xy, xyz, on, offsets, thetas, self.dr, _GAP_FACTOR, _MIN_AREA_RATIO)
        if len(faces) == 0:
            raise ValueError(
                "the radial curves around this focus do not span any triangle (only isolated "
                "rays leave the focus); move the focus inside the surface or use finer steps"
            )
        lines = _ray_lines(on, offsets)
        keep = on > 0
        flat = FlatMesh(
            xy=xy,
            xyz=xyz,
            uv=uv,
            faces=faces,
            method="radial",
            focus=(float(fr.uv[0]), float(fr.uv[1])),
            focus_xy=np.zeros(2),
            normal=fr.normal,
            lines=lines,
            info={
                "dtheta": float(dtheta),
                "steps": tuple(self.steps),
                "dr": self.dr,
                "n_mesh_triangles": self.n_triangles,
                "reference": fr.va,
                "tangent_b": fr.vb,
                "focus_xyz": fr.point,
                "ray_theta": np.rad2deg(thetas[keep]),
                "ray_stop": ostop[keep],
                "n_empty_rays": int((~keep).sum()),
            },
        )
        return drop_holes(flat, self.surface)


def _as_steps(steps) -> tuple[float, float]:
    try:
        du, dv = (float(s) for s in steps)
    except (TypeError, ValueError):
        raise ValueError(f"steps must be a pair (du, dv) of numbers, got {steps!r}") from None
    return as_positive(du, "steps[0] (du)"), as_positive(dv, "steps[1] (dv)")


def _as_focus(focus) -> tuple[float, float]:
    try:
        arr = np.asarray(focus, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"focus must be surface parameters (u, v), got {focus!r}") from None
    if arr.shape != (2,) or not np.isfinite(arr).all():
        raise ValueError(f"focus must be two finite surface parameters (u, v), got {focus!r}")
    return float(arr[0]), float(arr[1])


def _nudged_pu(surface, u0, v0) -> np.ndarray:
    (lo, hi), (vlo, vhi) = surface.u_range, surface.v_range
    du, dv = 1e-6 * (hi - lo), 1e-6 * (vhi - vlo)
    u = u0 + (du if u0 < 0.5 * (lo + hi) else -du)
    v = v0 + (dv if v0 < 0.5 * (vlo + vhi) else -dv)
    return np.asarray(surface.derivatives(u, v)[0], float)


def _ray_lines(on: np.ndarray, offsets: np.ndarray) -> list[np.ndarray]:
    """Vertex-index polylines ``[0, offsets[i], …]`` of every non-empty ray."""
    keep = np.flatnonzero(on > 0)
    lengths = on[keep] + 1
    ends = np.cumsum(lengths)
    starts = ends - lengths
    idx = np.arange(int(ends[-1]), dtype=np.int64) if len(ends) else np.zeros(0, np.int64)
    idx -= np.repeat(starts, lengths)  # position within its line
    idx = np.where(idx == 0, 0, np.repeat(offsets[keep] - 1, lengths) + idx)
    return [idx[a:b] for a, b in zip(starts.tolist(), ends.tolist(), strict=True)]
