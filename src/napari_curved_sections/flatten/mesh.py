"""Parallel and radial planes flattening of a triangle mesh (methods §10.2, §4.2, §4.3).

The thesis's methods need only plane sections, which a mesh gives exactly: the crossings of
a plane with the mesh's edges, chained through the faces (``_mesh_kernels.walk_plane``).

Parallel planes (:func:`flatten_mesh_parallel`), with focus ``P_0`` (on the mesh, normal
``N_0``) and plane normal ``N_p``:

* the reference curve is the section through ``P_0`` by the plane spanned by ``N_p`` and
  ``N_0`` (it crosses the planes at right angles at the focus), kept while ``N_p · x``
  grows away from the focus (where it turns back the planes would repeat); it is sampled
  every ``ds`` of its arc length, ``M_j``, and flattened by curve flattening (§4.1), the
  focus at ``(0, 0)`` and its tangent there along ``+xy[:, 0]``;
* the section ``C_j`` is the piece of ``{N_p · x = N_p · M_j}`` through ``M_j`` (a plane
  that cuts the patch in several pieces keeps that one, counted in ``info``), resampled in
  equal steps of arc length on each side of ``M_j`` — the same number of steps on every
  section, at most ``ds`` on the longest — and laid on the line through ``M'_j`` along
  ``+xy[:, 1]``, each vertex at its signed polyline arc length from ``M_j`` (so flat
  lengths along every section equal the 3D polyline lengths); positive along
  ``N_0 × (reference tangent)``, so the flat map keeps the mesh's orientation;
* the samples form a grid (section ``j``, step ``k``) like the parametric method's, whose
  transversal lines play the isocurves' part (on the hemisphere: the meridians); each cell
  gives two triangles (``_mesh_kernels.grid_faces``), leaving out collapsed ones and those
  bridging a ragged boundary (an edge longer than four steps). A regular grid matters: a
  piecewise-linear map's distortion converges to the exact mean at second order on it, at
  first order on an irregular triangulation of the same points.

On the triangulated unit hemisphere with the focus on the equator and ``N_p`` the polar
axis this is the sinusoidal projection (mean distortion 1.2290), as on the parametric one.

Radial planes (:class:`MeshRadialFlattener`) reuse the parametric method's tracing and
stitching (``_radial_kernels``) on the mesh itself.

``focus`` is a 3D world point (the nearest point of the mesh is used) or None (the point
of the mesh nearest its area centroid). Vertex ``uv`` are the mesh's Tutte parameters.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_finite, as_positive
from ..geometry.mesh_surface import MeshSurface
from . import _kernels
from . import _mesh_kernels as _mk
from ._radial_flattener import FULL_DTHETA, RadialFlattener, reference_direction
from .curve import flatten_curve
from .flatmesh import FlatMesh
from .plane import OptimalPlane, plane_basis

# |N_p × N_0| below this: the plane through the focus is tangent to the mesh there.
_TANGENT = 1e-6
# triangles with an edge longer than this many ``ds`` are not made (ragged boundaries)
_GAP_FACTOR = 4.0
# smallest 3D/flat area ratio of a face (and its inverse)
_MIN_AREA_RATIO = 1e-3
# barycentric nudge of the focus into its face's interior
_NUDGE = 1e-7


def mesh_focus(mesh: MeshSurface, focus) -> tuple[int, np.ndarray, np.ndarray]:
    """``(face, bary, point)`` of the focus: nearest mesh point to a 3D point, or to the
    area centroid (None). A pair is taken as the mesh's ``(u, v)`` (Tutte) parameters."""
    if focus is None:
        return mesh.closest_point(mesh.area_centroid())
    arr = np.asarray(focus, dtype=np.float64)
    if arr.shape == (2,):
        return mesh.closest_point(mesh.point_at_uv(arr))
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise ValueError(
            f"focus must be a 3D world point (z, y, x) on or near the mesh, or None; got {focus!r}"
        )
    return mesh.closest_point(arr)


def mesh_optimal_plane(mesh: MeshSurface, focus_uv=(0.0, 0.0), weighted: bool = True):
    """The thesis's plane on a mesh (methods §4.5): smallest eigenvector of ``AᵀA``, rows
    ``curvedness_f · sqrt(area_f) · N_f`` over the faces (unit weights on a flat mesh)."""
    w = np.sqrt(mesh.face_areas)
    use = bool(weighted)
    if use:
        wc = w * mesh.curvedness
        if (wc**2).sum() <= 1e-12 * max((w**2).sum(), 1e-300):
            use = False
        else:
            w = wc
    a = mesh.face_normals * w[:, None]
    lam, vec = plane_basis(a.T @ a)
    return OptimalPlane(
        normal=vec[0].copy(),
        eigenvalues=lam,
        eigenvectors=vec,
        focus=(float(focus_uv[0]), float(focus_uv[1])),
        weighted=use,
        n_samples=mesh.n_faces,
        info={"objective": "curvedness", "area_weighted": True, "evaluations": 0},
    )


class _Walker:
    """Plane sections of one mesh (buffers sized by the face count)."""

    def __init__(self, mesh: MeshSurface):
        self.m = mesh
        self.verts = np.ascontiguousarray(mesh.vertices)
        self.uvs = np.ascontiguousarray(mesh.uv)
        self.faces = np.ascontiguousarray(mesh.faces)
        self.nbr = np.ascontiguousarray(mesh.nbr)
        self.nbr_edge = np.ascontiguousarray(mesh.nbr_edge)
        cap = mesh.n_faces + 8
        self.bx, self.bu = np.empty((cap, 3)), np.empty((cap, 2))
        self.bf = np.empty(cap, dtype=np.int64)

    def section(self, dist, c, face, point, uv, positive):
        """The section ``dist · x = c`` through ``point`` in ``face``: ``(xyz, uv, faces,
        signed arc, closed, ok)``, ordered by arc length, ``point`` at arc 0. ``faces[i]``
        is the face of the segment from vertex ``i`` to ``i + 1``."""
        k0, k1 = _mk.crossed_edges(self.faces, dist, c, face)
        if k0 < 0 or k1 < 0:
            return None
        halves = []
        closed = False
        for k in (k0, k1):
            n, code = _mk.walk_plane(
                self.verts,
                self.uvs,
                self.faces,
                self.nbr,
                self.nbr_edge,
                dist,
                c,
                face,
                k,
                self.bx,
                self.bu,
                self.bf,
            )
            closed |= code == _mk.WALK_CLOSED
            halves.append((self.bx[:n].copy(), self.bu[:n].copy(), self.bf[:n].copy()))
        (xa, ua, fa), (xb, ub, fb) = halves
        if len(xa) and (xa[0] - point) @ positive < (xb[0] - point) @ positive:
            (xa, ua, fa), (xb, ub, fb) = (xb, ub, fb), (xa, ua, fa)
        # xa: the positive half
        xyz = np.concatenate([xb[::-1], point[None], xa])
        uvv = np.concatenate([ub[::-1], uv[None], ua])
        seg_faces = np.concatenate([fb[::-1], fa])  # segment i: between vertex i and i + 1
        d = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(d)])
        arc -= arc[len(xb)]
        if closed:  # each half keeps half the loop: cut opposite the start
            half = 0.5 * (arc[-1] - arc[0])
            keep = np.abs(arc) <= half
            xyz, uvv, arc = xyz[keep], uvv[keep], arc[keep]
            idx = np.flatnonzero(keep)
            seg_faces = seg_faces[idx[:-1]]
        return xyz, uvv, seg_faces, arc, closed


def _resample(xyz, uvv, arc, n_neg, n_pos):
    """``n_neg`` equal steps of arc length on the negative half, ``n_pos`` on the positive
    one (vertex ``n_neg`` at arc 0); the flat coordinate is the cumulative chord length from
    arc 0, so flat lengths along the section are the 3D polyline lengths."""
    s = np.concatenate(
        [np.linspace(arc[0], 0.0, n_neg + 1), np.linspace(0.0, arc[-1], n_pos + 1)[1:]]
    )
    p = np.stack([np.interp(s, arc, xyz[:, i]) for i in range(3)], 1)
    q = np.stack([np.interp(s, arc, uvv[:, i]) for i in range(2)], 1)
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    return p, q, chord - chord[n_neg]


def flatten_mesh_parallel(mesh: MeshSurface, focus=None, *, normal=None, angle=0.0, steps=None):
    """Parallel planes flattening of a disk-topology mesh (see the module notes).

    Parameters
    ----------
    mesh : MeshSurface
    focus : array_like (3,), (2,) or None
        A 3D world point (the nearest mesh point is used), the mesh's ``(u, v)``, or None
        (nearest the area centroid).
    normal : None, OptimalPlane or array_like (3,)
        ``N_p``; None: :func:`mesh_optimal_plane` (the curvedness heuristic).
    angle : float
        Degrees, as in :func:`~.parallel.flatten_parallel`.
    steps : float or (float, float), optional
        World spacing of the planes (along the reference) and of the vertices along each
        section; default the mesh's mean edge length.

    Returns
    -------
    FlatMesh
        ``method="parallel"``; ``lines`` the sections, ``reference`` the reference curve,
        ``normal`` ``N_p``. ``info``: ``steps``, ``angle``, ``plane``, ``focus_xyz``,
        ``n_planes``, ``n_cut_twice`` (planes that cut the patch in more than one piece:
        only the piece through the reference is laid out), ``n_closed``, ``n_flipped``.
    """
    from ..geometry.vectors import rotate_about as _rotate
    from ..geometry.vectors import unit_normal as _check_vector

    face0, bary0, p0 = mesh_focus(mesh, focus)
    # strictly inside its face (a focus on a vertex or an edge would start both halves of a
    # section on the same side): moved by 1e-7 of the face, far below any sampling step
    bary0 = (1.0 - _NUDGE) * bary0 + _NUDGE / 3.0
    p0 = bary0 @ mesh.vertices[mesh.faces[face0]]
    n0 = mesh.normal_at(face0, bary0)
    uv0 = mesh.uv_of(face0, bary0)
    ang = as_finite(angle, "angle")
    ds_ref, ds_sec = _steps(mesh, steps)
    plane = None
    if normal is None:
        normal = mesh_optimal_plane(mesh, uv0)
    if isinstance(normal, OptimalPlane):
        plane = normal
        n_p = plane.rotated(ang)
    else:
        n_p = _rotate(_check_vector(normal), n0, np.deg2rad(ang))
    cross = np.cross(n_p, n0)
    if np.linalg.norm(cross) < _TANGENT:
        raise ValueError(
            "the plane through the focus is tangent to the mesh there (N_p is parallel to the "
            "surface normal); choose another plane normal or angle, or move the focus"
        )
    walker = _Walker(mesh)
    # reference: the section by the plane spanned by N_p and N_0, growing along N_p
    m_ref = cross / np.linalg.norm(cross)
    dist_m = np.ascontiguousarray(mesh.vertices @ m_ref)
    r0 = n_p - (n_p @ n0) * n0
    r0 /= np.linalg.norm(r0)
    ref = walker.section(dist_m, float(m_ref @ p0), face0, p0, uv0, r0)
    if ref is None:
        raise ValueError("no section of the mesh passes through the focus; move the focus")
    rxyz, ruv, rfaces, rarc, _ = ref
    c_ref = rxyz @ n_p
    j0 = int(np.argmin(np.abs(rarc)))
    lo, hi = j0, j0
    while hi + 1 < len(c_ref) and c_ref[hi + 1] > c_ref[hi]:
        hi += 1
    while lo - 1 >= 0 and c_ref[lo - 1] < c_ref[lo]:
        lo -= 1
    rxyz, ruv, rarc = rxyz[lo : hi + 1], ruv[lo : hi + 1], rarc[lo : hi + 1]
    rfaces = rfaces[lo:hi]
    if len(rxyz) < 2:
        raise ValueError(
            "the reference curve through the focus has no length across the planes; move the "
            "focus or choose another plane normal"
        )
    # reference samples every ds_ref of arc length (plus the ends), their faces and normals
    s = np.unique(
        np.concatenate(
            [
                [rarc[0]],
                np.arange(math.ceil(rarc[0] / ds_ref), math.floor(rarc[-1] / ds_ref) + 1) * ds_ref,
                [rarc[-1]],
            ]
        )
    )
    keep = (np.abs(s - rarc[0]) > 1e-3 * ds_ref) & (np.abs(rarc[-1] - s) > 1e-3 * ds_ref)
    keep |= (s == rarc[0]) | (s == rarc[-1]) | np.isclose(s, 0.0, atol=1e-12 * ds_ref)
    s = s[keep]
    seg = np.clip(np.searchsorted(rarc, s, side="right") - 1, 0, len(rfaces) - 1)
    m_pts = np.stack([np.interp(s, rarc, rxyz[:, i]) for i in range(3)], 1)
    m_uv = np.stack([np.interp(s, rarc, ruv[:, i]) for i in range(2)], 1)
    m_faces = rfaces[seg]
    jf = int(np.argmin(np.abs(s)))
    m_pts[jf], m_uv[jf] = p0, uv0
    m_faces[jf] = face0
    m_bary = np.stack(
        [_barycentric(m_pts[j], mesh.vertices[mesh.faces[m_faces[j]]]) for j in range(len(s))]
    )
    m_norm = np.stack([mesh.normal_at(m_faces[j], m_bary[j]) for j in range(len(s))])
    m_norm[jf] = n0
    ref_xy = _flat_reference(m_pts, m_norm, jf, r0, n0)
    # tangent of the reference at each sample (central chord)
    tang = np.gradient(m_pts, axis=0)
    tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-300)
    dist_p = np.ascontiguousarray(mesh.vertices @ n_p)
    secs = []
    n_closed = 0
    for j in range(len(s)):
        positive = np.cross(m_norm[j], tang[j])
        sec = walker.section(
            dist_p, float(n_p @ m_pts[j]), int(m_faces[j]), m_pts[j], m_uv[j], positive
        )
        if sec is None:  # the plane only touches the mesh at M_j
            sec = (m_pts[j][None], m_uv[j][None], None, np.zeros(1), False)
        n_closed += int(sec[4])
        secs.append(sec)
    # every section gets the same number of samples per half (equal fractions of its arc
    # length): the grid of the parametric method, whose transversal lines are the
    # isocurves — on the hemisphere exactly the meridians
    n_neg = max(1, math.ceil(max(-sec[3][0] for sec in secs) / ds_sec - 1e-9))
    n_pos = max(1, math.ceil(max(sec[3][-1] for sec in secs) / ds_sec - 1e-9))
    nb_ = n_neg + n_pos + 1
    xyz = np.empty((len(s) * nb_, 3))
    uv = np.empty((len(s) * nb_, 2))
    xy = np.empty((len(s) * nb_, 2))
    for j, (sxyz, suv, _, sarc, _) in enumerate(secs):
        rows = slice(j * nb_, (j + 1) * nb_)
        if len(sarc) == 1:
            xyz[rows], uv[rows], y = sxyz[0], suv[0], np.zeros(nb_)
        else:
            xyz[rows], uv[rows], y = _resample(sxyz, suv, sarc, n_neg, n_pos)
        xy[rows, 0] = ref_xy[j, 0]
        xy[rows, 1] = ref_xy[j, 1] + y
    index = np.arange(len(s) * nb_, dtype=np.int64).reshape(len(s), nb_)
    gap = _GAP_FACTOR * max(ds_ref, ds_sec)
    faces = _mk.grid_faces(xy, xyz, index, gap, _MIN_AREA_RATIO)
    if len(faces) == 0:
        raise ValueError(
            "the sections do not span any triangle; use a smaller step or move the focus"
        )
    # sections (and the reference) as lines, without repeated points of collapsed halves
    lines = []
    for j in range(len(s)):
        row = index[j]
        step = np.linalg.norm(np.diff(xyz[row], axis=0), axis=1) > 0
        keep = np.concatenate([[True], step])
        if keep.sum() > 1:
            lines.append(row[keep])
    reference = index[:, n_neg].copy()
    flat = FlatMesh(
        xy=xy,
        xyz=xyz,
        uv=uv,
        faces=faces,
        method="parallel",
        focus=(float(uv0[0]), float(uv0[1])),
        focus_xy=np.zeros(2),
        normal=n_p,
        lines=lines,
        reference=reference,
        info={
            "steps": (ds_ref, ds_sec),
            "angle": ang,
            "plane": plane,
            "focus_xyz": p0,
            "reference": "mesh",
            "n_planes": len(s),
            "n_cut_twice": _cut_twice(mesh, dist_p, m_pts @ n_p),
            "n_closed": n_closed,
            "crossing_angle": 90.0,
        },
    )
    flat.info["n_flipped"] = int(_kernels.count_flipped(flat.xy, flat.faces, 1e-14))
    return flat


def _steps(mesh, steps) -> tuple[float, float]:
    if steps is None:
        return mesh.edge_length, mesh.edge_length
    arr = np.atleast_1d(np.asarray(steps, dtype=np.float64))
    if arr.shape not in ((1,), (2,)):
        raise ValueError(f"steps must be a world spacing or a pair of them, got {steps!r}")
    a = as_positive(arr[0], "steps[0]")
    b = as_positive(arr[-1], "steps[1]")
    for x in (a, b):
        if x < 1e-3 * mesh.edge_length:
            raise ValueError(
                f"steps {x:g} is far below the mesh's edge length {mesh.edge_length:g}; use a "
                "spacing of at least a tenth of it"
            )
    return a, b


def _barycentric(p, tri):
    a, b, c = tri
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = v0 @ v0, v0 @ v1, v1 @ v1
    d20, d21 = v2 @ v0, v2 @ v1
    den = d00 * d11 - d01 * d01
    if den == 0:
        return np.array([1.0, 0.0, 0.0])
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.array([1.0 - v - w, v, w])


def _flat_reference(pts, normals, jf, r0, n0) -> np.ndarray:
    """Curve flattening of the reference samples, the focus at (0, 0), the reference's
    central chord there mapped to its tangent-plane direction in the frame ``(r0, n0 × r0)``
    (so ``r0`` runs along ``+xy[:, 0]``)."""
    xy = flatten_curve(pts, normals)
    s0 = np.cross(n0, r0)
    lo, hi = max(jf - 1, 0), min(jf + 1, len(pts) - 1)
    c3 = pts[hi] - pts[lo]
    want = math.atan2(c3 @ s0, c3 @ r0)
    c2 = xy[hi] - xy[lo]
    have = math.atan2(c2[1], c2[0])
    rot = want - have
    c, s = math.cos(rot), math.sin(rot)
    d = xy - xy[jf]
    return np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], 1)


def _cut_twice(mesh, dist, cs) -> int:
    """Planes ``dist · x = c`` crossing the boundary more than twice (several pieces)."""
    b = mesh.boundary
    d0, d1 = dist[b], dist[np.roll(b, -1)]
    lo, hi = np.minimum(d0, d1), np.maximum(d0, d1)
    crossings = (lo[None, :] < cs[:, None]) & (cs[:, None] <= hi[None, :])
    return int((crossings.sum(axis=1) > 2).sum())


class MeshRadialFlattener(RadialFlattener):
    """Radial planes flattening of a :class:`MeshSurface` (methods §4.3 on the mesh itself).

    Same tracing and stitching as the parametric :class:`RadialFlattener`; the focus is a
    3D point (or the mesh ``(u, v)``, or None), ``V_a`` defaults to the mesh's longest
    principal axis projected onto the tangent plane.
    """

    def __init__(self, mesh: MeshSurface, steps=None, *, dr=None):
        if not isinstance(mesh, MeshSurface):
            raise ValueError(f"mesh must be a MeshSurface, got {type(mesh).__name__}")
        self.surface = mesh
        self.steps = ()
        self.vertices = np.ascontiguousarray(mesh.vertices)
        self.faces = np.ascontiguousarray(mesh.faces)
        self.uv = np.ascontiguousarray(mesh.uv)
        self.nbr = np.ascontiguousarray(mesh.nbr)
        self.nbr_edge = np.ascontiguousarray(mesh.nbr_edge)
        self.scale = float(np.linalg.norm(np.ptp(self.vertices, axis=0)))
        self.edge_length = mesh.edge_length
        if steps is not None:
            dr = _steps(mesh, steps)[0] if dr is None else dr
        self.dr = self.edge_length if dr is None else as_positive(dr, "dr")
        self._cap = 8 + int(2 * self.scale / self.dr)
        centred = self.vertices - self.vertices.mean(axis=0)
        self._axis = np.linalg.svd(centred[:: max(1, len(centred) // 20000)], full_matrices=False)[
            2
        ][0]

    def frame(self, focus, reference=None):
        from ._radial_flattener import _Frame

        face, bary, point = mesh_focus(self.surface, focus)
        n0 = self.surface.normal_at(face, bary)
        bary = np.where(bary <= 1e-9, 0.0, bary)
        bary /= bary.sum()
        point = bary @ self.vertices[self.faces[face]]
        quv = bary @ self.uv[self.faces[face]]
        point, star_face, star_edge = self._star(face, bary, point)
        va = self._mesh_reference(n0, reference)
        vb = np.cross(n0, va)
        return _Frame(star_face, star_edge, point, quv, n0, va, vb / np.linalg.norm(vb))

    def _mesh_reference(self, n0, reference) -> np.ndarray:
        base = None
        for cand in (self._axis, *np.eye(3)[np.argsort(np.abs(n0))]):
            t = cand - (cand @ n0) * n0
            if np.linalg.norm(t) > 1e-6:
                base = t / np.linalg.norm(t)
                break
        return reference_direction(base, n0, reference)


_RADIAL: list = []


def flatten_mesh_radial(
    mesh: MeshSurface, focus=None, *, dtheta=FULL_DTHETA, reference=None, steps=None
) -> FlatMesh:
    """Radial planes flattening of a mesh around ``focus`` (see :func:`~.radial.flatten_radial`;
    ``steps``: the sampling step along each ray, world units, default the mean edge length)."""
    fl = next((f for m, st, f in _RADIAL if m is mesh and st == steps), None)
    if fl is None:
        fl = MeshRadialFlattener(mesh, steps)
        _RADIAL[:] = [*_RADIAL[-3:], (mesh, steps, fl)]
    flat = fl(focus, dtheta, reference)
    flat.info["steps"] = (fl.dr,)
    return flat
