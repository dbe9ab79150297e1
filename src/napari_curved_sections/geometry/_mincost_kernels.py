"""Numba kernel of the minimum-cost surface (methods §10.1): a minimum closed set by max-flow.

The graph is implicit in the node weights ``w`` (n, n1, n2): node ``(z, i, j)``, an infinite
arc down its column ``(z, p) → (z - 1, p)``, an infinite lateral arc to each of the four
neighbouring columns ``q`` — to ``(z - Δ, q)`` when ``z >= Δ``, to ``(0, q)`` from ``z = 0``
(the arcs of ``0 < z < Δ`` to ``(0, q)`` follow from the column's and the bottom's) — a
source arc of capacity ``-w`` on every negative node and a sink arc of capacity ``w`` on
every positive one. Each column first routes its excess down to the sink arcs below it;
the rest of the maximum preflow is found by FIFO push-relabel with global
relabelling (Goldberg & Tarjan 1988; Cherkassky & Goldberg 1997), without building the
graph: arcs are enumerated from the node's index, flows kept per node and arc direction.
The minimum closed set is then every node that cannot reach the sink in the residual
graph (the largest source side of a minimum cut).
"""

from __future__ import annotations

import numba as nb
import numpy as np

# lateral directions: (di, dj) of the neighbouring column; d ^ 1 is the opposite one
_DI = np.array([1, -1, 0, 0], dtype=np.int64)
_DJ = np.array([0, 0, 1, -1], dtype=np.int64)


@nb.njit(cache=True, nogil=True)
def _target(z, i, j, d, n1, n2, delta):  # pragma: no cover - compiled
    """Node index of lateral arc ``d`` out of ``(z, i, j)``, or -1."""
    ii, jj = i + _DI[d], j + _DJ[d]
    if ii < 0 or ii >= n1 or jj < 0 or jj >= n2:
        return -1
    if z == 0:
        zz = 0
    elif z >= delta[d]:
        zz = z - delta[d]
    else:
        return -1
    return (zz * n1 + ii) * n2 + jj


@nb.njit(cache=True, nogil=True)
def _global_relabel(n, n1, n2, delta, sinkcap, fdown, flat, label, queue):  # pragma: no cover
    """Exact distances to the sink in the residual graph (``m``: cannot reach it)."""
    m = n * n1 * n2
    label[:] = m
    head, tail = 0, 0
    for v in range(m):
        if sinkcap[v] > 0:
            label[v] = 1
            queue[tail] = v
            tail += 1
    plane = n1 * n2
    while head < tail:
        v = queue[head]
        head += 1
        lv = label[v] + 1
        z = v // plane
        r = v - z * plane
        i = r // n2
        j = r - i * n2
        # u -> v with residual capacity: (z + 1, p) down (infinite)
        if z + 1 < n:
            u = v + plane
            if label[u] == m:
                label[u] = lv
                queue[tail] = u
                tail += 1
        # (z - 1, p): the reverse of v's own down arc, while it carries flow
        if z >= 1 and fdown[v] > 0:
            u = v - plane
            if label[u] == m:
                label[u] = lv
                queue[tail] = u
                tail += 1
        for d in range(4):
            # the reverse of v's lateral arc d, while it carries flow
            if flat[v, d] > 0:
                u = _target(z, i, j, d, n1, n2, delta)
                if label[u] == m:
                    label[u] = lv
                    queue[tail] = u
                    tail += 1
            # lateral arcs of the column behind (direction d) that land on v (infinite)
            ii, jj = i - _DI[d], j - _DJ[d]
            if ii < 0 or ii >= n1 or jj < 0 or jj >= n2:
                continue
            zs = z + delta[d]
            if zs < n:
                u = (zs * n1 + ii) * n2 + jj
                if label[u] == m:
                    label[u] = lv
                    queue[tail] = u
                    tail += 1
            if z == 0:
                u = ii * n2 + jj
                if label[u] == m:
                    label[u] = lv
                    queue[tail] = u
                    tail += 1


@nb.njit(cache=True, nogil=True, inline="always")
def _move(u, v, a, excess, label, active, inq, head, count, m):  # pragma: no cover
    """Move ``a`` of ``u``'s excess to ``v``; ``v`` joins the FIFO if it became active.
    Returns the FIFO's new length."""
    excess[u] -= a
    excess[v] += a
    if not inq[v] and label[v] < m:
        active[(head + count) % m] = v
        inq[v] = True
        return count + 1
    return count


@nb.njit(cache=True, nogil=True)
def min_closed_set(w, delta, top):  # pragma: no cover - compiled
    """Highest node of each column in the minimum closed set of weights ``w``.

    Parameters
    ----------
    w : ndarray (n, n1, n2) int64
        Node weights (every bottom node ``w[0] < 0``, so each column keeps a node).
    delta : ndarray (4,) int64
        ``Δ`` of the lateral directions ``+i, -i, +j, -j`` (>= 1).
    top : ndarray (n1, n2) int64
        Out: the highest ``z`` of each column in the set (-1: none).
    """
    n, n1, n2 = w.shape
    m = n * n1 * n2
    plane = n1 * n2
    wf = w.ravel()
    excess = np.zeros(m, dtype=np.int64)
    sinkcap = np.zeros(m, dtype=np.int64)
    for v in range(m):
        if wf[v] < 0:
            excess[v] = -wf[v]
        else:
            sinkcap[v] = wf[v]
    fdown = np.zeros(m, dtype=np.int64)
    flat = np.zeros((m, 4), dtype=np.int64)
    # each column first sends its excess down its own arcs to the sink arcs below it (a
    # valid preflow): what is left gathers at the column's bottom node
    for p in range(plane):
        carry = 0
        for z in range(n - 1, -1, -1):
            v = z * plane + p
            carry += excess[v]
            excess[v] = 0
            a = min(carry, sinkcap[v])
            sinkcap[v] -= a
            carry -= a
            if z >= 1:
                fdown[v] = carry
            else:
                excess[v] = carry
    label = np.empty(m, dtype=np.int64)
    queue = np.empty(m, dtype=np.int64)
    _global_relabel(n, n1, n2, delta, sinkcap, fdown, flat, label, queue)
    active = np.empty(m, dtype=np.int64)  # FIFO ring of active nodes
    inq = np.zeros(m, dtype=np.bool_)
    head, count = 0, 0
    for v in range(m):
        if excess[v] > 0 and label[v] < m:
            active[(head + count) % m] = v
            count += 1
            inq[v] = True
    relabels = 0
    while count > 0:
        u = active[head]
        head = (head + 1) % m
        count -= 1
        inq[u] = False
        if label[u] >= m:
            continue
        z = u // plane
        r = u - z * plane
        i = r // n2
        j = r - i * n2
        while excess[u] > 0:
            lu = label[u]
            low = m  # smallest label over the residual arcs (for a relabel)
            # sink
            if sinkcap[u] > 0:
                if lu == 1:
                    a = min(excess[u], sinkcap[u])
                    sinkcap[u] -= a
                    excess[u] -= a
                    continue
                low = 0
            pushed = False
            # down (infinite)
            if z >= 1:
                v = u - plane
                if label[v] == lu - 1:
                    fdown[u] += excess[u]
                    count = _move(u, v, excess[u], excess, label, active, inq, head, count, m)
                    break
                low = min(low, label[v])
            # up: the reverse of the down arc of (z + 1, p)
            if z + 1 < n:
                v = u + plane
                cap = fdown[v]
                if cap > 0:
                    if label[v] == lu - 1:
                        a = min(excess[u], cap)
                        fdown[v] -= a
                        count = _move(u, v, a, excess, label, active, inq, head, count, m)
                        pushed = True
                    else:
                        low = min(low, label[v])
            if pushed:
                continue
            for d in range(4):
                # u's own lateral arc d (infinite)
                v = _target(z, i, j, d, n1, n2, delta)
                if v >= 0:
                    if label[v] == lu - 1:
                        flat[u, d] += excess[u]
                        count = _move(u, v, excess[u], excess, label, active, inq, head, count, m)
                        pushed = True
                        break
                    low = min(low, label[v])
                # reverse of the lateral arcs d landing on u
                ii, jj = i - _DI[d], j - _DJ[d]
                if ii < 0 or ii >= n1 or jj < 0 or jj >= n2:
                    continue
                for k in range(2):
                    if k == 0:
                        zs = z + delta[d]
                        if zs >= n:
                            continue
                    else:
                        if z != 0:
                            continue
                        zs = 0
                    v = (zs * n1 + ii) * n2 + jj
                    cap = flat[v, d]
                    if cap <= 0:
                        continue
                    if label[v] == lu - 1:
                        a = min(excess[u], cap)
                        flat[v, d] -= a
                        count = _move(u, v, a, excess, label, active, inq, head, count, m)
                        pushed = True
                        break
                    low = min(low, label[v])
                if pushed:
                    break
            if pushed:
                continue
            # no admissible arc: relabel
            label[u] = low + 1 if low < m else m
            relabels += 1
            if label[u] >= m:
                break
            if relabels >= max(m // 8, 64):
                relabels = 0
                _global_relabel(n, n1, n2, delta, sinkcap, fdown, flat, label, queue)
                if label[u] >= m:
                    break
    # the minimum closed set: the nodes that cannot reach the sink
    _global_relabel(n, n1, n2, delta, sinkcap, fdown, flat, label, queue)
    for i in range(n1):
        for j in range(n2):
            top[i, j] = -1
            for z in range(n - 1, -1, -1):
                if label[(z * n1 + i) * n2 + j] >= m:
                    top[i, j] = z
                    break
