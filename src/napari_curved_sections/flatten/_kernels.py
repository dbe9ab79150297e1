"""Numba kernels of the curve, parallel-planes and Bennis flattenings (private).

Plain loops writing into preallocated outputs; the public wrappers in ``curve.py``,
``parallel.py``, ``bennis.py`` and ``optimal.py`` validate, cast and make contiguous.
Arrays: points ``(..., 3)`` world (z, y, x); flat positions ``(..., 2)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# A projected segment shorter than this fraction of its 3D length lies along the normal:
# its turning angle is undefined and taken as 0 (the heading is kept).
_PROJ_EPS = 1e-12
# A triangle with |e1 × e2| <= this times its longest edge² has no 3D area (collapsed at a
# pole, where the parameterization's samples coincide to rounding).
_AREA_EPS = 1e-12


@njit(cache=True, nogil=True)
def _turn(ax, ay, az, bx, by, bz, nx, ny, nz):
    """Signed angle from ``a`` to ``b`` after projecting both onto the plane ⟂ ``n``."""
    an = ax * nx + ay * ny + az * nz
    bn = bx * nx + by * ny + bz * nz
    px, py, pz = ax - an * nx, ay - an * ny, az - an * nz
    qx, qy, qz = bx - bn * nx, by - bn * ny, bz - bn * nz
    la = math.sqrt(ax * ax + ay * ay + az * az)
    lb = math.sqrt(bx * bx + by * by + bz * bz)
    lp = math.sqrt(px * px + py * py + pz * pz)
    lq = math.sqrt(qx * qx + qy * qy + qz * qz)
    if lp <= _PROJ_EPS * la or lq <= _PROJ_EPS * lb:
        return 0.0
    cx = py * qz - pz * qy
    cy = pz * qx - px * qz
    cz = px * qy - py * qx
    s = cx * nx + cy * ny + cz * nz
    c = px * qx + py * qy + pz * qz
    return math.atan2(s, c)


@njit(cache=True, nogil=True)
def flatten_polyline(points, normals, x0, y0, heading, din, out):
    """Curve flattening with arc length and geodesic curvature preservation (methods §4.1).

    ``points`` (n, 3), ``normals`` (n, 3) unit; ``out`` (n, 2) receives the flat polyline.
    ``din`` (3,) is a tangent direction at ``points[0]`` whose flat heading is the angle
    ``heading`` (radians): the first segment turns from it by its tangent-plane angle
    (pass ``points[1] - points[0]`` for a plain curve, or the reference direction for
    cross-angle preservation). Zero-length segments repeat the point and keep the heading.
    """
    n = points.shape[0]
    out[0, 0] = x0
    out[0, 1] = y0
    ax, ay, az = din[0], din[1], din[2]
    h = heading
    for j in range(1, n):
        bx = points[j, 0] - points[j - 1, 0]
        by = points[j, 1] - points[j - 1, 1]
        bz = points[j, 2] - points[j - 1, 2]
        seg = math.sqrt(bx * bx + by * by + bz * bz)
        if seg == 0.0:
            out[j, 0] = out[j - 1, 0]
            out[j, 1] = out[j - 1, 1]
            continue
        h += _turn(ax, ay, az, bx, by, bz, normals[j - 1, 0], normals[j - 1, 1], normals[j - 1, 2])
        out[j, 0] = out[j - 1, 0] + seg * math.cos(h)
        out[j, 1] = out[j - 1, 1] + seg * math.sin(h)
        ax, ay, az = bx, by, bz


@njit(cache=True, nogil=True)
def _side(d, zero_positive):
    """Side of a plane: ``d > 0``, with ``d == 0`` on the positive side iff asked."""
    return d > 0.0 or (zero_positive and d == 0.0)


@njit(cache=True, nogil=True)
def trace_planes(grid, bpar, a0, normal, pts, bout, valid):
    """Intersect the planes through the reference samples with every isocurve.

    ``grid`` (na, nb, 3): isocurve ``i`` is ``grid[i, :]`` (running along b, parameters
    ``bpar`` (nb,)); the reference curve is ``grid[a0]``. Plane ``j`` passes through
    ``grid[a0, j]`` with unit ``normal``. Starting at the reference sample, the plane's
    section is marched across the quad strips between consecutive isocurves (marching
    squares on the signed distances), so the point kept on each curve is the one connected
    to the previous one. Outputs: ``pts`` (na, nb, 3) the crossing of plane ``j`` with curve
    ``i``, ``bout`` (na, nb) its b parameter, ``valid`` (na, nb) uint8 — set only on the
    contiguous run of curves reached from the reference; the march stops where the section
    leaves the surface or turns back.
    """
    na, nb = grid.shape[0], grid.shape[1]
    h = np.empty((na, nb))
    for i in range(na):
        for k in range(nb):
            h[i, k] = (
                grid[i, k, 0] * normal[0] + grid[i, k, 1] * normal[1] + grid[i, k, 2] * normal[2]
            )
    for i in range(na):
        for k in range(nb):
            valid[i, k] = 0
    for j in range(nb):
        hj = h[a0, j]
        pts[a0, j, 0] = grid[a0, j, 0]
        pts[a0, j, 1] = grid[a0, j, 1]
        pts[a0, j, 2] = grid[a0, j, 2]
        bout[a0, j] = bpar[j]
        valid[a0, j] = 1
        # the reference segment carrying the crossing (M_j itself, at one end of it): M_j
        # has distance 0, counted on the side (zp: non-negative, else negative) that makes
        # a sign change with a neighbour — at an end of the reference only one neighbour
        # exists, and the first/last plane must not be lost
        entry = -1
        zp = True
        lo = h[a0, j - 1] - hj if j >= 1 else 0.0
        hi = h[a0, j + 1] - hj if j + 1 < nb else 0.0
        if lo < 0.0:
            entry = j - 1
        elif hi < 0.0:
            entry = j
        elif lo > 0.0:
            entry, zp = j - 1, False
        elif hi > 0.0:
            entry, zp = j, False
        if entry < 0:
            continue
        for step in (1, -1):
            i = a0
            k = entry
            while True:
                far = i + step
                if far < 0 or far >= na:
                    break
                kk = k
                side = 0  # entered the quad through: 0 near edge, 1 low rung, 2 high rung
                found = False
                for _ in range(nb):
                    n0 = _side(h[i, kk] - hj, zp)
                    n1 = _side(h[i, kk + 1] - hj, zp)
                    f0 = _side(h[far, kk] - hj, zp)
                    f1 = _side(h[far, kk + 1] - hj, zp)
                    if f0 != f1:
                        found = True
                        break
                    low = n0 != f0
                    high = n1 != f1
                    if side == 0:
                        if low:
                            kk -= 1
                            side = 2
                        elif high:
                            kk += 1
                            side = 1
                        else:
                            break
                    elif side == 1:
                        if high:
                            kk += 1
                        else:
                            break  # the section turns back to the near curve
                    else:
                        if low:
                            kk -= 1
                        else:
                            break
                    if kk < 0 or kk > nb - 2:
                        break  # the section leaves the surface across its boundary
                if not found:
                    break
                d0 = h[far, kk] - hj
                d1 = h[far, kk + 1] - hj
                t = d0 / (d0 - d1)
                for c in range(3):
                    pts[far, j, c] = grid[far, kk, c] + t * (
                        grid[far, kk + 1, c] - grid[far, kk, c]
                    )
                bout[far, j] = bpar[kk] + t * (bpar[kk + 1] - bpar[kk])
                valid[far, j] = 1
                i = far
                k = kk


@njit(cache=True, nogil=True)
def layout_lines(pts, valid, a0, ref_xy, lx, ly, xy, arc):
    """Flat positions of the parallel-plane sections (methods §4.2 steps 2–3).

    Point ``(i, j)`` goes to ``ref_xy[j] + s·(lx, ly)`` with ``s`` its signed polyline arc
    length from the reference sample along section ``j`` (positive towards larger ``i``);
    ``arc`` (na, nb) receives ``s``.
    """
    na, nb = pts.shape[0], pts.shape[1]
    for j in range(nb):
        xy[a0, j, 0] = ref_xy[j, 0]
        xy[a0, j, 1] = ref_xy[j, 1]
        arc[a0, j] = 0.0
        for step in (1, -1):
            s = 0.0
            i = a0 + step
            while 0 <= i < na and valid[i, j]:
                dx = pts[i, j, 0] - pts[i - step, j, 0]
                dy = pts[i, j, 1] - pts[i - step, j, 1]
                dz = pts[i, j, 2] - pts[i - step, j, 2]
                s += step * math.sqrt(dx * dx + dy * dy + dz * dz)
                arc[i, j] = s
                xy[i, j, 0] = ref_xy[j, 0] + s * lx
                xy[i, j, 1] = ref_xy[j, 1] + s * ly
                i += step


@njit(cache=True, nogil=True)
def bennis_layout(grid, normals, i0, ref_xy, ref_dir3, ref_heading, xy):
    """Bennis et al. marching (methods §4.7): every transversal curve ``grid[:, j]`` starts at
    the flat reference point ``ref_xy[j]``, turns from the reference direction
    ``ref_dir3[j]`` (3D; flat heading ``ref_heading[j]``) by its crossing angle and then
    by its geodesic turning angles, keeping chord lengths, towards both ends."""
    na, nb = grid.shape[0], grid.shape[1]
    for j in range(nb):
        xy[i0, j, 0] = ref_xy[j, 0]
        xy[i0, j, 1] = ref_xy[j, 1]
        for step in (1, -1):
            ax, ay, az = ref_dir3[j, 0], ref_dir3[j, 1], ref_dir3[j, 2]
            hd = ref_heading[j]
            i = i0 + step
            while 0 <= i < na:
                p = i - step
                bx = grid[i, j, 0] - grid[p, j, 0]
                by = grid[i, j, 1] - grid[p, j, 1]
                bz = grid[i, j, 2] - grid[p, j, 2]
                seg = math.sqrt(bx * bx + by * by + bz * bz)
                if seg == 0.0:
                    xy[i, j, 0] = xy[p, j, 0]
                    xy[i, j, 1] = xy[p, j, 1]
                else:
                    hd += _turn(
                        ax,
                        ay,
                        az,
                        bx,
                        by,
                        bz,
                        normals[p, j, 0],
                        normals[p, j, 1],
                        normals[p, j, 2],
                    )
                    xy[i, j, 0] = xy[p, j, 0] + seg * math.cos(hd)
                    xy[i, j, 1] = xy[p, j, 1] + seg * math.sin(hd)
                    ax, ay, az = bx, by, bz
                i += step


@njit(cache=True, nogil=True)
def _kept_area2(e1x, e1y, e1z, e2x, e2y, e2z):
    """``|e1 × e2|`` (twice the triangle's 3D area), or 0 for a triangle without 3D area
    (at most ``_AREA_EPS`` times its longest squared edge): the faces ``quad_faces`` skips."""
    cx = e1y * e2z - e1z * e2y
    cy = e1z * e2x - e1x * e2z
    cz = e1x * e2y - e1y * e2x
    area2 = math.sqrt(cx * cx + cy * cy + cz * cz)
    e3x, e3y, e3z = e2x - e1x, e2y - e1y, e2z - e1z
    longest = max(
        e1x * e1x + e1y * e1y + e1z * e1z,
        e2x * e2x + e2y * e2y + e2z * e2z,
        e3x * e3x + e3y * e3y + e3z * e3z,
    )
    if area2 <= _AREA_EPS * longest or area2 == 0.0:
        return 0.0
    return area2


@njit(cache=True, nogil=True)
def quad_faces(xyz, index, valid, flip, out):
    """Two triangles per quad of valid vertices ``(i, j), (i+1, j), (i+1, j+1), (i, j+1)``.

    ``index`` (na, nb) maps grid positions to vertex ids; ``xyz`` (V, 3) the vertices.
    Triangles without 3D area (collapsed at a degenerate parameterization) are skipped;
    ``flip`` reverses the orientation. Returns the number of faces written to ``out``.
    """
    na, nb = valid.shape[0], valid.shape[1]
    n = 0
    for i in range(na - 1):
        for j in range(nb - 1):
            if not (valid[i, j] and valid[i + 1, j] and valid[i + 1, j + 1] and valid[i, j + 1]):
                continue
            a = index[i, j]
            b = index[i + 1, j]
            c = index[i + 1, j + 1]
            d = index[i, j + 1]
            for t in range(2):
                p, q, r = (a, b, c) if t == 0 else (a, c, d)
                e1x = xyz[q, 0] - xyz[p, 0]
                e1y = xyz[q, 1] - xyz[p, 1]
                e1z = xyz[q, 2] - xyz[p, 2]
                e2x = xyz[r, 0] - xyz[p, 0]
                e2y = xyz[r, 1] - xyz[p, 1]
                e2z = xyz[r, 2] - xyz[p, 2]
                area2 = _kept_area2(e1x, e1y, e1z, e2x, e2y, e2z)
                if area2 == 0.0:
                    continue
                out[n, 0] = p
                if flip:
                    out[n, 1] = r
                    out[n, 2] = q
                else:
                    out[n, 1] = q
                    out[n, 2] = r
                n += 1
    return n


@njit(cache=True, nogil=True)
def weighted_normal_moments(normals, weights, mask, out):
    """``out`` (3, 3) += Σ w_i² N_i N_iᵀ over samples with ``mask`` (the AᵀA of §4.5)."""
    for a in range(3):
        for b in range(3):
            out[a, b] = 0.0
    for k in range(normals.shape[0]):
        if not mask[k]:
            continue
        w = weights[k] * weights[k]
        x, y, z = normals[k, 0], normals[k, 1], normals[k, 2]
        out[0, 0] += w * x * x
        out[0, 1] += w * x * y
        out[0, 2] += w * x * z
        out[1, 1] += w * y * y
        out[1, 2] += w * y * z
        out[2, 2] += w * z * z
    out[1, 0] = out[0, 1]
    out[2, 0] = out[0, 2]
    out[2, 1] = out[1, 2]


@njit(cache=True, nogil=True)
def count_flipped(xy, faces, rel_eps):
    """Faces against the dominant flat orientation or degenerate (as ``FlatMesh.flipped``).

    ``rel_eps`` times the squared largest extent of ``xy`` is the degenerate-area bound.
    """
    n = faces.shape[0]
    if n == 0:
        return 0
    lo0, hi0, lo1, hi1 = xy[0, 0], xy[0, 0], xy[0, 1], xy[0, 1]
    for k in range(xy.shape[0]):
        lo0 = min(lo0, xy[k, 0])
        hi0 = max(hi0, xy[k, 0])
        lo1 = min(lo1, xy[k, 1])
        hi1 = max(hi1, xy[k, 1])
    ext = max(max(hi0 - lo0, hi1 - lo1), 1e-300)
    tol = rel_eps * ext * ext
    pos = 0
    neg = 0
    small_pos = 0
    small_neg = 0
    for f in range(n):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        s = 0.5 * (
            (xy[b, 0] - xy[a, 0]) * (xy[c, 1] - xy[a, 1])
            - (xy[b, 1] - xy[a, 1]) * (xy[c, 0] - xy[a, 0])
        )
        if s > 0:
            pos += 1
        elif s < 0:
            neg += 1
        if s <= tol:
            small_pos += 1
        if -s <= tol:
            small_neg += 1
    return small_pos if pos >= neg else small_neg


def polygon_slabs(polygon: np.ndarray, n_slabs: int):
    """Edges of a closed ``polygon`` (m, 2) binned by the horizontal slabs they span.

    Returns ``(lo, inv_h, start, edge)``: slab ``k`` covers ``y`` in
    ``[lo + k/inv_h, lo + (k+1)/inv_h]`` and holds edges ``edge[start[k]:start[k+1]]``
    (edge ``e`` joins vertices ``e`` and ``e + 1``). For :func:`grid_distortion`.
    """
    y0, y1 = polygon[:, 1], np.roll(polygon[:, 1], -1)
    lo, hi = float(polygon[:, 1].min()), float(polygon[:, 1].max())
    inv_h = n_slabs / max(hi - lo, 1e-300)
    k0 = np.clip(np.floor((np.minimum(y0, y1) - lo) * inv_h), 0, n_slabs - 1).astype(np.int64)
    k1 = np.clip(np.floor((np.maximum(y0, y1) - lo) * inv_h), 0, n_slabs - 1).astype(np.int64)
    span = k1 - k0 + 1
    edge = np.repeat(np.arange(len(polygon)), span)
    slab = np.repeat(k0, span) + np.arange(span.sum()) - np.repeat(np.cumsum(span) - span, span)
    order = np.argsort(slab, kind="stable")
    start = np.searchsorted(slab[order], np.arange(n_slabs + 1)).astype(np.int64)
    return lo, inv_h, start, np.ascontiguousarray(edge[order], dtype=np.int64)


@njit(cache=True, nogil=True)
def _in_polygon(x, y, polygon, lo, inv_h, start, edge):
    """Even-odd rule (as ``points_in_polygon``), over the edges of ``y``'s slab only."""
    m = polygon.shape[0]
    k = min(max(math.floor((y - lo) * inv_h), 0), start.shape[0] - 2)
    inside = False
    for q in range(start[k], start[k + 1]):
        e = edge[q]
        ax, ay = polygon[e, 0], polygon[e, 1]
        bx, by = polygon[(e + 1) % m, 0], polygon[(e + 1) % m, 1]
        if (ay > y) != (by > y):
            if x < ax + (y - ay) * (bx - ax) / (by - ay):
                inside = not inside
    return inside


@njit(cache=True, nogil=True)
def grid_distortion(pts, xy, valid, agrid, bout, flip, polygon, slabs, out):
    """Area-weighted distortion of the faces ``quad_faces`` would build, without building them.

    Per face, ``D = max(γ_max, 1/γ_min)`` of the flat → 3D affine map (as ``distortion``).
    With a non-empty ``polygon`` (m, 2) only faces whose ``(u, v)`` centroid lies inside
    count (as ``roi_face_mask``; vertex ``(i, j)`` has ``(a, b) = (agrid[i], bout[i, j])``,
    ``(u, v) = (b, a)`` when ``flip``; ``slabs`` = ``polygon_slabs(polygon, ·)``, any tuple
    of the same types without one). ``out`` (4,) receives ``Σ D·A`` and ``Σ A`` over faces
    with finite D, the 3D area of all faces counted, and the 3D area of the faces against
    the dominant flat orientation.
    """
    na, nb = valid.shape[0], valid.shape[1]
    roi = polygon.shape[0] >= 3
    lo_u, hi_u, lo_v, hi_v = 0.0, 0.0, 0.0, 0.0
    if roi:
        lo_u, hi_u = polygon[0, 0], polygon[0, 0]
        lo_v, hi_v = polygon[0, 1], polygon[0, 1]
        for e in range(polygon.shape[0]):
            lo_u = min(lo_u, polygon[e, 0])
            hi_u = max(hi_u, polygon[e, 0])
            lo_v = min(lo_v, polygon[e, 1])
            hi_v = max(hi_v, polygon[e, 1])
    sum_da, sum_a, total, pos, neg = 0.0, 0.0, 0.0, 0.0, 0.0
    for i in range(na - 1):
        for j in range(nb - 1):
            if not (valid[i, j] and valid[i + 1, j] and valid[i + 1, j + 1] and valid[i, j + 1]):
                continue
            for t in range(2):
                # (a, b, c) = ((i, j), (i+1, j), (i+1, j+1)) or ((i, j), (i+1, j+1), (i, j+1))
                i1, j1 = i + 1, j + t
                i2, j2 = i + 1 - t, j + 1
                e1x = pts[i1, j1, 0] - pts[i, j, 0]
                e1y = pts[i1, j1, 1] - pts[i, j, 1]
                e1z = pts[i1, j1, 2] - pts[i, j, 2]
                e2x = pts[i2, j2, 0] - pts[i, j, 0]
                e2y = pts[i2, j2, 1] - pts[i, j, 1]
                e2z = pts[i2, j2, 2] - pts[i, j, 2]
                area2 = _kept_area2(e1x, e1y, e1z, e2x, e2y, e2z)
                if area2 == 0.0:
                    continue  # quad_faces skips it
                if roi:
                    ca = (agrid[i] + agrid[i1] + agrid[i2]) / 3.0
                    cb = (bout[i, j] + bout[i1, j1] + bout[i2, j2]) / 3.0
                    cu, cv = (cb, ca) if flip else (ca, cb)
                    if cu < lo_u or cu > hi_u or cv < lo_v or cv > hi_v:
                        continue
                    if not _in_polygon(cu, cv, polygon, slabs[0], slabs[1], slabs[2], slabs[3]):
                        continue
                area = 0.5 * area2
                total += area
                # flat edges (f00, f10), (f01, f11) as the columns of F; the map's first
                # fundamental form is G = F⁻ᵀ M F⁻¹ = adj(F)ᵀ M adj(F) / det² with
                # M = E3ᵀE3 the 3D edges' Gram matrix (no inverse, no E3·F⁻¹ product)
                f00 = xy[i1, j1, 0] - xy[i, j, 0]
                f10 = xy[i1, j1, 1] - xy[i, j, 1]
                f01 = xy[i2, j2, 0] - xy[i, j, 0]
                f11 = xy[i2, j2, 1] - xy[i, j, 1]
                det = f00 * f11 - f01 * f10
                if det > 0.0:
                    pos += area
                elif det < 0.0:
                    neg += area
                if abs(det) <= 1e-300:
                    continue  # infinite D: left out of the mean, as in ``distortion``
                ma = e1x * e1x + e1y * e1y + e1z * e1z
                mb = e1x * e2x + e1y * e2y + e1z * e2z
                mc = e2x * e2x + e2y * e2y + e2z * e2z
                d2 = det * det
                ga = (ma * f11 * f11 - 2.0 * mb * f11 * f10 + mc * f10 * f10) / d2
                gc = (ma * f01 * f01 - 2.0 * mb * f01 * f00 + mc * f00 * f00) / d2
                gb = (mb * (f11 * f00 + f10 * f01) - ma * f11 * f01 - mc * f10 * f00) / d2
                # eigenvalues as in ``distortion`` (no cancellation when G is near isotropic)
                half = 0.5 * (ga + gc)
                root = math.sqrt(max(0.25 * (ga - gc) * (ga - gc) + gb * gb, 0.0))
                lam_min = max(half - root, 0.0)
                if lam_min <= 0.0:
                    continue
                d = max(math.sqrt(half + root), 1.0 / math.sqrt(lam_min))
                sum_da += d * area
                sum_a += area
    out[0] = sum_da
    out[1] = sum_a
    out[2] = total
    out[3] = min(pos, neg)


@njit(cache=True, nogil=True)
def chord_alignment(points, axis, n_p, s0, s1):
    """Mean ``|cos|`` between ``n_p`` and the chords along ``axis`` of ``points[::s0, ::s1]``."""
    na, nb = points.shape[0], points.shape[1]
    dot, length = 0.0, 0.0
    for i in range(0, na, s0):
        for j in range(0, nb, s1):
            i2, j2 = (i + s0, j) if axis == 0 else (i, j + s1)
            if i2 >= na or j2 >= nb:
                continue
            dx = points[i2, j2, 0] - points[i, j, 0]
            dy = points[i2, j2, 1] - points[i, j, 1]
            dz = points[i2, j2, 2] - points[i, j, 2]
            seg = math.sqrt(dx * dx + dy * dy + dz * dz)
            if seg > 0.0:
                dot += abs(dx * n_p[0] + dy * n_p[1] + dz * n_p[2])
                length += seg
    return dot / length if length > 0.0 else 0.0


@njit(cache=True, nogil=True)
def section_frame(ref, ref_xy, j0, n0, n_p, flip, grazing, out):
    """Lay the flat reference so the focus is at the origin and the lines run along +y.

    The tangent plane at the focus maps to the flat plane by the rotation taking the
    reference's central chord at ``j0`` (one-sided at an end) to its flat image; the
    section direction ``n_p × n0`` (oriented towards increasing a) keeps its crossing
    angle with it. ``ref_xy`` (nb, 2) is turned and shifted in place; ``out`` (3,)
    receives ``status`` (0 ok, 1 the reference runs along the normal, 2 the plane
    contains the reference: ``|sin| < grazing``), ``cos`` and ``sin`` of the crossing.
    """
    nb = ref.shape[0]
    k0, k1 = max(j0 - 1, 0), min(j0 + 1, nb - 1)
    cx, cy, cz = ref[k1, 0] - ref[k0, 0], ref[k1, 1] - ref[k0, 1], ref[k1, 2] - ref[k0, 2]
    fx, fy = ref_xy[k1, 0] - ref_xy[k0, 0], ref_xy[k1, 1] - ref_xy[k0, 1]
    nx, ny, nz = n0[0], n0[1], n0[2]
    cn = cx * nx + cy * ny + cz * nz
    ax, ay, az = cx - cn * nx, cy - cn * ny, cz - cn * nz
    la = math.sqrt(ax * ax + ay * ay + az * az)
    if la <= 1e-12 * max(math.sqrt(cx * cx + cy * cy + cz * cz), 1e-300):
        out[0] = 1.0
        return
    ax, ay, az = ax / la, ay / la, az / la  # e1
    bx, by, bz = ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax  # e2 = n0 × e1
    px, py, pz = n_p[0], n_p[1], n_p[2]
    tx, ty, tz = py * nz - pz * ny, pz * nx - px * nz, px * ny - py * nx  # n_p × n0
    lt = math.sqrt(tx * tx + ty * ty + tz * tz)
    tx, ty, tz = tx / lt, ty / lt, tz / lt
    # orient the section towards increasing a, i.e. keep (section, reference) as (a, b)
    qx, qy, qz = ty * az - tz * ay, tz * ax - tx * az, tx * ay - ty * ax  # t × e1
    sense = -1.0 if flip else 1.0
    if (qx * nx + qy * ny + qz * nz) * sense < 0:
        tx, ty, tz = -tx, -ty, -tz
    cos_c = tx * ax + ty * ay + tz * az
    sin_c = tx * bx + ty * by + tz * bz
    out[1] = cos_c
    out[2] = sin_c
    if abs(sin_c) < grazing:
        out[0] = 2.0
        return
    out[0] = 0.0
    line_angle = math.atan2(fy, fx) + math.atan2(sin_c, cos_c)
    turn = 0.5 * math.pi - line_angle
    c, s = math.cos(turn), math.sin(turn)
    x0, y0 = ref_xy[j0, 0], ref_xy[j0, 1]
    for j in range(nb):
        x, y = ref_xy[j, 0] - x0, ref_xy[j, 1] - y0
        ref_xy[j, 0] = x * c - y * s
        ref_xy[j, 1] = x * s + y * c


@njit(cache=True, nogil=True)
def gather_vertices(
    pts, xy, arc, valid, agrid, bout, flip, index, xyz, xy_out, uv, ordered, extent
):
    """The flat mesh's vertices: the valid grid points in row-major order.

    ``index`` (na, nb) receives vertex ids (-1 where not valid); ``xyz``, ``xy_out``,
    ``uv`` (V, ·) the positions and ``(u, v)`` (``(b, a)`` when ``flip``); ``ordered`` (V,)
    the ids section by section (column ``j``), each in order of ``i``; ``extent`` (nb,) the
    arc-length span of each section.
    """
    na, nb = valid.shape[0], valid.shape[1]
    k = 0
    for i in range(na):
        for j in range(nb):
            if not valid[i, j]:
                index[i, j] = -1
                continue
            index[i, j] = k
            for c in range(3):
                xyz[k, c] = pts[i, j, c]
            xy_out[k, 0] = xy[i, j, 0]
            xy_out[k, 1] = xy[i, j, 1]
            if flip:
                uv[k, 0] = bout[i, j]
                uv[k, 1] = agrid[i]
            else:
                uv[k, 0] = agrid[i]
                uv[k, 1] = bout[i, j]
            k += 1
    m = 0
    for j in range(nb):
        lo, hi = 0.0, 0.0
        for i in range(na):
            if valid[i, j]:
                ordered[m] = index[i, j]
                m += 1
                lo = min(lo, arc[i, j])
                hi = max(hi, arc[i, j])
        extent[j] = hi - lo


@njit(cache=True, nogil=True)
def lay_sections(grid, bpar, ref_normals, a0, j0, n_p, n0, flip, grazing, frame):
    """The parallel-planes layout on one grid (methods §4.2) in one call.

    The reference ``grid[a0]`` by curve flattening (``flatten_polyline``), laid so the
    focus ``j0`` is at the origin and the sections run along +y (``section_frame``, whose
    status lands in ``frame``), then the sections (``trace_planes``) on parallel lines
    (``layout_lines``). Returns ``pts, bout, valid, xy, arc`` (unset if ``frame[0] != 0``).
    """
    na, nb = grid.shape[0], grid.shape[1]
    pts = np.empty((na, nb, 3))
    bout = np.empty((na, nb))
    valid = np.zeros((na, nb), dtype=np.uint8)
    xy = np.empty((na, nb, 2))
    arc = np.empty((na, nb))
    ref = grid[a0]
    ref_xy = np.empty((nb, 2))
    din = np.empty(3)
    for c in range(3):
        din[c] = ref[1, c] - ref[0, c]
    flatten_polyline(ref, ref_normals, 0.0, 0.0, 0.0, din, ref_xy)
    section_frame(ref, ref_xy, j0, n0, n_p, flip, grazing, frame)
    if frame[0] == 0.0:
        trace_planes(grid, bpar, a0, n_p, pts, bout, valid)
        layout_lines(pts, valid, a0, ref_xy, 0.0, 1.0, xy, arc)
    return pts, bout, valid, xy, arc
