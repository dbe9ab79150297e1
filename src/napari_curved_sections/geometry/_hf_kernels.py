"""Numba kernel of the height field from labels (methods §10.1): smoothed 0.5 crossings."""

from __future__ import annotations

import numba as nb
import numpy as np

STATUS_NONE = 0  # no crossing in the data given (not seen, or not yet / never reached)
STATUS_FOUND = 1
STATUS_EDGE = 2  # labelled from the volume's edge on: no crossing on this side


@nb.njit(cache=True, nogil=True)
def _smoothed(ind, z, i, j, w, radius):  # pragma: no cover - compiled
    n = ind.shape[0]
    s = 0.0
    for t in range(-radius, radius + 1):
        k = min(max(z + t, 0), n - 1)  # the edges repeat (mode "nearest")
        s += w[t + radius] * ind[k, i, j]
    return s


@nb.njit(cache=True, nogil=True)
def crossings(ind, first, weights, complete, out, status):  # pragma: no cover - compiled
    """First 0.5 crossing of the smoothed indicator ``ind`` (n, t1, t2) per column.

    ``first`` (t1, t2): the column's first labelled voxel (-1: none). The smoothed value
    ``S(z) = Σ w_t ind[z + t]`` is scanned from ``first - radius`` (where it first can be
    non-zero) up to the last ``z`` whose support is read (all of it when ``complete``);
    ``out`` gets ``z - 1 + (0.5 - S(z-1)) / (S(z) - S(z-1))`` at the first ``S(z) >= 0.5``.
    """
    n, t1, t2 = ind.shape
    radius = (weights.shape[0] - 1) // 2
    last = n - 1 if complete else n - 1 - radius
    for i in range(t1):
        for j in range(t2):
            out[i, j] = np.nan
            status[i, j] = STATUS_NONE
            f = first[i, j]
            if f < 0:
                continue
            z = max(f - radius, 0)
            prev = _smoothed(ind, z - 1, i, j, weights, radius) if z > 0 else 0.0
            while z <= last:
                s = _smoothed(ind, z, i, j, weights, radius)
                if s >= 0.5:
                    if z == 0:
                        status[i, j] = STATUS_EDGE
                    else:
                        out[i, j] = z - 1 + (0.5 - prev) / (s - prev)
                        status[i, j] = STATUS_FOUND
                    break
                prev = s
                z += 1
