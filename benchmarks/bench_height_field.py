"""Height field from a chunked labels volume vs a numpy per-column argmax on the same data.

The volume is a dask array generated chunk by chunk (64 × 256 × 256 uint8): a label below a
wavy sheet in the upper third. Default 256 × 1024 × 1024 (256 MiB; ``--quick``:
128 × 512 × 512). The issue's 512 × 2048 × 2048 (2 GiB, :data:`FULL_SHAPE`) did not finish
within 20 minutes on the 2 shared cores here (the peer alone materializes 2 GiB and a 2 GiB
mask per repeat); set ``NCS_BENCH_FULL=1`` to run it once each.

Ours reads each tile's chunks from the top and stops past the boundary; the peer
materializes the volume and takes ``argmax(volume == label, axis=0)`` (whole voxels, no
smoothing). A second row runs both on the same volume already in memory (numpy).

A third row times ``height_field_from_image(method="mincost")``'s minimum closed set (the
push-relabel kernel on the implicit graph, ``geometry._mincost_kernels``) against the
explicit closure graph solved by ``scipy.sparse.csgraph.maximum_flow`` (Dinic) — what the
function did before — on the same integer weights of a noisy sheet, 32 × 200 × 200
(``--quick``: 32 × 100 × 100); both minima must agree.
"""

from __future__ import annotations

import os
import time

import numpy as np

from benchmarks._harness import Row, median_time
from napari_curved_sections.geometry import height_field_from_labels
from napari_curved_sections.geometry._mincost_kernels import min_closed_set

LABEL = 2
FULL_SHAPE = (512, 2048, 2048)


def _sheet(shape):
    nz, ny, nx = shape

    def h(y, x):
        return nz * (0.25 + 0.06 * np.sin(y / (ny / 9.0)) * np.cos(x / (nx / 7.0)))

    return h


def lazy_labels(shape, chunks=(64, 256, 256)):
    import dask.array as da

    h = _sheet(shape)

    def block(block_info=None):
        loc = block_info[None]["array-location"]
        z = np.arange(*loc[0])[:, None, None]
        y = np.arange(*loc[1])[None, :, None]
        x = np.arange(*loc[2])[None, None, :]
        return np.where(z >= h(y, x), LABEL, 0).astype(np.uint8)

    return da.map_blocks(
        block,
        dtype=np.uint8,
        chunks=tuple(
            tuple(min(c, n - i) for i in range(0, n, c))
            for n, c in zip(shape, chunks, strict=True)
        ),
    ), h


def peer_argmax(volume) -> np.ndarray:
    arr = np.asarray(volume)
    inside = arr == LABEL
    k = np.argmax(inside, axis=0).astype(np.float64) - 0.5
    k[~inside.any(axis=0)] = np.nan
    return k


def mincost_weights(shape, seed=0):
    """Node weights of the minimum-cost surface of a noisy sheet (as ``_mincost`` makes)."""
    from scipy import ndimage

    n, n1, n2 = shape
    z = np.arange(n)[:, None, None]
    i, j = np.mgrid[0:n1, 0:n2]
    h = n * 0.5 + n * 0.15 * np.sin(i / 9.0) * np.cos(j / 11.0)
    rng = np.random.default_rng(seed)
    img = np.exp(-0.5 * ((z - h[None]) / 1.5) ** 2) + 0.3 * rng.normal(size=shape)
    s = ndimage.gaussian_filter1d(img.astype(np.float32), 1.0, axis=0, mode="nearest")
    m = s.size
    q = int(max(1, min(1000, (2**30) // (4 * m + 4))))
    c = np.rint(q * (s.max() - s) / np.ptp(s)).astype(np.int64)
    w = np.empty_like(c)
    w[0] = c[0] - (q + 1)
    w[1:] = c[1:] - c[:-1]
    return w


def scipy_closure_weight(w, delta) -> int:
    """The minimum closed set's weight by scipy's max-flow on the explicit graph."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_flow

    n = w.shape[0]
    m = w.size
    ids = np.arange(m).reshape(w.shape)
    rows, cols = [ids[1:].ravel()], [ids[:-1].ravel()]
    zz = np.maximum(np.arange(n) - delta, 0)
    for a, b in ((ids[:, :-1, :], ids[:, 1:, :]), (ids[:, :, :-1], ids[:, :, 1:])):
        rows += [a.ravel(), b.ravel()]
        cols += [b[zz].ravel(), a[zz].ravel()]
    n_inf = sum(len(r) for r in rows)
    flat = w.ravel()
    neg = flat < 0
    rows += [np.full(int(neg.sum()), m), np.flatnonzero(~neg)]
    cols += [np.flatnonzero(neg), np.full(int((~neg).sum()), m + 1)]
    big = int(np.abs(flat).sum() + 1)
    caps = np.concatenate([np.full(n_inf, big), -flat[neg], flat[~neg]]).astype(np.int32)
    r, c = np.concatenate(rows), np.concatenate(cols)
    keep = r != c
    g = csr_matrix((caps[keep], (r[keep], c[keep])), shape=(m + 2, m + 2))
    g.sum_duplicates()
    return int(flat[neg].sum()) + int(maximum_flow(g, m, m + 1, method="dinic").flow_value)


def kernel_closure_weight(w, delta) -> int:
    top = np.empty(w.shape[1:], dtype=np.int64)
    min_closed_set(w, np.full(4, delta, dtype=np.int64), top)
    z = np.arange(w.shape[0])[:, None, None]
    return int(np.where(z <= top[None], w, 0).sum())


def _mincost_row(quick: bool) -> Row:
    shape = (32, 100, 100) if quick else (32, 200, 200)
    w = mincost_weights(shape)
    kernel_closure_weight(w[:, :8, :8].copy(), 2)  # compiled (or loaded) outside the timing
    repeat = 3
    t_ours = median_time(lambda: kernel_closure_weight(w, 2), repeat, warmup=0)
    t_peer = median_time(lambda: scipy_closure_weight(w, 2), repeat, warmup=0)
    same = kernel_closure_weight(w, 2) == scipy_closure_weight(w, 2)
    return Row(
        f"mincost closure {shape[0]}x{shape[1]}x{shape[2]} (push-relabel)",
        t_ours,
        "scipy maximum_flow (dinic)",
        t_peer,
        f"same minimum: {same}",
    )


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def run(quick: bool = False) -> list[Row]:
    full = os.environ.get("NCS_BENCH_FULL") == "1"
    shape = (128, 512, 512) if quick else FULL_SHAPE if full else (256, 1024, 1024)
    repeat = 1 if full else 3
    lazy, h = lazy_labels(shape)
    rows = []
    n_chunks = int(np.prod(lazy.numblocks))
    t_ours, surf = _timed(lambda: height_field_from_labels(lazy, LABEL))
    t_peer, ref = _timed(lambda: peer_argmax(lazy))
    if repeat > 1:
        t_ours = median_time(lambda: height_field_from_labels(lazy, LABEL), repeat, warmup=0)
        t_peer = median_time(lambda: peer_argmax(lazy), repeat=repeat, warmup=0)
    ny, nx = shape[1:]
    yy, xx = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    truth = h(yy, xx)
    err_ours = float(np.abs(surf.smoothed - truth).max())
    err_peer = float(np.nanmax(np.abs(ref - truth)))
    del ref
    rows.append(
        Row(
            f"labels {shape[0]}x{shape[1]}x{shape[2]} dask (generated per chunk)",
            t_ours,
            "np.argmax(np.asarray(vol) == label, 0)",
            t_peer,
            f"read {surf.info['chunks']}/{n_chunks} chunks; max |err| ours {err_ours:.2f} "
            f"vs peer {err_peer:.2f} voxels",
        )
    )
    if not full:
        arr = np.asarray(lazy)
        t_ours = median_time(lambda: height_field_from_labels(arr, LABEL), repeat, warmup=0)
        t_peer = median_time(lambda: peer_argmax(arr), repeat=repeat, warmup=0)
        rows.append(
            Row(
                f"labels {shape[0]}x{shape[1]}x{shape[2]} numpy (in memory)",
                t_ours,
                "np.argmax(vol == label, 0)",
                t_peer,
                "ours: sub-voxel boundary, smoothing and spline included",
            )
        )
    rows.append(_mincost_row(quick))
    return rows
