"""The order of marker curves across a Coons sheet (the widget's default curve list).

A Coons surface needs its boundary curves in order *across* the sheet. Curves of one
sheet are roughly alike (similar length and chord direction) and each lies nearest to its
neighbours; other curves in the scene (a vessel centreline, a jaw line) are far from the
sheet compared with the curves' length. :func:`coons_order` chains the alike curves
nearest-first and returns the chain in order across.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .curves import MarkerCurve

__all__ = ["coons_order"]

# samples per curve for the curve-to-curve distance
_SAMPLES = 48


def _samples(curve: MarkerCurve) -> np.ndarray:
    return np.asarray(curve(np.linspace(0.0, 1.0, _SAMPLES)), float)


def coons_order(
    curves, *, max_gap: float = 0.6, min_alike: float = 0.6, max_step: float = 2.5
) -> np.ndarray:
    """Indices of the curves of one Coons sheet, in order across it.

    The two nearest alike curves start the chain; it grows at either end by the nearest
    unused alike curve while that one is within ``max_gap`` of the curves' mean length and
    at most ``max_step`` times the widest gap already in the chain (a far curve is not part
    of the sheet).
    Distance between two curves: the mean over samples of one of the distance to the
    other, symmetrized. Alike: chords within ``acos(min_alike)`` of parallel and lengths
    within a factor ``1 / min_alike``.

    Parameters
    ----------
    curves : sequence of MarkerCurve or array_like (n_i, 3)
    max_gap : float
        Largest neighbour distance, as a fraction of the mean curve length.
    min_alike : float
        In (0, 1]: the smallest |cos| between chords and the smallest length ratio.
    max_step : float
        Largest ratio of a new gap to the widest gap in the chain (>= 1).

    Returns
    -------
    ndarray of int
        Indices into ``curves`` (at least 2 when 2 curves are alike and near; empty
        otherwise), first the end curve that comes first in ``curves``.

    Raises
    ------
    ValueError
        ``max_gap`` not positive, ``min_alike`` outside (0, 1] or ``max_step`` < 1.
    """
    if not max_gap > 0:
        raise ValueError(f"max_gap must be > 0, got {max_gap!r}")
    if not 0 < min_alike <= 1:
        raise ValueError(f"min_alike must be in (0, 1], got {min_alike!r}")
    if not max_step >= 1:
        raise ValueError(f"max_step must be >= 1, got {max_step!r}")
    items = [c if isinstance(c, MarkerCurve) else MarkerCurve(c) for c in curves]
    n = len(items)
    if n < 2:
        return np.zeros(0, dtype=int)
    pts = [_samples(c) for c in items]
    length = np.array([np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in pts])
    chord = np.array([p[-1] - p[0] for p in pts])
    chord /= np.maximum(np.linalg.norm(chord, axis=1), 1e-300)[:, None]
    trees = [cKDTree(p) for p in pts]
    dist = np.full((n, n), np.inf)
    for i in range(n):
        for j in range(i + 1, n):
            d = 0.5 * (trees[j].query(pts[i])[0].mean() + trees[i].query(pts[j])[0].mean())
            alike = abs(chord[i] @ chord[j]) >= min_alike and (
                min(length[i], length[j]) >= min_alike * max(length[i], length[j])
            )
            near = d <= max_gap * 0.5 * (length[i] + length[j])
            if alike and near:
                dist[i, j] = dist[j, i] = d
    if not np.isfinite(dist).any():
        return np.zeros(0, dtype=int)
    i, j = np.unravel_index(np.argmin(dist), dist.shape)
    chain = [int(i), int(j)]
    widest = dist[i, j]
    used = set(chain)
    while len(chain) < n:
        best = None
        for end in (0, -1):
            row = dist[chain[end]].copy()
            row[list(used)] = np.inf
            k = int(np.argmin(row))
            # a curve nearer to an inner chain member than to the end would fold the sheet
            ok = np.isfinite(row[k]) and row[k] <= max_step * widest
            if ok and (best is None or row[k] < best[0]):
                if all(dist[k, m] >= row[k] for m in chain if m != chain[end]):
                    best = (row[k], end, k)
        if best is None:
            break
        gap, end, k = best
        chain.insert(0, k) if end == 0 else chain.append(k)
        used.add(k)
        widest = max(widest, gap)
    if chain[-1] < chain[0]:
        chain.reverse()
    return np.asarray(chain, dtype=int)
