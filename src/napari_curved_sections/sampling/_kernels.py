"""Numba kernels of the sampling package (private; wrappers validate and cast).

Conventions shared by every kernel:

* A *sample* is ``(l, p)``: layer ``l`` of point ``p``. Its world position is
  ``base[p] + offs[l] * dirs[p]`` (``dirs`` may have one row, broadcast to all points);
  plain point sampling uses one layer with ``offs = [0]``.
* World → voxel: ``q = lin @ (w - b)`` when ``has_aff`` else ``q = w``; then
  ``v = (q - t) / s``. ``xf`` packs ``lin`` (rows 0–2), ``b`` (3), ``t`` (4), ``s`` (5).
* A sample is *inside* when ``0 <= v <= n - 1`` on every axis (False for NaN), the
  convention of ``scipy.ndimage.map_coordinates(mode="constant")``.
* Order 0 takes voxel ``floor(v + 0.5)`` (scipy rounds halves up); order 1 takes
  ``floor(v)`` and, where the fraction ``t > 0``, ``floor(v) + 1``: exactly the voxels with
  a non-zero trilinear weight.
* Volumes and chunks are 4D ``(z, y, x, c)``; outputs are ``(L, N, C)``; every kernel
  writes float64 (one compiled specialization per volume dtype, none per output dtype).
* Inputs are passed read-only (:func:`.._threads.readonly`), outputs writable: numba
  compiles a separate specialization for a read-only array, and callers hand in both
  kinds (frozen meshes, read-only volumes and normals).
* Parallel work: each public kernel is a thin Python function splitting its outer loop
  over threads (:func:`.._threads.split`) and calling a serial ``nogil`` range kernel
  ``_name(..., lo, hi)`` (a numba parfor compiles 3–4 times slower, issue 23).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._threads import readonly as _ro
from .._threads import split

#: Points per parallel work item (lets a thread cache its last chunk).
BLOCK = 2048
#: Row bands the rasterizer splits the image into (work items of its parallel loop).
RASTER_BANDS = 32


@njit(cache=True, nogil=True)
def _voxel(base, dirs, offs, xf, has_aff, p, l):
    q = np.int64(p)  # prange indices may be unsigned; keep the select integer-typed
    dp = q if dirs.shape[0] > 1 else np.int64(0)
    w0 = base[p, 0] + offs[l] * dirs[dp, 0]
    w1 = base[p, 1] + offs[l] * dirs[dp, 1]
    w2 = base[p, 2] + offs[l] * dirs[dp, 2]
    if has_aff:
        a0 = w0 - xf[3, 0]
        a1 = w1 - xf[3, 1]
        a2 = w2 - xf[3, 2]
        w0 = xf[0, 0] * a0 + xf[0, 1] * a1 + xf[0, 2] * a2
        w1 = xf[1, 0] * a0 + xf[1, 1] * a1 + xf[1, 2] * a2
        w2 = xf[2, 0] * a0 + xf[2, 1] * a1 + xf[2, 2] * a2
    return (w0 - xf[4, 0]) / xf[5, 0], (w1 - xf[4, 1]) / xf[5, 1], (w2 - xf[4, 2]) / xf[5, 2]


@njit(cache=True, nogil=True)
def _inside(vz, vy, vx, nz, ny, nx):
    return 0.0 <= vz <= nz - 1 and 0.0 <= vy <= ny - 1 and 0.0 <= vx <= nx - 1


def gather_single(vol, base, dirs, offs, xf, has_aff, order, fill, out, mask):
    """Sample one in-memory 4D volume into ``out`` (L, N, C) and ``mask`` (L, N)."""
    vol, base, dirs, offs, xf = _ro(vol, base, dirs, offs, xf)
    split(_gather_single, base.shape[0], vol, base, dirs, offs, xf, has_aff, order, fill, out,
          mask)  # fmt: skip


@njit(cache=True, nogil=True)
def _gather_single(vol, base, dirs, offs, xf, has_aff, order, fill, out, mask, lo, hi):
    nz, ny, nx, nc = vol.shape
    nl = offs.shape[0]
    for p in range(lo, hi):
        for l in range(nl):
            vz, vy, vx = _voxel(base, dirs, offs, xf, has_aff, p, l)
            if not _inside(vz, vy, vx, nz, ny, nx):
                mask[l, p] = False
                for c in range(nc):
                    out[l, p, c] = fill
                continue
            mask[l, p] = True
            if order == 0:
                iz = math.floor(vz + 0.5)
                iy = math.floor(vy + 0.5)
                ix = math.floor(vx + 0.5)
                for c in range(nc):
                    out[l, p, c] = vol[iz, iy, ix, c]
                continue
            iz = math.floor(vz)
            iy = math.floor(vy)
            ix = math.floor(vx)
            tz = vz - iz
            ty = vy - iy
            tx = vx - ix
            jz = iz + 1 if tz > 0.0 else iz
            jy = iy + 1 if ty > 0.0 else iy
            jx = ix + 1 if tx > 0.0 else ix
            for c in range(nc):
                c000 = np.float64(vol[iz, iy, ix, c])
                c001 = np.float64(vol[iz, iy, jx, c])
                c010 = np.float64(vol[iz, jy, ix, c])
                c011 = np.float64(vol[iz, jy, jx, c])
                c100 = np.float64(vol[jz, iy, ix, c])
                c101 = np.float64(vol[jz, iy, jx, c])
                c110 = np.float64(vol[jz, jy, ix, c])
                c111 = np.float64(vol[jz, jy, jx, c])
                c00 = c000 * (1.0 - tx) + c001 * tx
                c01 = c010 * (1.0 - tx) + c011 * tx
                c10 = c100 * (1.0 - tx) + c101 * tx
                c11 = c110 * (1.0 - tx) + c111 * tx
                c0 = c00 * (1.0 - ty) + c01 * ty
                c1 = c10 * (1.0 - ty) + c11 * ty
                out[l, p, c] = c0 * (1.0 - tz) + c1 * tz


def gather_scalar(vol, pts, xf, has_aff, order, fill, out, mask):
    """Fast path of :func:`gather_single`: 3D scalar ``vol``, one layer, ``out`` (N,).

    Same conventions and results.
    """
    vol, pts, offs, xf = _ro(vol, pts, np.zeros(1), xf)
    split(_gather_scalar, pts.shape[0], vol, pts, offs, xf, has_aff, order, fill, out, mask)


@njit(cache=True, nogil=True)
def _gather_scalar(vol, pts, offs, xf, has_aff, order, fill, out, mask, lo, hi):
    nz, ny, nx = vol.shape
    layer = lo - lo  # 0, as a variable: the same specialization of _voxel as the others
    for p in range(lo, hi):
        vz, vy, vx = _voxel(pts, pts, offs, xf, has_aff, p, layer)
        if not _inside(vz, vy, vx, nz, ny, nx):
            mask[p] = False
            out[p] = fill
            continue
        mask[p] = True
        if order == 0:
            out[p] = vol[math.floor(vz + 0.5), math.floor(vy + 0.5), math.floor(vx + 0.5)]
            continue
        iz = math.floor(vz)
        iy = math.floor(vy)
        ix = math.floor(vx)
        tz = vz - iz
        ty = vy - iy
        tx = vx - ix
        # a neighbour of weight 0 is not read (a NaN there must not poison the sample)
        jz = iz + 1 if tz > 0.0 else iz
        jy = iy + 1 if ty > 0.0 else iy
        jx = ix + 1 if tx > 0.0 else ix
        c00 = np.float64(vol[iz, iy, ix]) * (1.0 - tx) + np.float64(vol[iz, iy, jx]) * tx
        c01 = np.float64(vol[iz, jy, ix]) * (1.0 - tx) + np.float64(vol[iz, jy, jx]) * tx
        c10 = np.float64(vol[jz, iy, ix]) * (1.0 - tx) + np.float64(vol[jz, iy, jx]) * tx
        c11 = np.float64(vol[jz, jy, ix]) * (1.0 - tx) + np.float64(vol[jz, jy, jx]) * tx
        c0 = c00 * (1.0 - ty) + c01 * ty
        c1 = c10 * (1.0 - ty) + c11 * ty
        out[p] = c0 * (1.0 - tz) + c1 * tz


def scan_chunks(base, dirs, offs, xf, has_aff, order, shape, cz, cy, cx, gy, gx, marks, mask):
    """Compute ``mask`` (L, N) and set ``marks[chunk_id] = 1`` for every touched chunk.

    ``cz``/``cy``/``cx`` map a voxel index to its chunk index along each axis; chunk ids
    are ``(kz * gy + ky) * gx + kx``. Marks are read before they are written (threads share
    those cache lines) and concurrent writes store the same value (benign).
    """
    base, dirs, offs, xf, shape, cz, cy, cx = _ro(base, dirs, offs, xf, shape, cz, cy, cx)
    split(_scan_chunks, base.shape[0], base, dirs, offs, xf, has_aff, order, shape, cz, cy, cx,
          gy, gx, marks, mask, grain=BLOCK)  # fmt: skip


@njit(cache=True, nogil=True)
def _scan_chunks(
    base, dirs, offs, xf, has_aff, order, shape, cz, cy, cx, gy, gx, marks, mask, lo, hi
):
    nz, ny, nx = shape[0], shape[1], shape[2]
    nl = offs.shape[0]
    last = -1
    for p in range(lo, hi):
        for l in range(nl):
            vz, vy, vx = _voxel(base, dirs, offs, xf, has_aff, p, l)
            if not _inside(vz, vy, vx, nz, ny, nx):
                mask[l, p] = False
                continue
            mask[l, p] = True
            if order == 0:
                k = (cz[math.floor(vz + 0.5)] * gy + cy[math.floor(vy + 0.5)]) * gx + cx[
                    math.floor(vx + 0.5)
                ]
                if k != last:
                    last = k
                    if marks[k] == 0:
                        marks[k] = 1
                continue
            iz = math.floor(vz)
            iy = math.floor(vy)
            ix = math.floor(vx)
            jz = iz + 1 if vz > iz else iz
            jy = iy + 1 if vy > iy else iy
            jx = ix + 1 if vx > ix else ix
            k0 = (cz[iz] * gy + cy[iy]) * gx + cx[ix]
            k1 = (cz[jz] * gy + cy[jy]) * gx + cx[jx]
            if k0 == k1:  # all neighbours in one chunk
                if k0 != last:
                    last = k0
                    if marks[k0] == 0:
                        marks[k0] = 1
                continue
            for kz in (cz[iz], cz[jz]):
                for ky in (cy[iy], cy[jy]):
                    for kx in (cx[ix], cx[jx]):
                        k = (kz * gy + ky) * gx + kx
                        if marks[k] == 0:
                            marks[k] = 1


@njit(cache=True, nogil=True)
def _find(ids, key):
    lo = 0
    hi = ids.shape[0] - 1
    while lo <= hi:
        mid = (lo + hi) >> 1
        v = ids[mid]
        if v == key:
            return mid
        if v < key:
            lo = mid + 1
        else:
            hi = mid - 1
    return -1


def gather_chunks(
    buf, slot_off, ids, base, dirs, offs, xf, has_aff, order, shape, cz, cy, cx, sz, sy, sx,
    ny_c, nx_c, gy, gx, out,
):  # fmt: skip
    """Add one batch of chunks' contributions to ``out`` (L, N, C): see
    :func:`_gather_chunks`; the points are split over threads."""
    buf, slot_off, ids, base, dirs, offs, xf, shape = _ro(
        buf, slot_off, ids, base, dirs, offs, xf, shape
    )
    cz, cy, cx, sz, sy, sx, ny_c, nx_c = _ro(cz, cy, cx, sz, sy, sx, ny_c, nx_c)
    split(_gather_chunks, base.shape[0], buf, slot_off, ids, base, dirs, offs, xf, has_aff,
          order, shape, cz, cy, cx, sz, sy, sx, ny_c, nx_c, gy, gx, out, grain=BLOCK)  # fmt: skip


@njit(cache=True, nogil=True)
def _gather_chunks(
    buf,
    slot_off,
    ids,
    base,
    dirs,
    offs,
    xf,
    has_aff,
    order,
    shape,
    cz,
    cy,
    cx,
    sz,
    sy,
    sx,
    ny_c,
    nx_c,
    gy,
    gx,
    out,
    lo_p,
    hi_p,
):
    """Add one batch of chunks' contributions to ``out`` (L, N, C) for points
    ``[lo_p, hi_p)``.

    The batch's chunks are packed C-order, one after another, in the flat ``buf``; chunk
    ``ids[s]`` (sorted) starts at ``buf[slot_off[s]]``. ``sz``/``sy``/``sx`` give each
    chunk's first voxel along each axis and ``ny_c``/``nx_c`` each chunk's y/x size (by
    chunk index along that axis). Order 1 adds ``weight * value`` for every neighbour voxel
    lying in a chunk of this batch (``out`` starts at zero; every voxel lies in exactly one
    chunk, so after all batches each inside sample holds its full trilinear sum). Order 0
    stores the nearest voxel. Each piece of points remembers its last chunk, as
    neighbouring samples mostly share one.
    """
    nz, ny, nx = shape[0], shape[1], shape[2]
    nl = offs.shape[0]
    nc = out.shape[2]
    lo = ids[0]
    hi = ids[ids.shape[0] - 1]
    span = gy * gx + gx + 1
    last_cid = -1
    s = -1
    base_off = 0
    s_y = 0
    s_x = 0
    for p in range(lo_p, hi_p):
        for l in range(nl):
            vz, vy, vx = _voxel(base, dirs, offs, xf, has_aff, p, l)
            if not _inside(vz, vy, vx, nz, ny, nx):
                continue
            if order == 0:
                jz = math.floor(vz + 0.5)
                jy = math.floor(vy + 0.5)
                jx = math.floor(vx + 0.5)
                kz, ky, kx = cz[jz], cy[jy], cx[jx]
                cid = (kz * gy + ky) * gx + kx
                if cid != last_cid:
                    last_cid = cid
                    s = _find(ids, cid) if lo <= cid <= hi else -1
                    if s >= 0:
                        s_y = ny_c[ky]
                        s_x = nx_c[kx]
                        base_off = slot_off[s] // nc - ((sz[kz] * s_y + sy[ky]) * s_x + sx[kx])
                if s < 0:
                    continue
                at = (base_off + (jz * s_y + jy) * s_x + jx) * nc
                for c in range(nc):
                    out[l, p, c] = buf[at + c]
                continue
            iz = math.floor(vz)
            iy = math.floor(vy)
            ix = math.floor(vx)
            first = (cz[iz] * gy + cy[iy]) * gx + cx[ix]
            if first > hi or first + span < lo:
                continue
            tz = vz - iz
            ty = vy - iy
            tx = vx - ix
            jz = iz + 1 if tz > 0.0 else iz
            jy = iy + 1 if ty > 0.0 else iy
            jx = ix + 1 if tx > 0.0 else ix
            if (cz[jz] * gy + cy[jy]) * gx + cx[jx] == first:
                # fast path: all neighbours in one chunk (the common case)
                if first != last_cid:
                    last_cid = first
                    s = _find(ids, first) if lo <= first <= hi else -1
                    if s >= 0:
                        kz, ky, kx = cz[iz], cy[iy], cx[ix]
                        s_y = ny_c[ky]
                        s_x = nx_c[kx]
                        base_off = slot_off[s] // nc - ((sz[kz] * s_y + sy[ky]) * s_x + sx[kx])
                if s < 0:
                    continue
                a00 = base_off + (iz * s_y + iy) * s_x
                a01 = base_off + (iz * s_y + jy) * s_x
                a10 = base_off + (jz * s_y + iy) * s_x
                a11 = base_off + (jz * s_y + jy) * s_x
                for c in range(nc):
                    c00 = (
                        np.float64(buf[(a00 + ix) * nc + c]) * (1.0 - tx)
                        + np.float64(buf[(a00 + jx) * nc + c]) * tx
                    )
                    c01 = (
                        np.float64(buf[(a01 + ix) * nc + c]) * (1.0 - tx)
                        + np.float64(buf[(a01 + jx) * nc + c]) * tx
                    )
                    c10 = (
                        np.float64(buf[(a10 + ix) * nc + c]) * (1.0 - tx)
                        + np.float64(buf[(a10 + jx) * nc + c]) * tx
                    )
                    c11 = (
                        np.float64(buf[(a11 + ix) * nc + c]) * (1.0 - tx)
                        + np.float64(buf[(a11 + jx) * nc + c]) * tx
                    )
                    c0 = c00 * (1.0 - ty) + c01 * ty
                    c1 = c10 * (1.0 - ty) + c11 * ty
                    out[l, p, c] = c0 * (1.0 - tz) + c1 * tz
                continue
            acc0 = 0.0
            acc1 = 0.0
            acc2 = 0.0
            acc3 = 0.0
            hit = False
            for dz in range(2 if tz > 0.0 else 1):
                jz = iz + dz
                wz = tz if dz else 1.0 - tz
                kz = cz[jz]
                for dy in range(2 if ty > 0.0 else 1):
                    jy = iy + dy
                    wy = wz * (ty if dy else 1.0 - ty)
                    ky = cy[jy]
                    for dx in range(2 if tx > 0.0 else 1):
                        jx = ix + dx
                        kx = cx[jx]
                        cid = (kz * gy + ky) * gx + kx
                        if cid != last_cid:
                            last_cid = cid
                            s = _find(ids, cid) if lo <= cid <= hi else -1
                            if s >= 0:
                                s_y = ny_c[ky]
                                s_x = nx_c[kx]
                                base_off = slot_off[s] // nc - (
                                    (sz[kz] * s_y + sy[ky]) * s_x + sx[kx]
                                )
                        if s < 0:
                            continue
                        hit = True
                        w = wy * (tx if dx else 1.0 - tx)
                        at = (base_off + (jz * s_y + jy) * s_x + jx) * nc
                        acc0 += w * np.float64(buf[at])
                        if nc > 1:
                            acc1 += w * np.float64(buf[at + 1])
                        if nc > 2:
                            acc2 += w * np.float64(buf[at + 2])
                        if nc > 3:
                            acc3 += w * np.float64(buf[at + 3])
            if hit:
                out[l, p, 0] += acc0
                if nc > 1:
                    out[l, p, 1] += acc1
                if nc > 2:
                    out[l, p, 2] += acc2
                if nc > 3:
                    out[l, p, 3] += acc3


@njit(cache=True, nogil=True)
def _edge(q, i, j, p0, p1):
    """Exact integer edge function of the directed edge i -> j at (p0, p1); pixel in?

    ``q`` holds integer vertex coordinates (so the value is exact, see :func:`rasterize`).
    It is evaluated from the lower vertex index and negated for the other direction; a
    zero value is owned by the edge direction ``d0 > 0`` or ``d0 == 0 and d1 > 0``, i.e.
    the pixel centre shifted by ``(-eps**2, eps)``.
    """
    u = min(i, j)
    v = max(i, j)
    d0 = q[v, 0] - q[u, 0]
    d1 = q[v, 1] - q[u, 1]
    ek = d0 * (p1 - q[u, 1]) - d1 * (p0 - q[u, 0])
    if u != i:
        ek = -ek
        d0 = -d0
        d1 = -d1
    if ek > 0:
        return ek, True
    if ek == 0 and (d0 > 0 or (d0 == 0 and d1 > 0)):
        return ek, True
    return ek, False


@njit(cache=True, nogil=True)
def _edge_f(xy, i, j, p0, p1):
    """Floating-point edge function of i -> j at (p0, p1) (for barycentric weights)."""
    return (xy[j, 0] - xy[i, 0]) * (p1 - xy[i, 1]) - (xy[j, 1] - xy[i, 1]) * (p0 - xy[i, 0])


def rasterize(
    xy, q, unit, faces, origin, ps, xyz, uv, normals, normal_mode, face_out, xyz_out, uv_out,
    nrm_out,
):  # fmt: skip
    """Rasterize flat triangles (see :func:`_rasterize`), the image's row bands on
    several threads."""
    xy, q, faces, origin, xyz, uv, normals = _ro(xy, q, faces, origin, xyz, uv, normals)
    split(_rasterize, min(face_out.shape[0], RASTER_BANDS), xy, q, unit, faces, origin, ps,
          xyz, uv, normals, normal_mode, face_out, xyz_out, uv_out, nrm_out, grain=1)  # fmt: skip


@njit(cache=True, nogil=True)
def _rasterize(
    xy,
    q,
    unit,
    faces,
    origin,
    ps,
    xyz,
    uv,
    normals,
    normal_mode,
    face_out,
    xyz_out,
    uv_out,
    nrm_out,
    band_lo,
    band_hi,
):
    """Rasterize flat triangles onto pixel centres ``origin + (row, col) * ps``, bands
    ``[band_lo, band_hi)`` of ``min(H, RASTER_BANDS)``.

    Coverage is decided exactly on integer coordinates: ``q`` (V, 2) int64 are the vertex
    positions in units of ``1 / unit`` pixel relative to ``origin`` (so pixel centre
    ``(r, c)`` is exactly ``(r * unit, c * unit)``) and every edge function is an exact
    int64 value. Each pixel centre strictly inside a triangle, or on an edge that the tie
    rule gives to it, gets the triangle id in ``face_out`` and the barycentric
    interpolation (computed in floating point from ``xy``) of ``xyz``, ``uv`` and the
    normals (``normal_mode`` 1 = per-face ``normals`` (F, 3), 2 = per-vertex (V, 3)
    renormalized, 0 = none). Edge functions are evaluated from the lower to the higher
    vertex index and negated as needed, so two triangles sharing an edge see exactly
    opposite values, and the tie rule (edge direction ``d`` in the counter-clockwise
    triangle owns a pixel on it iff ``d0 > 0`` or ``d0 == 0 and d1 > 0``) is a consistent
    infinitesimal shift of the pixel centre: shared edges and vertices are covered exactly
    once. Degenerate triangles cover nothing; where flat triangles overlap, the later one
    wins. Rows are split in bands rasterized in parallel; each band visits the triangles
    in order, so the result does not depend on the thread count.
    """
    h = face_out.shape[0]
    n_bands = min(h, RASTER_BANDS)
    for band in range(band_lo, band_hi):
        _raster_band(
            xy,
            q,
            unit,
            faces,
            origin,
            ps,
            xyz,
            uv,
            normals,
            normal_mode,
            face_out,
            xyz_out,
            uv_out,
            nrm_out,
            band * h // n_bands,
            (band + 1) * h // n_bands - 1,
        )


@njit(cache=True, nogil=True)
def _raster_band(
    xy,
    q,
    unit,
    faces,
    origin,
    ps,
    xyz,
    uv,
    normals,
    normal_mode,
    face_out,
    xyz_out,
    uv_out,
    nrm_out,
    band_lo,
    band_hi,
):
    w = face_out.shape[1]
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        area2 = (q[b, 0] - q[a, 0]) * (q[c, 1] - q[a, 1]) - (q[b, 1] - q[a, 1]) * (
            q[c, 0] - q[a, 0]
        )
        if area2 == 0:
            continue
        if area2 < 0:
            b, c = c, b
        lo0 = min(q[a, 0], q[b, 0], q[c, 0])
        hi0 = max(q[a, 0], q[b, 0], q[c, 0])
        lo1 = min(q[a, 1], q[b, 1], q[c, 1])
        hi1 = max(q[a, 1], q[b, 1], q[c, 1])
        r0 = max(-((-lo0) // unit), band_lo)
        r1 = min(hi0 // unit, band_hi)
        if r0 > r1:
            continue
        c0 = max(-((-lo1) // unit), 0)
        c1 = min(hi1 // unit, w - 1)
        for r in range(r0, r1 + 1):
            pr = r * unit
            p0 = origin[0] + r * ps
            for col in range(c0, c1 + 1):
                pc = col * unit
                e0, ok0 = _edge(q, b, c, pr, pc)
                if not ok0:
                    continue
                e1, ok1 = _edge(q, c, a, pr, pc)
                if not ok1:
                    continue
                e2, ok2 = _edge(q, a, b, pr, pc)
                if not ok2:
                    continue
                p1 = origin[1] + col * ps
                f0 = _edge_f(xy, b, c, p0, p1)
                f1 = _edge_f(xy, c, a, p0, p1)
                f2 = _edge_f(xy, a, b, p0, p1)
                tot = f0 + f1 + f2
                if tot > 0.0:
                    la = f0 / tot
                    lb = f1 / tot
                    lc = f2 / tot
                else:  # floating point degenerate: use the exact integer weights
                    ti = np.float64(e0 + e1 + e2)
                    la = e0 / ti
                    lb = e1 / ti
                    lc = e2 / ti
                face_out[r, col] = f
                for k in range(3):
                    xyz_out[r, col, k] = la * xyz[a, k] + lb * xyz[b, k] + lc * xyz[c, k]
                for k in range(2):
                    uv_out[r, col, k] = la * uv[a, k] + lb * uv[b, k] + lc * uv[c, k]
                if normal_mode == 1:
                    for k in range(3):
                        nrm_out[r, col, k] = normals[f, k]
                elif normal_mode == 2:
                    nn = 0.0
                    for k in range(3):
                        t = la * normals[a, k] + lb * normals[b, k] + lc * normals[c, k]
                        nrm_out[r, col, k] = t
                        nn += t * t
                    nn = math.sqrt(nn)
                    for k in range(3):
                        nrm_out[r, col, k] = nrm_out[r, col, k] / nn if nn > 0 else math.nan


def atlas_lookup(img, valid, uv, face, u0, su, v0, sv, fill, out, mask):
    """Bilinear lookup of an atlas ``img`` (H, W, C) at pixel parameters ``uv`` (N, 2).

    Texel coordinates are ``row = (u - u0) su - 1/2``, ``col = (v - v0) sv - 1/2`` (texel
    centres), clamped onto ``[0, H-1] × [0, W-1]`` (edge texels extend). Only texels with
    ``valid`` (H, W) True contribute, with their weights renormalized, so masked texels
    never bleed into the result. ``mask`` (N,) receives True where the pixel is on the
    mesh (``face >= 0``) and its nearest texel is valid; ``out`` (N, C) float64 is the
    lookup there and ``fill`` elsewhere.
    """
    img, valid, uv, face = _ro(img, valid, uv, face)
    split(_atlas_lookup, uv.shape[0], img, valid, uv, face, u0, su, v0, sv, fill, out, mask)


@njit(cache=True, nogil=True)
def _atlas_lookup(img, valid, uv, face, u0, su, v0, sv, fill, out, mask, lo, hi):
    h, w, nc = img.shape
    for p in range(lo, hi):
        r = (uv[p, 0] - u0) * su - 0.5
        q = (uv[p, 1] - v0) * sv - 0.5
        ok = face[p] >= 0 and math.isfinite(r) and math.isfinite(q)
        if ok:
            r = min(max(r, 0.0), h - 1.0)
            q = min(max(q, 0.0), w - 1.0)
            ok = valid[min(math.floor(r + 0.5), h - 1), min(math.floor(q + 0.5), w - 1)]
        mask[p] = ok
        if not ok:
            for c in range(nc):
                out[p, c] = fill
            continue
        i = min(math.floor(r), h - 1)
        j = min(math.floor(q), w - 1)
        tr = r - i
        tq = q - j
        i1 = min(i + 1, h - 1)
        j1 = min(j + 1, w - 1)
        w00 = (1.0 - tr) * (1.0 - tq) if valid[i, j] else 0.0
        w01 = (1.0 - tr) * tq if valid[i, j1] else 0.0
        w10 = tr * (1.0 - tq) if valid[i1, j] else 0.0
        w11 = tr * tq if valid[i1, j1] else 0.0
        tot = w00 + w01 + w10 + w11  # > 0: the nearest texel is valid
        for c in range(nc):
            acc = np.float64(img[i, j, c]) * w00 + np.float64(img[i, j1, c]) * w01
            acc += np.float64(img[i1, j, c]) * w10 + np.float64(img[i1, j1, c]) * w11
            out[p, c] = acc / tot if tot != 1.0 else acc
