"""Numba kernels of the geometry core."""

from __future__ import annotations

import numba as nb
import numpy as np

# (du, dv) derivative orders in the output order P, Pu, Pv, Puu, Puv, Pvv
_ORDERS = np.array([[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]], dtype=np.int64)


# Below this many points the thread start-up of the parallel kernel costs more than it saves
# (measured: ~8 ms for one point on a loaded 2-core machine, against 0.3 ms serial).
_PARALLEL_MIN = 20_000


def coons_combine(curve_d, side_d, fu, fw, patch, corners, iu, iv, n_out, out):
    """Dispatch to the serial or the parallel kernel by size (see ``_combine``)."""
    kernel = _combine_parallel if iu.shape[0] >= _PARALLEL_MIN else _combine_serial
    kernel(curve_d, side_d, fu, fw, patch, corners, iu, iv, n_out, out)


def _combine(curve_d, side_d, fu, fw, patch, corners, iu, iv, n_out, out):
    """Assemble Coons patch values/derivatives for N points.

    curve_d (D, n, Nu, 3): boundary curves and their u-derivatives at the u samples;
    side_d (2, D, Nv, 3): S_0, S_1 and their v-derivatives at the v samples;
    fu (D, 2, Nu), fw (D, 2, Nv): Hermite blends (and derivatives) in u and in v;
    patch (Nv,): patch index of each v sample; corners (2, n, 3): curve starts / ends;
    iu, iv (N,): which u / v sample each output point uses; out (n_out, N, 3).
    """
    for p in nb.prange(iu.shape[0]):
        a, b = iu[p], iv[p]
        k = patch[b]
        for o in range(n_out):
            du, dv = _ORDERS[o, 0], _ORDERS[o, 1]
            g0, g1 = fw[dv, 0, b], fw[dv, 1, b]
            h0, h1 = fu[du, 0, a], fu[du, 1, a]
            for c in range(3):
                val = curve_d[du, k, a, c] * g0 + curve_d[du, k + 1, a, c] * g1
                val += side_d[0, dv, b, c] * h0 + side_d[1, dv, b, c] * h1
                val -= h0 * (g0 * corners[0, k, c] + g1 * corners[0, k + 1, c])
                val -= h1 * (g0 * corners[1, k, c] + g1 * corners[1, k + 1, c])
                out[o, p, c] = val


_combine_serial = nb.njit(cache=True, nogil=True)(_combine)
_combine_parallel = nb.njit(cache=True, nogil=True, parallel=True)(_combine)
