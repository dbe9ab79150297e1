"""The minimum-cost surface kernel (methods §10.1) against scipy's max-flow.

The reference builds the whole closure graph explicitly (every arc of Li et al. 2006,
including the lateral arcs of ``0 < z < Δ`` to the bottom the kernel leaves implied) and
solves it with ``scipy.sparse.csgraph.maximum_flow``: the weight of a minimum closed set
is the sum of the negative weights plus the maximum flow.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_flow

from napari_curved_sections.geometry._mincost_kernels import min_closed_set


def _reference_min_weight(w: np.ndarray, delta) -> int:
    n, n1, n2 = w.shape
    m = w.size
    ids = np.arange(m).reshape(w.shape)
    big = int(np.abs(w).sum() + 1)
    rows, cols = [ids[1:].ravel()], [ids[:-1].ravel()]
    for d, (di, dj) in enumerate(((1, 0), (-1, 0), (0, 1), (0, -1))):
        zz = np.maximum(np.arange(n) - delta[d], 0)
        for i in range(n1):
            for j in range(n2):
                ii, jj = i + di, j + dj
                if 0 <= ii < n1 and 0 <= jj < n2:
                    rows.append(ids[:, i, j])
                    cols.append(ids[zz, ii, jj])
    n_inf = sum(len(r) for r in rows)
    flat = w.ravel()
    neg = flat < 0
    rows += [np.full(int(neg.sum()), m), np.flatnonzero(~neg)]
    cols += [np.flatnonzero(neg), np.full(int((~neg).sum()), m + 1)]
    caps = np.concatenate([np.full(n_inf, big), -flat[neg], flat[~neg]]).astype(np.int32)
    r, c = np.concatenate(rows), np.concatenate(cols)
    keep = r != c
    g = csr_matrix((caps[keep], (r[keep], c[keep])), shape=(m + 2, m + 2))
    g.sum_duplicates()
    return int(flat[neg].sum()) + int(maximum_flow(g, m, m + 1).flow_value)


def _check(w, delta):
    n, n1, n2 = w.shape
    top = np.empty((n1, n2), dtype=np.int64)
    min_closed_set(np.ascontiguousarray(w), np.asarray(delta, dtype=np.int64), top)
    assert (top >= 0).all()
    # closed: a column's nodes up to its top; a neighbour at least top - Δ (or the bottom)
    assert (top[1:] >= np.maximum(top[:-1] - delta[0], 0)).all()
    assert (top[:-1] >= np.maximum(top[1:] - delta[1], 0)).all()
    assert (top[:, 1:] >= np.maximum(top[:, :-1] - delta[2], 0)).all()
    assert (top[:, :-1] >= np.maximum(top[:, 1:] - delta[3], 0)).all()
    z = np.arange(n)[:, None, None]
    weight = int(np.where(z <= top[None], w, 0).sum())
    assert weight == _reference_min_weight(w, delta)
    return top


@settings(max_examples=60, deadline=None)
@given(
    shape=st.tuples(st.integers(1, 9), st.integers(1, 6), st.integers(1, 6)),
    delta=st.tuples(*[st.integers(1, 3)] * 2),
    seed=st.integers(0, 2**31 - 1),
)
def test_random_weights_reach_the_max_flow_minimum(shape, delta, seed):
    rng = np.random.default_rng(seed)
    w = rng.integers(-20, 21, size=shape).astype(np.int64)
    w[0] = -rng.integers(1, 30, size=shape[1:])  # every bottom node negative
    _check(w, (delta[0], delta[0], delta[1], delta[1]))


def test_a_noisy_sheet_of_costs():
    rng = np.random.default_rng(3)
    n, n1, n2 = 30, 24, 20
    z = np.arange(n)[:, None, None]
    i, j = np.mgrid[0:n1, 0:n2]
    h = 15 + 5 * np.sin(i / 5.0) * np.cos(j / 4.0)
    s = np.exp(-0.5 * ((z - h[None]) / 1.5) ** 2) + 0.3 * rng.normal(size=(n, n1, n2))
    c = np.rint(200 * (s.max() - s) / np.ptp(s)).astype(np.int64)
    w = np.empty_like(c)
    w[0] = c[0] - 201
    w[1:] = c[1:] - c[:-1]
    top = _check(w, (2, 2, 1, 1))
    assert np.median(np.abs(top - h)) < 1.0  # and it follows the sheet
