"""Numba kernels of radial planes flattening (methods §4.3); wrappers in ``radial.py``.

Conventions: ``verts`` (V, 3) world points, ``uvs`` (V, 2) parameters, ``faces`` (F, 3),
``nbr`` (F, 3) the face across local edge ``k`` = ``(faces[f, k], faces[f, (k+1) % 3])``
(``-1`` on the boundary). Plain loops, preallocated outputs, no Python objects.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .._threads import readonly, split

# why a ray stopped (``info["ray_stop"]``)
STOP_BOUNDARY = 0  # reached the mesh boundary
STOP_HALF_PLANE = 1  # the curve crossed the axis P0 + t N0: it would enter the opposite ray
STOP_STEPS = 2  # walked every face once (a closed curve): cut there
STOP_OVERFLOW = 3  # output buffer too small (the wrapper retries with a larger one)
STOP_EMPTY = 4  # the half-plane leaves the surface at the focus (focus on the boundary)

# a trace tail shorter than this fraction of ``dr`` is merged into the last sample
_TAIL = 0.25


@nb.njit(cache=True, nogil=True)
def _dot3(ax, ay, az, b):
    return ax * b[0] + ay * b[1] + az * b[2]


@nb.njit(cache=True, nogil=True)
def _side(verts, v, q0, w):
    """Signed distance of vertex ``v`` to the plane through ``q0`` with normal ``w``."""
    return (
        (verts[v, 0] - q0[0]) * w[0] + (verts[v, 1] - q0[1]) * w[1] + (verts[v, 2] - q0[2]) * w[2]
    )


@nb.njit(cache=True, nogil=True)
def _trace_one(
    verts,
    uvs,
    faces,
    nbr,
    nbr_edge,
    star_f,
    star_k,
    q0,
    quv,
    d,
    w,
    dr,
    tol,
    max_steps,
    oxyz,
    ouv,
    orr,
):  # pragma: no cover - compiled
    """Trace one half-plane from ``q0`` and resample it every ``dr``.

    ``star_f``, ``star_k`` (m,) list the outer edges of the focus's star: the faces
    around ``q0`` (one face if it is inside one, two on an edge, the vertex star at a
    vertex) and their edges not touching ``q0``. The trace leaves through the crossed
    outer edge farthest along ``d``.

    ``d`` is the in-plane direction ``V_θ`` (the half-plane is ``(p - q0)·d >= 0``), ``w``
    the plane normal. Writes the resampled points (the focus excluded) into ``oxyz``
    (cap, 3), ``ouv`` (cap, 2) and their cumulative 3D chord length from ``q0`` into
    ``orr`` (cap,). Returns ``(count, stop_code)``.
    """
    cap = orr.shape[0]
    # ---- leave the start face: the crossed edge farthest along +d ----------------------
    best_t = -np.inf
    best_k = -1
    best_lam = 0.0
    best_sa = 0.0
    best_sb = 0.0
    best_f = -1
    for e in range(star_f.shape[0]):
        fe = star_f[e]
        k = star_k[e]
        a = faces[fe, k]
        b = faces[fe, (k + 1) % 3]
        sa = _side(verts, a, q0, w)
        sb = _side(verts, b, q0, w)
        if (sa >= 0.0) != (sb >= 0.0):
            lam = sa / (sa - sb)
            px = verts[a, 0] + lam * (verts[b, 0] - verts[a, 0]) - q0[0]
            py = verts[a, 1] + lam * (verts[b, 1] - verts[a, 1]) - q0[1]
            pz = verts[a, 2] + lam * (verts[b, 2] - verts[a, 2]) - q0[2]
            t = _dot3(px, py, pz, d)
            if t > best_t:
                best_t, best_k, best_lam = t, k, lam
                best_sa, best_sb = sa, sb
                best_f = fe
    if best_k < 0 or best_t <= 0.0:
        return 0, STOP_EMPTY

    # previous trace point P (xyz, uv), its trace arc length S and along-ray coordinate
    p0, p1, p2 = q0[0], q0[1], q0[2]
    pu, pv = quv[0], quv[1]
    s_arc = 0.0
    t_prev = 0.0
    # last two emitted points (E, and the one before it for tail merging)
    e0, e1, e2 = q0[0], q0[1], q0[2]
    ep0, ep1, ep2 = q0[0], q0[1], q0[2]
    r_last = 0.0
    r_before = 0.0
    s_last = 0.0  # trace arc length at the last emitted point
    target = dr
    n = 0
    stop = STOP_STEPS

    f = best_f
    k = best_k
    lam = best_lam
    s_a = best_sa
    s_b = best_sb
    for _step in range(max_steps):
        a = faces[f, k]
        b = faces[f, (k + 1) % 3]
        # the crossing point on edge (a, b)
        c0 = verts[a, 0] + lam * (verts[b, 0] - verts[a, 0])
        c1 = verts[a, 1] + lam * (verts[b, 1] - verts[a, 1])
        c2 = verts[a, 2] + lam * (verts[b, 2] - verts[a, 2])
        cu = uvs[a, 0] + lam * (uvs[b, 0] - uvs[a, 0])
        cv = uvs[a, 1] + lam * (uvs[b, 1] - uvs[a, 1])
        t = _dot3(c0 - q0[0], c1 - q0[1], c2 - q0[2], d)
        last = False
        if t < 0.0:
            # the curve leaves the half-plane: cut it where it crosses the axis (t = 0)
            alpha = t_prev / (t_prev - t)
            c0 = p0 + alpha * (c0 - p0)
            c1 = p1 + alpha * (c1 - p1)
            c2 = p2 + alpha * (c2 - p2)
            cu = pu + alpha * (cu - pu)
            cv = pv + alpha * (cv - pv)
            last = True
            stop = STOP_HALF_PLANE
        g = nbr[f, k]
        if g < 0 and not last:
            last = True
            stop = STOP_BOUNDARY
        # ---- add trace point C: emit the resampled points it passes ----------------------
        seg = np.sqrt((c0 - p0) ** 2 + (c1 - p1) ** 2 + (c2 - p2) ** 2)
        if seg > tol:
            s_new = s_arc + seg
            while target <= s_new:
                alpha = (target - s_arc) / seg
                x0 = p0 + alpha * (c0 - p0)
                x1 = p1 + alpha * (c1 - p1)
                x2 = p2 + alpha * (c2 - p2)
                if n >= cap:
                    return n, STOP_OVERFLOW
                chord = np.sqrt((x0 - e0) ** 2 + (x1 - e1) ** 2 + (x2 - e2) ** 2)
                ep0, ep1, ep2, r_before = e0, e1, e2, r_last
                e0, e1, e2 = x0, x1, x2
                r_last = r_last + chord
                oxyz[n, 0], oxyz[n, 1], oxyz[n, 2] = x0, x1, x2
                ouv[n, 0] = pu + alpha * (cu - pu)
                ouv[n, 1] = pv + alpha * (cv - pv)
                orr[n] = r_last
                n += 1
                s_last = target
                target += dr
            p0, p1, p2, pu, pv = c0, c1, c2, cu, cv
            s_arc = s_new
            t_prev = t
        if last:
            break
        # ---- step into the neighbour across (a, b) and find the exit edge ----------------
        m = nbr_edge[f, k]
        # g's edge m is (b, a): a and b keep their signed distances
        gc = faces[g, (m + 2) % 3]
        s_c = _side(verts, gc, q0, w)
        # edges of g: m = (b, a) entry, m+1 = (a, c), m+2 = (c, b)
        if (s_c >= 0.0) != (s_a >= 0.0):
            k = (m + 1) % 3
            s_b = s_c
        else:
            k = (m + 2) % 3
            s_a = s_c
        f = g
        lam = s_a / (s_a - s_b)

    # ---- the end of the trace is always a vertex: append it or merge a short tail -------
    if s_arc > tol:
        tail = s_arc - s_last
        if n > 0 and tail <= _TAIL * dr:
            if tail > 0.0:
                n -= 1
                e0, e1, e2, r_last = ep0, ep1, ep2, r_before
            else:
                return n, stop
        if n >= cap:
            return n, STOP_OVERFLOW
        chord = np.sqrt((p0 - e0) ** 2 + (p1 - e1) ** 2 + (p2 - e2) ** 2)
        oxyz[n, 0], oxyz[n, 1], oxyz[n, 2] = p0, p1, p2
        ouv[n, 0], ouv[n, 1] = pu, pv
        orr[n] = r_last + chord
        n += 1
    return n, stop


def trace_rays(
    verts, uvs, faces, nbr, nbr_edge, star_f, star_k, q0, quv, va, vb, thetas, dr, tol,
    max_steps, oxyz, ouv, orr, on, ostop,
):  # fmt: skip
    """Trace every ray (see :func:`_trace_rays`), the rays split over threads (the mesh
    arrays read-only: surfaces' and frozen meshes' share one specialization)."""
    verts, uvs, faces, nbr, nbr_edge = readonly(verts, uvs, faces, nbr, nbr_edge)
    split(_trace_rays, thetas.shape[0], verts, uvs, faces, nbr, nbr_edge, star_f, star_k, q0,
          quv, va, vb, thetas, dr, tol, max_steps, oxyz, ouv, orr, on, ostop, grain=8)  # fmt: skip


@nb.njit(cache=True, nogil=True)
def _trace_rays(
    verts,
    uvs,
    faces,
    nbr,
    nbr_edge,
    star_f,
    star_k,
    q0,
    quv,
    va,
    vb,
    thetas,
    dr,
    tol,
    max_steps,
    oxyz,
    ouv,
    orr,
    on,
    ostop,
    lo,
    hi,
):  # pragma: no cover - compiled
    """Trace rays ``thetas[lo:hi]`` (radians) into ``oxyz[i]``, ``ouv[i]``, ``orr[i]``.

    ``va``, ``vb`` are the tangent frame at the focus; ``V_θ = cos θ va + sin θ vb`` and
    the plane normal is ``-sin θ va + cos θ vb``. ``on[i]`` receives the sample count,
    ``ostop[i]`` the stop code. Rays are independent and write disjoint rows, so they
    run in parallel.
    """
    for i in range(lo, hi):
        c = np.cos(thetas[i])
        s = np.sin(thetas[i])
        d = np.empty(3)
        w = np.empty(3)
        for j in range(3):
            d[j] = c * va[j] + s * vb[j]
            w[j] = -s * va[j] + c * vb[j]
        n, stop = _trace_one(
            verts,
            uvs,
            faces,
            nbr,
            nbr_edge,
            star_f,
            star_k,
            q0,
            quv,
            d,
            w,
            dr,
            tol,
            max_steps,
            oxyz[i],
            ouv[i],
            orr[i],
        )
        on[i] = n
        ostop[i] = stop


@nb.njit(cache=True, nogil=True)
def gather(q0, quv, thetas, oxyz, ouv, orr, on, offsets, xy, xyz, uv):  # pragma: no cover
    """Pack the ray samples into vertex arrays; vertex 0 is the focus at the flat origin.

    Ray ``i``'s sample ``k`` becomes vertex ``offsets[i] + k`` at ``r (cos θ, sin θ)``.
    """
    for j in range(3):
        xyz[0, j] = q0[j]
    uv[0, 0], uv[0, 1] = quv[0], quv[1]
    xy[0, 0], xy[0, 1] = 0.0, 0.0
    for i in range(thetas.shape[0]):
        c = np.cos(thetas[i])
        s = np.sin(thetas[i])
        o = offsets[i]
        for k in range(on[i]):
            r = orr[i, k]
            xy[o + k, 0] = r * c
            xy[o + k, 1] = r * s
            for j in range(3):
                xyz[o + k, j] = oxyz[i, k, j]
            uv[o + k, 0] = ouv[i, k, 0]
            uv[o + k, 1] = ouv[i, k, 1]


@nb.njit(cache=True, nogil=True)
def _emit(xy, xyz, a, b, c, min_ratio, out, nf):  # pragma: no cover - compiled
    """Append face (a, b, c) unless its 3D area is below ``min_ratio`` × its flat area."""
    fa = 0.5 * abs(
        (xy[b, 0] - xy[a, 0]) * (xy[c, 1] - xy[a, 1])
        - (xy[b, 1] - xy[a, 1]) * (xy[c, 0] - xy[a, 0])
    )
    u0, u1, u2 = xyz[b, 0] - xyz[a, 0], xyz[b, 1] - xyz[a, 1], xyz[b, 2] - xyz[a, 2]
    w0, w1, w2 = xyz[c, 0] - xyz[a, 0], xyz[c, 1] - xyz[a, 1], xyz[c, 2] - xyz[a, 2]
    n0 = u1 * w2 - u2 * w1
    n1 = u2 * w0 - u0 * w2
    n2 = u0 * w1 - u1 * w0
    area = 0.5 * np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if area < min_ratio * fa:
        return nf
    out[nf, 0], out[nf, 1], out[nf, 2] = a, b, c
    return nf + 1


@nb.njit(cache=True, nogil=True)
def _stitch_wedge(xy, xyz, on, offsets, thetas, dr, gap_factor, min_ratio, i, out, nf):
    """Triangulate the wedge between ray ``i`` and the next; faces from ``out[nf]`` on."""
    n_rays = thetas.shape[0]
    j = i + 1 if i + 1 < n_rays else 0
    na = on[i]
    nb_ = on[j]
    if na == 0 or nb_ == 0 or i == j:
        return nf
    wedge = thetas[j] - thetas[i]
    if wedge <= 0.0:
        wedge += 2.0 * np.pi
    oa = offsets[i]
    ob = offsets[j]
    focus = oa - oa  # vertex 0 (a variable, not a literal: one specialization of _emit)
    nf = _emit(xy, xyz, focus, oa, ob, min_ratio, out, nf)
    ka = 0
    kb = 0
    while ka + 1 < na and kb + 1 < nb_:
        ra = np.hypot(xy[oa + ka + 1, 0], xy[oa + ka + 1, 1])
        rb = np.hypot(xy[ob + kb + 1, 0], xy[ob + kb + 1, 1])
        if ra <= rb:
            nf = _emit(xy, xyz, oa + ka, oa + ka + 1, ob + kb, min_ratio, out, nf)
            ka += 1
        else:
            nf = _emit(xy, xyz, oa + ka, ob + kb + 1, ob + kb, min_ratio, out, nf)
            kb += 1
    # one ray ended: fan the rest of the other to its last vertex (see ``stitch``)
    reach = (dr, wedge, gap_factor, min_ratio)
    first = ka + 1 < na  # a variable, not a literal: one specialization of _fan
    if first:
        nf = _fan(xy, xyz, ob + kb, oa, ka, na, first, reach, out, nf)
    elif kb + 1 < nb_:
        nf = _fan(xy, xyz, oa + ka, ob, kb, nb_, first, reach, out, nf)
    return nf


@nb.njit(cache=True, nogil=True)
def _fan(xy, xyz, apex, o, k, n, first_ray, reach, out, nf):  # pragma: no cover - compiled
    """Triangles from ray vertices ``o + k …`` to ``apex`` while within reach of it.

    ``first_ray``: the fanned ray is the wedge's first (counter-clockwise order
    ``(o+k, o+k+1, apex)``), else its second (``(apex, o+k+1, o+k)``).
    """
    dr, wedge, gap_factor, min_ratio = reach
    r_end = np.hypot(xy[apex, 0], xy[apex, 1])
    limit = r_end + gap_factor * max(dr, r_end * wedge)
    while k + 1 < n and np.hypot(xy[o + k + 1, 0], xy[o + k + 1, 1]) <= limit:
        if first_ray:
            nf = _emit(xy, xyz, o + k, o + k + 1, apex, min_ratio, out, nf)
        else:
            nf = _emit(xy, xyz, apex, o + k + 1, o + k, min_ratio, out, nf)
        k += 1
    return nf


def stitch(xy, xyz, on, offsets, thetas, dr, gap_factor, min_ratio):
    """Triangulate between consecutive rays at matching radius; return the faces (F, 3).

    Between ray ``i`` (A) and ray ``i+1`` (B, the last ray pairs with the first) a zipper
    advances along whichever ray has the smaller next radius, so every triangle has two
    vertices on one ray and one on the other: counter-clockwise in the flat plane for
    any radii (the wedge angle is below 180°). When one ray ends, the rest of the other is
    fanned to its last vertex while within ``gap_factor * max(dr, R * wedge)`` of its
    radius ``R`` (the sliver between two boundary exits); beyond that the strip stays
    open rather than span a region the surface may not cover. A triangle whose 3D area
    is below ``min_ratio`` × its flat area is not emitted: it would map flat area onto
    (almost) nothing, as when two rays run along both sides of a seam of the
    parameterization. ``xy`` (V, 2), ``xyz`` (V, 3) are the vertices.

    Wedges are independent: each fills its own slot of a buffer (at most
    ``n_A + n_B - 1`` faces) in parallel, then the slots are packed in wedge order.
    """
    on = np.asarray(on, np.int64)
    nxt = np.roll(on, -1)
    size = np.where((on > 0) & (nxt > 0), on + nxt - 1, 0)
    base = np.concatenate([[0], np.cumsum(size)]).astype(np.int64)
    out = np.empty((int(base[-1]), 3), dtype=np.int64)
    count = np.empty(len(on), dtype=np.int64)
    split(_stitch_wedges, len(on), xy, xyz, on, offsets, thetas, float(dr), float(gap_factor),
          float(min_ratio), base, out, count, grain=8)  # fmt: skip
    # pack the slots in wedge order
    keep = (
        np.repeat(base[:-1], count)
        + np.arange(int(count.sum()))
        - np.repeat(np.cumsum(count) - count, count)
    )
    return out[keep]


@nb.njit(cache=True, nogil=True)
def _stitch_wedges(
    xy, xyz, on, offsets, thetas, dr, gap_factor, min_ratio, base, out, count, lo, hi
):  # pragma: no cover - compiled
    for i in range(lo, hi):
        count[i] = (
            _stitch_wedge(xy, xyz, on, offsets, thetas, dr, gap_factor, min_ratio, i, out, base[i])
            - base[i]
        )


@nb.njit(cache=True, nogil=True)
def edge_neighbours(faces, n_vertices):  # pragma: no cover - compiled
    """Face adjacency ``(F, 3)`` across each local edge, ``-1`` on the boundary.

    Returns ``(nbr, nbr_edge)``: the neighbouring face and the local index of the shared
    edge in it (the mesh must be consistently oriented, so that edge runs the other way).

    Edges are matched through a hash-free bucket per lowest vertex (the vertex's
    incident edges), so the cost is linear in the face count.
    """
    nf = faces.shape[0]
    count = np.zeros(n_vertices + 1, dtype=np.int64)
    for f in range(nf):
        for k in range(3):
            a = faces[f, k]
            b = faces[f, (k + 1) % 3]
            count[min(a, b) + 1] += 1
    for v in range(n_vertices):
        count[v + 1] += count[v]
    fill = count[:-1].copy()
    other = np.empty(3 * nf, dtype=np.int64)
    slot = np.empty(3 * nf, dtype=np.int64)  # f * 3 + k
    for f in range(nf):
        for k in range(3):
            a = faces[f, k]
            b = faces[f, (k + 1) % 3]
            lo = min(a, b)
            other[fill[lo]] = max(a, b)
            slot[fill[lo]] = f * 3 + k
            fill[lo] += 1
    nbr = -np.ones((nf, 3), dtype=np.int64)
    nbr_edge = -np.ones((nf, 3), dtype=np.int64)
    for v in range(n_vertices):
        for p in range(count[v], count[v + 1]):
            for q in range(p + 1, count[v + 1]):
                if other[p] == other[q]:
                    fp, kp = slot[p] // 3, slot[p] % 3
                    fq, kq = slot[q] // 3, slot[q] % 3
                    nbr[fp, kp] = fq
                    nbr[fq, kq] = fp
                    nbr_edge[fp, kp] = kq
                    nbr_edge[fq, kq] = kp
    return nbr, nbr_edge
