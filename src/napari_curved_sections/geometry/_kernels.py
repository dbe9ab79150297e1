"""Numba kernels of the geometry core."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .._threads import readonly, split

# (du, dv) derivative orders in the output order P, Pu, Pv, Puu, Puv, Pvv
_ORDERS = np.array([[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]], dtype=np.int64)


# Below this many points a thread costs more than it saves (measured: ~8 ms for one point
# on a loaded 2-core machine, against 0.3 ms serial).
_PARALLEL_MIN = 20_000


def coons_combine(curve_d, side_d, fu, fw, patch, corners, iu, iv, n_out, out):
    """Assemble the Coons patch at N points (see ``_combine``), on several threads when
    there are many."""
    # one specialization whatever the caller's arrays: read-only views are copied (small)
    iu, iv = (np.require(a, np.int64, "CW") for a in (iu, iv))
    split(_combine, iu.shape[0], curve_d, side_d, fu, fw, patch, corners, iu, iv, n_out, out,
          grain=_PARALLEL_MIN // 2)  # fmt: skip


@nb.njit(cache=True, nogil=True)
def _combine(curve_d, side_d, fu, fw, patch, corners, iu, iv, n_out, out, lo, hi):
    """Assemble Coons patch values/derivatives for points ``[lo, hi)`` of N.

    curve_d (D, n, Nu, 3): boundary curves and their u-derivatives at the u samples;
    side_d (D, 2, Nv, 3): S_0, S_1 and their v-derivatives at the v samples;
    fu (D, 2, Nu), fw (D, 2, Nv): Hermite blends (and derivatives) in u and in v;
    patch (Nv,): patch index of each v sample; corners (2, n, 3): curve starts / ends;
    iu, iv (N,): which u / v sample each output point uses; out (n_out, N, 3).
    """
    for p in range(lo, hi):
        a, b = iu[p], iv[p]
        k = patch[b]
        for o in range(n_out):
            du, dv = _ORDERS[o, 0], _ORDERS[o, 1]
            g0, g1 = fw[dv, 0, b], fw[dv, 1, b]
            h0, h1 = fu[du, 0, a], fu[du, 1, a]
            for c in range(3):
                val = curve_d[du, k, a, c] * g0 + curve_d[du, k + 1, a, c] * g1
                val += side_d[dv, 0, b, c] * h0 + side_d[dv, 1, b, c] * h1
                val -= h0 * (g0 * corners[0, k, c] + g1 * corners[0, k + 1, c])
                val -= h1 * (g0 * corners[1, k, c] + g1 * corners[1, k + 1, c])
                out[o, p, c] = val


def coons_combine_grid(curve_d, side_d, fu, fw, patch, corners, n_out, out):
    """``coons_combine`` on the full grid of the u and v samples (point ``a·Nv + b``)."""
    nu, nv = fu.shape[2], fw.shape[2]
    split(_combine_grid, nu, curve_d, side_d, fu, fw, patch, corners, n_out, out,
          grain=max(1, _PARALLEL_MIN // 2 // max(nv, 1)))  # fmt: skip


@nb.njit(cache=True, nogil=True)
def _combine_grid(curve_d, side_d, fu, fw, patch, corners, n_out, out, lo, hi):
    nv = fw.shape[2]
    for a in range(lo, hi):
        for b in range(nv):
            p = a * nv + b
            k = patch[b]
            for o in range(n_out):
                du, dv = _ORDERS[o, 0], _ORDERS[o, 1]
                g0, g1 = fw[dv, 0, b], fw[dv, 1, b]
                h0, h1 = fu[du, 0, a], fu[du, 1, a]
                for c in range(3):
                    val = curve_d[du, k, a, c] * g0 + curve_d[du, k + 1, a, c] * g1
                    val += side_d[dv, 0, b, c] * h0 + side_d[dv, 1, b, c] * h1
                    val -= h0 * (g0 * corners[0, k, c] + g1 * corners[0, k + 1, c])
                    val -= h1 * (g0 * corners[1, k, c] + g1 * corners[1, k + 1, c])
                    out[o, p, c] = val


@nb.njit(cache=True, nogil=True)
def cubic_splines(knots, coef, starts, scales, t, n_der, out):
    """Values and derivatives of several piecewise cubics (scipy ``CubicSpline`` layout).

    Spline ``s`` has the breakpoints ``knots[starts[s]:starts[s + 1]]`` and, on its
    interval ``i``, the coefficients ``coef[:, starts[s] - s + i, :]`` of
    ``(x - x_i)³, (x - x_i)², (x - x_i), 1`` (``CubicSpline.c``, 3 components). It is
    evaluated at ``x = t·scales[s]`` (beyond the ends: the end polynomials) and its
    derivative ``d`` (``d <= n_der <= 2``) is taken w.r.t. ``t``:
    ``out[d, s, p, :] = scales[s]^d · S_s^(d)(t[p]·scales[s])``.
    """
    for s in range(starts.shape[0] - 1):
        lo, hi = starts[s], starts[s + 1]
        sc = scales[s]
        for p in range(t.shape[0]):
            x = t[p] * sc
            # the interval i with knots[lo + i] <= x (binary search, clamped to the ends)
            a, b = lo, hi - 2
            if x >= knots[b]:
                a = b
            else:
                while b - a > 1:
                    m = (a + b) // 2
                    if knots[m] <= x:
                        a = m
                    else:
                        b = m
            d = x - knots[a]
            col = a - s
            for c in range(3):
                c0, c1, c2, c3 = coef[0, col, c], coef[1, col, c], coef[2, col, c], coef[3, col, c]
                out[0, s, p, c] = ((c0 * d + c1) * d + c2) * d + c3
                if n_der >= 1:
                    out[1, s, p, c] = ((3.0 * c0 * d + 2.0 * c1) * d + c2) * sc
                if n_der >= 2:
                    out[2, s, p, c] = (6.0 * c0 * d + 2.0 * c1) * sc * sc


@nb.njit(cache=True, nogil=True)
def hermite_blends(t, patch, knots, order, out):
    """Hermite blends ``f0 = 1 - 3w² + 2w³``, ``f1 = 1 - f0`` and their derivatives.

    ``w`` is ``t`` itself (``patch`` empty) or the local parameter of ``t`` in its patch
    ``[knots[k], knots[k+1]]`` (``patch[p] = k``), derivatives then w.r.t. the global
    parameter. ``out`` (order + 1, 2, N).
    """
    for p in range(t.shape[0]):
        if patch.shape[0] == 0:
            w, width = t[p], 1.0
        else:
            k = patch[p]
            width = knots[k + 1] - knots[k]
            w = (t[p] - knots[k]) / width
        w2 = w * w
        f0 = 1.0 - 3.0 * w2 + 2.0 * w2 * w
        out[0, 0, p] = f0
        out[0, 1, p] = 1.0 - f0
        if order >= 1:
            d1 = (-6.0 * w + 6.0 * w2) / width
            out[1, 0, p] = d1
            out[1, 1, p] = -d1
        if order >= 2:
            d2 = (-6.0 + 12.0 * w) / (width * width)
            out[2, 0, p] = d2
            out[2, 1, p] = -d2


def curvedness(pu, pv, puu, puv, pvv, out):
    """Curvedness ``sqrt(4H² - 2K)`` from first and second derivatives, all ``(N, 3)``.

    Same formulas as ``curvature_from_derivatives``; NaN where ``P_u × P_v`` vanishes.
    The derivatives are passed read-only (one specialization for cached, frozen ones too).
    """
    _curvedness(*readonly(pu, pv, puu, puv, pvv), out)


@nb.njit(cache=True, nogil=True)
def _curvedness(pu, pv, puu, puv, pvv, out):
    for p in range(pu.shape[0]):
        ax, ay, az = pu[p, 0], pu[p, 1], pu[p, 2]
        bx, by, bz = pv[p, 0], pv[p, 1], pv[p, 2]
        nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        size = math.sqrt(nx * nx + ny * ny + nz * nz)
        e = ax * ax + ay * ay + az * az
        f = ax * bx + ay * by + az * bz
        g = bx * bx + by * by + bz * bz
        det1 = e * g - f * f
        if size == 0.0 or det1 == 0.0:
            out[p] = np.nan
            continue
        nx, ny, nz = nx / size, ny / size, nz / size
        ll = puu[p, 0] * nx + puu[p, 1] * ny + puu[p, 2] * nz
        mm = puv[p, 0] * nx + puv[p, 1] * ny + puv[p, 2] * nz
        nn = pvv[p, 0] * nx + pvv[p, 1] * ny + pvv[p, 2] * nz
        k = (ll * nn - mm * mm) / det1
        h = (e * nn + g * ll - 2.0 * f * mm) / (2.0 * det1)
        out[p] = math.sqrt(max(4.0 * h * h - 2.0 * k, 0.0))


@nb.njit(cache=True, nogil=True)
def unit_normals(pu, pv, degenerate, normals, size, bad):
    """``P_u × P_v`` normalized into ``normals`` (N, 3), its length into ``size`` (N,).

    ``bad[p]`` marks a degenerate parameterization, ``|P_u × P_v| <= degenerate ·
    (|P_u|² + |P_v|²)``; its normal is left as the unnormalized cross product.
    """
    for p in range(pu.shape[0]):
        ax, ay, az = pu[p, 0], pu[p, 1], pu[p, 2]
        bx, by, bz = pv[p, 0], pv[p, 1], pv[p, 2]
        nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        s = math.sqrt(nx * nx + ny * ny + nz * nz)
        size[p] = s
        bad[p] = s <= degenerate * (ax * ax + ay * ay + az * az + bx * bx + by * by + bz * bz)
        inv = 1.0 if bad[p] else 1.0 / s
        normals[p, 0] = nx * inv
        normals[p, 1] = ny * inv
        normals[p, 2] = nz * inv


@nb.njit(cache=True, nogil=True)
def inside_polygon(points, polygon, out):
    """Even-odd rule: ``out[k]`` = point ``k`` (N, 2) lies inside the closed ``polygon`` (m, 2)."""
    m = polygon.shape[0]
    for k in range(points.shape[0]):
        x, y = points[k, 0], points[k, 1]
        inside = False
        for e in range(m):
            ax, ay = polygon[e, 0], polygon[e, 1]
            bx, by = polygon[(e + 1) % m, 0], polygon[(e + 1) % m, 1]
            if (ay > y) != (by > y):
                xint = ax + (y - ay) * (bx - ax) / (by - ay)
                if x < xint:
                    inside = not inside
        out[k] = inside
