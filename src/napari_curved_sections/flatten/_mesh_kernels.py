"""Numba kernels of the mesh flattenings (methods §10.2): plane walks and the section grid."""

from __future__ import annotations

import numba as nb
import numpy as np

WALK_BOUNDARY = 0  # left the mesh through a boundary edge
WALK_CLOSED = 1  # came back to the start face (a closed section)
WALK_OVERFLOW = 2  # the output buffers are full


@nb.njit(cache=True, nogil=True)
def walk_plane(verts, uvs, faces, nbr, nbr_edge, dist, c, f0, k0, out_xyz, out_uv, out_face):
    """Walk the section ``dist · x = c`` from face ``f0`` out through its local edge ``k0``.

    Edge ``(p, q)`` is crossed iff ``(dist[p] < c) != (dist[q] < c)``, so a face is crossed
    on exactly 0 or 2 edges. Writes crossing ``i`` (its position, ``uv`` and the face its
    segment from crossing ``i - 1`` lies in) and returns ``(n, code)``.
    """
    cap = out_xyz.shape[0]
    f, k = f0, k0
    n = 0
    while True:
        if n >= cap:
            return n, WALK_OVERFLOW
        a = faces[f, k]
        b = faces[f, (k + 1) % 3]
        den = dist[b] - dist[a]
        t = (c - dist[a]) / den if den != 0.0 else 0.5
        for i in range(3):
            out_xyz[n, i] = verts[a, i] + t * (verts[b, i] - verts[a, i])
        for i in range(2):
            out_uv[n, i] = uvs[a, i] + t * (uvs[b, i] - uvs[a, i])
        out_face[n] = f
        n += 1
        g = nbr[f, k]
        if g < 0:
            return n, WALK_BOUNDARY
        if g == f0:
            return n, WALK_CLOSED
        m = nbr_edge[f, k]
        nxt = -1
        for step in (1, 2):
            kk = (m + step) % 3
            p = faces[g, kk]
            q = faces[g, (kk + 1) % 3]
            if (dist[p] < c) != (dist[q] < c):
                nxt = kk
                break
        if nxt < 0:  # numerically grazing: stop here
            return n, WALK_BOUNDARY
        f, k = g, nxt


@nb.njit(cache=True, nogil=True)
def crossed_edges(faces, dist, c, f):
    """Local edges of face ``f`` crossed by ``dist · x = c`` (``-1`` for none), as a pair."""
    out0, out1 = -1, -1
    for k in range(3):
        p = faces[f, k]
        q = faces[f, (k + 1) % 3]
        if (dist[p] < c) != (dist[q] < c):
            if out0 < 0:
                out0 = k
            else:
                out1 = k
    return out0, out1


@nb.njit(cache=True, nogil=True)
def _emit(xy, xyz, a, b, c, gap, min_ratio, out, nf):
    """Append ``(a, b, c)`` if its edges are shorter than ``gap`` (flat and 3D), it is not
    collapsed (area above ``1e-10 gap²`` in both) and its 3D and flat areas are within a
    factor ``1 / min_ratio`` of each other."""
    for i, j in ((a, b), (b, c), (c, a)):
        dx = xy[i, 0] - xy[j, 0]
        dy = xy[i, 1] - xy[j, 1]
        if dx * dx + dy * dy > gap * gap:
            return nf
        d0 = xyz[i, 0] - xyz[j, 0]
        d1 = xyz[i, 1] - xyz[j, 1]
        d2 = xyz[i, 2] - xyz[j, 2]
        if d0 * d0 + d1 * d1 + d2 * d2 > gap * gap:
            return nf
    ux, uy = xy[b, 0] - xy[a, 0], xy[b, 1] - xy[a, 1]
    vx, vy = xy[c, 0] - xy[a, 0], xy[c, 1] - xy[a, 1]
    flat = abs(ux * vy - uy * vx)
    e0 = xyz[b, 0] - xyz[a, 0]
    e1 = xyz[b, 1] - xyz[a, 1]
    e2 = xyz[b, 2] - xyz[a, 2]
    f0 = xyz[c, 0] - xyz[a, 0]
    f1 = xyz[c, 1] - xyz[a, 1]
    f2 = xyz[c, 2] - xyz[a, 2]
    cx = e1 * f2 - e2 * f1
    cy = e2 * f0 - e0 * f2
    cz = e0 * f1 - e1 * f0
    area3 = np.sqrt(cx * cx + cy * cy + cz * cz)
    tiny = 1e-10 * gap * gap  # collapsed (a section shrunk to a point)
    if flat <= tiny or area3 <= tiny or area3 < min_ratio * flat or flat < min_ratio * area3:
        return nf
    out[nf, 0], out[nf, 1], out[nf, 2] = a, b, c
    return nf + 1


@nb.njit(cache=True, nogil=True)
def grid_faces(xy, xyz, index, gap, min_ratio):  # pragma: no cover - compiled
    """Two triangles per cell of the section grid: ``index`` (n_sections, n_samples) maps
    ``(j, k)`` to a vertex; sections ``j`` run along increasing ``xy[:, 0]``, samples ``k``
    along increasing ``xy[:, 1]``, so ``(a, b, c)``, ``(a, c, d)`` with ``a = (j, k)``,
    ``b = (j + 1, k)``, ``c = (j + 1, k + 1)``, ``d = (j, k + 1)`` are counter-clockwise.
    Triangles failing :func:`_emit`'s checks (collapsed, or bridging a gap) are left out."""
    na, nb_ = index.shape
    out = np.empty((max(2 * (na - 1) * (nb_ - 1), 1), 3), dtype=np.int64)
    nf = np.int64(0)  # not the literal 0: _emit would compile for Literal[int](0) too
    for j in range(na - 1):
        for k in range(nb_ - 1):
            a = index[j, k]
            b = index[j + 1, k]
            c = index[j + 1, k + 1]
            d = index[j, k + 1]
            nf = _emit(xy, xyz, a, b, c, gap, min_ratio, out, nf)
            nf = _emit(xy, xyz, a, c, d, gap, min_ratio, out, nf)
    return out[:nf]
