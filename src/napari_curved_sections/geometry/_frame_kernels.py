"""Numba kernels of the rotation-minimizing frames (private; :mod:`.frames` validates)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def double_reflection(x, t, r0, out):
    """Propagate the normal ``r0`` along samples ``x`` (n, 3) with unit tangents ``t`` (n, 3).

    Wang, Jüttler, Zheng, Liu (2008), "Computation of rotation minimizing frames",
    algorithm of methods §8.2; ``out`` (n, 3) receives the unit normals. Each normal is
    re-orthonormalized against its tangent, which only removes rounding drift.
    """
    n = x.shape[0]
    for k in range(3):
        out[0, k] = r0[k]
    for i in range(n - 1):
        v1 = x[i + 1] - x[i]
        c1 = v1[0] * v1[0] + v1[1] * v1[1] + v1[2] * v1[2]
        r = out[i].copy()
        if c1 > 0.0:
            f = 2.0 / c1 * (v1[0] * r[0] + v1[1] * r[1] + v1[2] * r[2])
            rl = r - f * v1
            g = 2.0 / c1 * (v1[0] * t[i, 0] + v1[1] * t[i, 1] + v1[2] * t[i, 2])
            tl = t[i] - g * v1
            v2 = t[i + 1] - tl
            c2 = v2[0] * v2[0] + v2[1] * v2[1] + v2[2] * v2[2]
            if c2 > 1e-30:
                h = 2.0 / c2 * (v2[0] * rl[0] + v2[1] * rl[1] + v2[2] * rl[2])
                r = rl - h * v2
            else:
                r = rl
        d = r[0] * t[i + 1, 0] + r[1] * t[i + 1, 1] + r[2] * t[i + 1, 2]
        r = r - d * t[i + 1]
        nr = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        for k in range(3):
            out[i + 1, k] = r[k] / nr


@njit(cache=True, nogil=True)
def _spline(knots, coef, u, nu, out):
    """``out`` (3,) = the ``nu``-th derivative (0–2) of the piecewise cubic at ``u``.

    Callers pass ``nu`` as ``np.int64(k)``: a literal would compile once per value.

    ``coef`` (4, m, 3) and ``knots`` (m + 1,) as ``scipy.interpolate.CubicSpline.c`` and
    ``.x``; the piece is scipy's (the one starting at or before ``u``, clipped).
    """
    m = coef.shape[1]
    lo, hi = 0, m  # largest i with knots[i] <= u, in [0, m - 1]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if knots[mid] <= u:
            lo = mid
        else:
            hi = mid
    d = u - knots[lo]
    for k in range(3):
        c0, c1, c2, c3 = coef[0, lo, k], coef[1, lo, k], coef[2, lo, k], coef[3, lo, k]
        if nu == 0:
            out[k] = ((c0 * d + c1) * d + c2) * d + c3
        elif nu == 1:
            out[k] = (3.0 * c0 * d + 2.0 * c1) * d + c2
        else:
            out[k] = 6.0 * c0 * d + 2.0 * c1


@njit(cache=True, nogil=True)
def _speed(knots, coef, u, tmp):
    _spline(knots, coef, u, np.int64(1), tmp)
    return math.sqrt(tmp[0] * tmp[0] + tmp[1] * tmp[1] + tmp[2] * tmp[2])


@njit(cache=True, nogil=True)
def frames_at(knots, coef, a, b, cum, ratio, gl_x, gl_w, gs, gx, gt, gr, tiny, s, out, u_out):
    """Points, frames and curvature vectors at arc lengths ``s`` (n,), in one pass.

    Arc length → chord parameter ``u`` as :meth:`ArcLength.u_at` (the table's
    sub-intervals ``[a, b]`` with cumulative lengths ``cum``, ``ratio = cum[-1] /
    length``; Newton on ``s0 + ∫ |α'| − s`` with Gauss-Legendre nodes ``gl_x, gl_w``);
    then the unit tangent (at a cusp, ``|α'| <= tiny``: the direction of ``α''``), the
    rotation-minimizing normal carried from the propagation grid node below (``gs``
    arc lengths, ``gx`` points, ``gt`` tangents, ``gr`` normals) by one double
    reflection (methods §8.2), and ``dT/ds``. ``out`` (5, n, 3) receives point,
    T, N, B = T × N and dT/ds; ``u_out`` (n,) the parameters.
    """
    n_tab = a.shape[0]
    n_grid = gs.shape[0]
    done = 1e-15 * max(b[n_tab - 1], 1.0)
    d1 = np.empty(3)
    d2 = np.empty(3)
    x = np.empty(3)
    for i in range(s.shape[0]):
        target = s[i] * ratio
        lo, hi = 0, n_tab + 1  # largest j with cum[j] <= target, clipped to the table
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if cum[mid] <= target:
                lo = mid
            else:
                hi = mid
        j = min(lo, n_tab - 1)
        aj, bj, s0 = a[j], b[j], cum[j]
        span = cum[j + 1] - s0
        frac = (target - s0) / span if span > 0.0 else 0.0
        u = aj + min(max(frac, 0.0), 1.0) * (bj - aj)
        for _ in range(8):
            half, centre = 0.5 * (u - aj), 0.5 * (u + aj)
            acc = 0.0
            for q in range(gl_x.shape[0]):
                acc += gl_w[q] * _speed(knots, coef, centre + half * gl_x[q], d1)
            f = s0 + half * acc - target
            sp = _speed(knots, coef, u, d1)
            step = f / sp if sp > 0.0 else 0.0
            u = min(max(u - step, aj), bj)
            if abs(step) <= done:
                break
        u_out[i] = u
        _spline(knots, coef, u, np.int64(0), x)
        _spline(knots, coef, u, np.int64(1), d1)
        _spline(knots, coef, u, np.int64(2), d2)
        sp2 = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
        sp = math.sqrt(sp2)
        t = d1.copy()
        if sp <= tiny:
            t = d2.copy()
        nt = math.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
        if nt > 0.0:
            t = t / nt
        # the grid node at or below s, carried by one double reflection
        lo, hi = 0, n_grid
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if gs[mid] <= s[i]:
                lo = mid
            else:
                hi = mid
        k = lo
        v1 = x - gx[k]
        c1 = v1[0] * v1[0] + v1[1] * v1[1] + v1[2] * v1[2]
        r0 = gr[k]
        if c1 > 0.0:
            f1 = 2.0 / c1 * (v1[0] * r0[0] + v1[1] * r0[1] + v1[2] * r0[2])
            rl = r0 - f1 * v1
            g1 = 2.0 / c1 * (v1[0] * gt[k, 0] + v1[1] * gt[k, 1] + v1[2] * gt[k, 2])
            tl = gt[k] - g1 * v1
            v2 = t - tl
            c2 = v2[0] * v2[0] + v2[1] * v2[1] + v2[2] * v2[2]
            r = rl.copy()
            if c2 > 1e-30:
                h2 = 2.0 / c2 * (v2[0] * rl[0] + v2[1] * rl[1] + v2[2] * rl[2])
                r = rl - h2 * v2
        else:
            r = r0.copy()
        dr = r[0] * t[0] + r[1] * t[1] + r[2] * t[2]
        r = r - dr * t
        nr = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        r = r / nr
        for q in range(3):
            out[0, i, q] = x[q]
            out[1, i, q] = t[q]
            out[2, i, q] = r[q]
        out[3, i, 0] = t[1] * r[2] - t[2] * r[1]
        out[3, i, 1] = t[2] * r[0] - t[0] * r[2]
        out[3, i, 2] = t[0] * r[1] - t[1] * r[0]
        if sp2 > 0.0:
            dd = (d2[0] * d1[0] + d2[1] * d1[1] + d2[2] * d1[2]) / sp2
            for q in range(3):
                out[4, i, q] = (d2[q] - dd * d1[q]) / sp2
        else:
            for q in range(3):
                out[4, i, q] = 0.0
