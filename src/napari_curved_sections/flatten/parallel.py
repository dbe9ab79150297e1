"""Parallel planes flattening (SPEC §4.2, thesis §5.2 and chapter 6).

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

from .._validation import as_finite, in_range
from . import _kernels
from .flatmesh import FlatMesh
from .optimal import OptimalPlane, optimal_plane
from .samples import as_samples

# |N_p × N_0| below this: the plane through the focus is tangent to the surface there.
_TANGENT = 1e-6
# |sin| of the crossing angle between section and reference below this: the plane contains
# the reference curve at the focus, so the sections cannot be laid across it.
_GRAZING = 1e-3


def flatten_parallel(
    surface, focus, *, normal=None, angle: float = 0.0, steps=None, reference: str = "auto"
) -> FlatMesh:
    """Flatten a surface along parallel planes through a focus point.

    Parameters
    ----------
    surface : Surface or SurfaceSamples
        A :class:`SurfaceSamples` reuses its cached grid (the interactive path).
    focus : (float, float)
        Surface parameters ``(u, v)`` of the focus, inside the parameter rectangle
        (the boundary is allowed).
    normal : None, OptimalPlane or array_like (3,), optional
        Plane normal ``N_p`` in world ``(z, y, x)``. ``None``: the optimal plane
        (:func:`optimal_plane` on the same samples). An :class:`OptimalPlane`: its
        eigenvectors, rotated by ``angle``. A vector: used as given, rotated by ``angle``.
    angle : float, default 0
        Degrees. With ``None`` or an :class:`OptimalPlane`,
        ``N_p = cos φ·u_1 + sin φ·u_2`` (SPEC §4.5). With an explicit vector, ``N_p`` is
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
    samples = as_samples(surface, steps)
    surf = samples.surface
    u0, v0 = _check_focus(surf, focus)
    ang = as_finite(angle, "angle")
    u, v, points, normals, iu, iv = samples.with_focus(u0, v0)
    n0 = normals[iu, iv]
    plane = None
    if normal is None:
        normal = optimal_plane(samples)
    if isinstance(normal, OptimalPlane):
        plane = normal
        n_p = plane.rotated(ang)
    else:
        n_p = _rotate(_check_vector(normal), n0, np.deg2rad(ang))
    if np.linalg.norm(np.cross(n_p, n0)) < _TANGENT:
        raise ValueError(
            "the plane through the focus is tangent to the surface there (N_p is parallel "
            "to the surface normal); choose another plane normal or angle, or move the focus"
        )
    if reference not in ("auto", "u", "v"):
        raise ValueError(f'reference must be "auto", "u" or "v", got {reference!r}')
    if reference == "auto":
        reference = "u" if _alignment(points, 1, n_p) >= _alignment(points, 0, n_p) else "v"

    if reference == "u":  # C_{u0}: runs along v; the planes cut the curves u = const
        grid, agrid, bgrid, a0, j0, flip = points, u, v, iu, iv, False
        ref_normals = normals[iu]
    else:
        grid = np.ascontiguousarray(points.transpose(1, 0, 2))
        agrid, bgrid, a0, j0, flip = v, u, iv, iu, True
        ref_normals = normals[:, iv]
    grid = np.ascontiguousarray(grid, dtype=np.float64)
    na, nb = grid.shape[:2]
    if nb < 2:
        raise ValueError("the reference curve needs at least 2 samples; use a smaller step")

    # (1) the reference curve by curve flattening
    ref = grid[a0]
    ref_xy = np.empty((nb, 2))
    _kernels.flatten_polyline(
        ref, np.ascontiguousarray(ref_normals), 0.0, 0.0, 0.0, ref[1] - ref[0], ref_xy
    )
    # (2) the tangent plane at the focus → flat plane: the rotation taking the reference's
    # central chord at the focus (its tangent to second order; one-sided at an end) to its
    # flat image — the in and out chords map exactly, their turning angle being preserved
    k0, k1 = max(j0 - 1, 0), min(j0 + 1, nb - 1)
    chord3 = ref[k1] - ref[k0]
    chord2 = ref_xy[k1] - ref_xy[k0]
    e1 = chord3 - np.dot(chord3, n0) * n0
    if np.linalg.norm(e1) <= 1e-12 * max(np.linalg.norm(chord3), 1e-300):
        raise ValueError(
            "the reference curve runs along the surface normal at the focus; move the focus"
        )
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n0, e1)
    t_sec = np.cross(n_p, n0)
    t_sec /= np.linalg.norm(t_sec)
    # orient the section towards increasing a, i.e. keep (section, reference) as (a, b)
    sense = -1.0 if flip else 1.0
    if np.dot(np.cross(t_sec, e1), n0) * sense < 0:
        t_sec = -t_sec
    cos_c, sin_c = np.dot(t_sec, e1), np.dot(t_sec, e2)
    if abs(sin_c) < _GRAZING:
        raise ValueError(
            "the plane through the focus (nearly) contains the reference curve, so sections "
            "cannot be laid across it; choose another plane normal or angle"
        )
    line_angle = np.arctan2(chord2[1], chord2[0]) + np.arctan2(sin_c, cos_c)
    # rotate the flat frame so the focus is at the origin and the lines run along +xy[:, 1]
    turn = 0.5 * np.pi - line_angle
    c, s = np.cos(turn), np.sin(turn)
    ref_xy = (ref_xy - ref_xy[j0]) @ np.array([[c, s], [-s, c]])

    # (3) sections by plane marching, laid out along parallel lines
    pts = np.empty_like(grid)
    bout = np.empty((na, nb))
    valid = np.empty((na, nb), dtype=np.uint8)
    _kernels.trace_planes(grid, np.ascontiguousarray(bgrid), a0, n_p, pts, bout, valid)
    xy = np.empty((na, nb, 2))
    arc = np.empty((na, nb))
    _kernels.layout_lines(pts, valid, a0, ref_xy, 0.0, 1.0, xy, arc)

    mask = valid.astype(bool)
    index = np.full((na, nb), -1, dtype=np.int64)
    n_vert = int(mask.sum())
    index[mask] = np.arange(n_vert)
    xyz = pts[mask]
    a_par = np.broadcast_to(agrid[:, None], (na, nb))[mask]
    b_par = bout[mask]
    uv = np.stack([a_par, b_par] if not flip else [b_par, a_par], axis=-1)
    faces = np.empty((2 * max(na - 1, 0) * max(nb - 1, 0), 3), dtype=np.int64)
    n_faces = _kernels.quad_faces(xyz, index, valid, flip, faces)
    # sections with no length (collapsed at a pole) are no lines of distance preservation
    span = np.where(mask, arc, 0.0)
    extent = span.max(axis=0) - span.min(axis=0)
    keep = extent > 1e-12 * max(float(extent.max()), 1e-300)
    ordered = index.T[mask.T]  # valid vertices section by section, each in order of a
    ends = np.cumsum(mask.sum(axis=0)).tolist()
    starts = [0, *ends[:-1]]
    lines = [ordered[starts[j] : ends[j]] for j in np.flatnonzero(keep).tolist()]
    flat = FlatMesh(
        xy=xy[mask],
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
            "crossing_angle": float(np.degrees(np.arctan2(abs(sin_c), cos_c))),
            "n_dropped": int(na * nb - n_vert),
        },
    )
    flat.info["n_flipped"] = int(_kernels.count_flipped(flat.xy, flat.faces, 1e-14))
    return flat


def _alignment(points: np.ndarray, axis: int, n_p: np.ndarray) -> float:
    """Mean ``|cos|`` between the chords along ``axis`` of the grid and ``n_p``."""
    # a strided subset of a few hundred chords estimates the mean well at a fraction of the cost
    sub = tuple(slice(None, None, max(n // 16, 1)) for n in points.shape[:2])
    d = np.diff(points[sub], axis=axis)
    length = np.linalg.norm(d, axis=-1)
    ok = length > 0
    if not ok.any():
        return 0.0
    return float(np.abs(d[ok] @ n_p).sum() / length[ok].sum())


def _check_focus(surface, focus) -> tuple[float, float]:
    try:
        f = np.asarray(focus, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"focus must be (u, v) surface parameters, got {focus!r}") from None
    if f.shape != (2,):
        raise ValueError(f"focus must be (u, v) surface parameters, got shape {f.shape}")
    u0 = float(in_range(f[0], *surface.u_range, "focus u"))
    v0 = float(in_range(f[1], *surface.v_range, "focus v"))
    return u0, v0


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
