"""Height field from a chunked labels volume vs a numpy per-column argmax on the same data.

The volume is a dask array generated chunk by chunk (64 × 256 × 256 uint8): a label below a
wavy sheet in the upper third. Default 256 × 1024 × 1024 (256 MiB; ``--quick``:
128 × 512 × 512). The issue's 512 × 2048 × 2048 (2 GiB, :data:`FULL_SHAPE`) did not finish
within 20 minutes on the 2 shared cores here (the peer alone materializes 2 GiB and a 2 GiB
mask per repeat); set ``NCS_BENCH_FULL=1`` to run it once each.

Ours reads each tile's chunks from the top and stops past the boundary; the peer
materializes the volume and takes ``argmax(volume == label, axis=0)`` (whole voxels, no
smoothing). A second row runs both on the same volume already in memory (numpy).
"""

from __future__ import annotations

import os
import time

import numpy as np

from benchmarks._harness import Row, median_time
from napari_curved_sections.geometry import height_field_from_labels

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
    return rows
