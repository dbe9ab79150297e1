"""Numba kernels: clipping flat segments and polygons against the flat triangles."""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def segment_face_intervals(a, b, tri, out):
    """Parameter interval ``[s0, s1] ⊂ [0, 1]`` of segment ``a + s (b - a)`` in each triangle.

    tri (K, 3, 2) flat triangles (any orientation); out (K, 2) receives the interval,
    ``s1 <= s0`` when the segment misses the triangle.
    """
    dx, dy = b[0] - a[0], b[1] - a[1]
    for k in range(tri.shape[0]):
        x0, y0 = tri[k, 0, 0], tri[k, 0, 1]
        x1, y1 = tri[k, 1, 0], tri[k, 1, 1]
        x2, y2 = tri[k, 2, 0], tri[k, 2, 1]
        orient = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
        sign = 1.0 if orient > 0 else -1.0
        lo, hi = 0.0, 1.0
        for e in range(3):
            px, py = tri[k, e, 0], tri[k, e, 1]
            qx, qy = tri[k, (e + 1) % 3, 0], tri[k, (e + 1) % 3, 1]
            # inside: sign * cross(q - p, x - p) >= 0, linear in s: c0 + c1 s
            ex, ey = qx - px, qy - py
            c0 = sign * (ex * (a[1] - py) - ey * (a[0] - px))
            c1 = sign * (ex * dy - ey * dx)
            if c1 == 0.0:
                if c0 < 0.0:
                    hi = -1.0
                    break
            elif c1 > 0.0:
                lo = max(lo, -c0 / c1)
            else:
                hi = min(hi, -c0 / c1)
        out[k, 0] = lo
        out[k, 1] = hi


@nb.njit(cache=True, nogil=True)
def polygon_triangle_areas(poly, tri, out):
    """Flat area of ``poly ∩ triangle`` for each triangle (Sutherland–Hodgman clipping).

    poly (m, 2) closed polygon (first vertex not repeated); tri (K, 3, 2); out (K,).
    The clip region (a triangle) is convex, so the signed area of the clipped polygon is
    exact also for a non-convex ``poly``.
    """
    m = poly.shape[0]
    cap = 8 * m + 8  # each clip at most doubles the vertex count
    buf_a = np.empty((cap, 2))
    buf_b = np.empty((cap, 2))
    for k in range(tri.shape[0]):
        x0, y0 = tri[k, 0, 0], tri[k, 0, 1]
        x1, y1 = tri[k, 1, 0], tri[k, 1, 1]
        x2, y2 = tri[k, 2, 0], tri[k, 2, 1]
        sign = 1.0 if (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0) > 0 else -1.0
        n = m
        for i in range(m):
            buf_a[i, 0] = poly[i, 0]
            buf_a[i, 1] = poly[i, 1]
        src, dst = buf_a, buf_b
        for e in range(3):
            px, py = tri[k, e, 0], tri[k, e, 1]
            ex, ey = tri[k, (e + 1) % 3, 0] - px, tri[k, (e + 1) % 3, 1] - py
            cnt = 0
            for i in range(n):
                sx, sy = src[i, 0], src[i, 1]
                tx, ty = src[(i + 1) % n, 0], src[(i + 1) % n, 1]
                ds = sign * (ex * (sy - py) - ey * (sx - px))
                dt = sign * (ex * (ty - py) - ey * (tx - px))
                if ds >= 0.0:
                    dst[cnt, 0] = sx
                    dst[cnt, 1] = sy
                    cnt += 1
                if (ds >= 0.0) != (dt >= 0.0):
                    r = ds / (ds - dt)
                    dst[cnt, 0] = sx + r * (tx - sx)
                    dst[cnt, 1] = sy + r * (ty - sy)
                    cnt += 1
            n = cnt
            src, dst = dst, src
            if n == 0:
                break
        area = 0.0
        for i in range(n):
            area += src[i, 0] * src[(i + 1) % n, 1] - src[(i + 1) % n, 0] * src[i, 1]
        out[k] = abs(0.5 * area)
