"""Numba kernel of the rotation-minimizing frames (private; :mod:`.frames` validates)."""

from __future__ import annotations

import math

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
