"""Parallel planes flattening (methods §4.2, thesis §5.2 and chapter 6).

Focus ``P_0 = P(u_0, v_0)``, plane normal ``N_p``. The reference curve is the isoparametric
curve through the focus of the family whose chords make the smallest mean angle with
``N_p`` (so it crosses the planes). Through each reference sample ``M_j`` the plane ``H_j``
(normal ``N_p``) is intersected with every isocurve of that same family, marching away
from the reference across the sampled surface so that the crossing kept on each curve is
the one connected to the previous (a plane cutting a curve twice keeps the near branch).
That gives the sections ``C_j``. Flat map: the reference by curve flattening (§4.1),
``C_{j0}`` (through the focus) to a straight line keeping its crossing angle with the
reference, every ``C_j`` to the parallel line through ``M'_j``, each point at its signed
polyline arc length from ``M_j``. Lengths are exact along every ``C_j`` and along the
reference. Where a section leaves the surface or turns back, the points beyond are
dropped (no faces there).

Flat frame: the focus is at ``xy = (0, 0)`` and the sections run along ``+xy[:, 1]``
(horizontal in a flat image with rows ``xy[:, 0]``); the map keeps the orientation of the
surface normal ``P_u × P_v``. Vertex positions are the crossings on the sampled (piecewise
linear) isocurves, so they lie exactly in their planes and within the sampling tolerance
of the surface.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_finite
from ..geometry.mesh_surface import MeshSurface
from . import _kernels
from ._holes import drop_holes
from ._sections import FocusGrid, parallel_sections
from .flatmesh import FlatMesh
from .optimal import OptimalPlane, _check_focus, optimal_plane
from .samples import as_samples


def flatten_parallel(
    surface, focus, *, normal=None, angle: float = 0.0, steps=None, reference: str = "auto"
) -> FlatMesh:
    """Flatten a surface along parallel planes through a focus point.

    Parameters
    ----------
    surface : Surface, SurfaceSamples or MeshSurface
        A :class:`SurfaceSamples` reuses its cached grid (the interactive path). A
        :class:`~..geometry.MeshSurface` is cut by the planes directly (methods §9.4, see
        :func:`.mesh.flatten_mesh_parallel`; ``steps`` is then a world spacing).
    focus : (float, float)
        Surface parameters ``(u, v)`` of the focus, inside the parameter rectangle
        (the boundary is allowed). For a mesh: a 3D world point (the nearest mesh point is
        used) or None (the mesh point nearest its area centroid).
    normal : None, OptimalPlane or array_like (3,), optional
        Plane normal ``N_p`` in world ``(z, y, x)``. ``None``: the optimal plane
        (:func:`optimal_plane` on the same samples). An :class:`OptimalPlane`: its
        eigenvectors, rotated by ``angle``. A vector: used as given, rotated by ``angle``.
    angle : float, default 0
        Degrees. With ``None`` or an :class:`OptimalPlane`,
        ``N_p = cos φ·u_1 + sin φ·u_2`` (methods §4.5). With an explicit vector, ``N_p`` is
        turned by ``φ`` about the surface normal at the focus, which turns the line of
        distance preservation through the focus by ``φ`` in the flat view.
    steps : (float, float), optional
        Parameter steps ``(du, dv)`` of the isocurve sampling (also the spacing of the
        reference samples, hence of the planes). Default :func:`default_steps`: about
        20,000 near-square triangles. Ignored (must be None) with :class:`SurfaceSamples`.
    reference : {"auto", "u", "v"}, default "auto"
        ``"u"``: the reference is ``C_{u0} = {u = u_0}`` (running along v); ``"v"``:
        ``{v = v_0}``; ``"auto"``: the family whose chords are most aligned with ``N_p``.

    Returns
    -------
    FlatMesh
        ``method="parallel"``; ``lines`` are the sections ``C_j`` (vertex polylines in
        order across the surface), ``reference`` the reference curve, ``normal`` ``N_p``.
        ``info``: ``steps``, ``reference`` ("u"/"v"), ``angle``, ``plane`` (the
        :class:`OptimalPlane` or None), ``crossing_angle`` (degrees, at the focus),
        ``n_dropped`` (grid points no section reached), ``n_flipped``.

    Raises
    ------
    ValueError
        Focus outside the parameter range or non-finite; zero or non-finite normal; a
        plane tangent to the surface at the focus, or containing the reference curve there.
    """
    if isinstance(surface, MeshSurface):  # plane sections of the mesh itself (methods §9.4)
        from .mesh import flatten_mesh_parallel

        return flatten_mesh_parallel(surface, focus, normal=normal, angle=angle, steps=steps)
    samples = as_samples(surface, steps)
    surf = samples.surface
    u0, v0 = _check_focus(surf, focus)
    ang = as_finite(angle, "angle")
    u, v, points, normals, iu, iv = samples.with_focus(u0, v0)
    n0 = normals[iu, iv]
    plane = None
    if normal is None:
        normal = optimal_plane(samples, focus=(u0, v0))
    if isinstance(normal, OptimalPlane):
        plane = normal
        n_p = plane.rotated(ang)
    else:
        n_p = _rotate(_check_vector(normal), n0, np.deg2rad(ang))
    sec = parallel_sections(FocusGrid(u, v, points, normals, iu, iv), n_p, reference)
    pts, xy, arc, valid, bout = sec.pts, sec.xy, sec.arc, sec.valid, sec.bout
    agrid, a0, flip, reference = sec.agrid, sec.a0, sec.flip, sec.reference
    na, nb = valid.shape

    counts = valid.sum(axis=0, dtype=np.int64)
    n_vert = int(counts.sum())
    index = np.empty((na, nb), dtype=np.int64)
    xyz, xy_v, uv = np.empty((n_vert, 3)), np.empty((n_vert, 2)), np.empty((n_vert, 2))
    ordered = np.empty(n_vert, dtype=np.int64)  # vertex ids section by section
    extent = np.empty(nb)
    _kernels.gather_vertices(
        pts, xy, arc, valid, agrid, bout, flip, index, xyz, xy_v, uv, ordered, extent
    )
    faces = np.empty((2 * max(na - 1, 0) * max(nb - 1, 0), 3), dtype=np.int64)
    n_faces = _kernels.quad_faces(xyz, index, valid, flip, faces)
    # sections with no length (collapsed at a pole) are no lines of distance preservation
    keep = extent > 1e-12 * max(float(extent.max()), 1e-300)
    ends = np.cumsum(counts).tolist()
    starts = [0, *ends[:-1]]
    lines = [ordered[starts[j] : ends[j]] for j in np.flatnonzero(keep).tolist()]
    flat = FlatMesh(
        xy=xy_v,
        xyz=xyz,
        uv=uv,
        faces=faces[:n_faces],
        method="parallel",
        focus=(u0, v0),
        focus_xy=np.zeros(2),
        normal=n_p,
        lines=lines,
        reference=index[a0].copy(),
        info={
            "steps": samples.steps,
            "reference": reference,
            "angle": ang,
            "plane": plane,
            "crossing_angle": sec.crossing_angle,
            "n_dropped": int(na * nb - n_vert),
        },
    )
    flat.info["n_flipped"] = int(_kernels.count_flipped(flat.xy, flat.faces, 1e-14))
    return drop_holes(flat, surf)


def _check_vector(normal) -> np.ndarray:
    try:
        n = np.asarray(normal, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"normal must be a 3-vector (z, y, x), got {normal!r}") from None
    if n.shape != (3,) or not np.isfinite(n).all():
        raise ValueError(f"normal must be a finite 3-vector (z, y, x), got {normal!r}")
    big = np.abs(n).max()
    if big == 0:
        raise ValueError("normal is the zero vector; give the plane normal N_p or None")
    n = n / big  # first scaled to <= 1: the norm of a 1e308 vector would overflow
    return n / np.linalg.norm(n)


def _rotate(vec: np.ndarray, axis: np.ndarray, phi: float) -> np.ndarray:
    """Rodrigues rotation of ``vec`` about unit ``axis`` by ``phi`` radians."""
    if phi == 0:
        return vec
    c, s = np.cos(phi), np.sin(phi)
    out = vec * c + np.cross(axis, vec) * s + axis * np.dot(axis, vec) * (1 - c)
    return out / np.linalg.norm(out)
