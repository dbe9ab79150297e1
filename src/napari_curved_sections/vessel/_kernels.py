"""Numba kernels of the vessel package (private; the wrappers validate and cast)."""

from __future__ import annotations

from numba import njit


@njit(cache=True, nogil=True)
def cpr_grid(x, n, t, kn, kb, s, lateral, half_depth, coords, uv, folded):
    """Fill the straightened CPR's per-pixel maps in one pass.

    ``coords[r, c] = x[r] + lateral[c] n[r]``, ``uv[r, c] = (s[r], lateral[c])`` and
    ``folded[r, c]`` where ``1 − lateral[c] kn[r] − half_depth |kb[r]| <= 0`` (the band
    wider than the radius of curvature) or where the pixel steps backwards along the curve
    from the row before (``(coords[r, c] − coords[r − 1, c]) · (t[r] + t[r − 1]) < 0``: a
    hairpin or a zigzag corner sharper than the rows resolve, which the local curvature
    test misses).
    """
    h, w = coords.shape[0], coords.shape[1]
    for r in range(h):
        room = 1.0 - half_depth * abs(kb[r])
        for c in range(w):
            lc = lateral[c]
            back = 0.0
            for k in range(3):
                v = x[r, k] + lc * n[r, k]
                coords[r, c, k] = v
                if r > 0:
                    back += (v - coords[r - 1, c, k]) * (t[r, k] + t[r - 1, k])
            uv[r, c, 0] = s[r]
            uv[r, c, 1] = lc
            folded[r, c] = room - lc * kn[r] <= 0.0 or back < 0.0


@njit(cache=True, nogil=True)
def section_grid(points, normal, binormal, offsets, coords):
    """``coords[k, i, j] = points[k] + offsets[i] normal[k] + offsets[j] binormal[k]``."""
    m = offsets.shape[0]
    for k in range(points.shape[0]):
        for i in range(m):
            a = offsets[i]
            for j in range(m):
                b = offsets[j]
                for d in range(3):
                    coords[k, i, j, d] = points[k, d] + a * normal[k, d] + b * binormal[k, d]
