"""Run one large extraction from a lazily generated 64 GiB volume; print RSS figures (JSON).

Executed in a subprocess by test_sampling_memory.py so the peak RSS is this process's alone.
Usage: python _memory_probe.py BUDGET_BYTES SIZE_PIXELS
"""

from __future__ import annotations

import json
import resource
import sys
import threading
from collections import Counter
from types import SimpleNamespace

import dask
import dask.array as da
import numpy as np

from napari_curved_sections.sampling import extract_texture

N, CHUNK = 4096, 128  # 4096**3 uint8 = 64 GiB, never stored


def _axis(i, k):
    return ((np.arange(i[0], i[1]) * k) % 256).astype(np.uint8)


calls = Counter()
lock = threading.Lock()


def block(block_info=None):
    info = block_info[None]
    with lock:
        calls[tuple(info["chunk-location"])] += 1
    (z0, z1), (y0, y1), (x0, x1) = info["array-location"]
    out = np.empty((z1 - z0, y1 - y0, x1 - x0), np.uint8)
    np.add(_axis((z0, z1), 3)[:, None, None], _axis((y0, y1), 5)[None, :, None], out=out)
    out += _axis((x0, x1), 7)[None, None, :]
    return out


def value(z, y, x):
    """The generating function at integer voxels (uint8 wrap-around), as float64."""
    return ((z * 3) % 256 + (y * 5) % 256 + (x * 7) % 256) % 256


def flat_plane(size, ps):
    """A size × size pixel flat rectangle on a tilted plane through the volume."""
    side = size * ps
    r, c = np.meshgrid([0.0, side], [0.0, side], indexing="ij")
    xy = np.stack([r.ravel(), c.ravel()], 1)
    e_row = np.array([0.12, 1.0, 0.0]) / np.hypot(0.12, 1.0)
    e_col = np.array([0.0, 0.0, 1.0])
    p0 = np.array([1000.3, 700.25, 900.1])
    xyz = p0 + xy[:, :1] * e_row + xy[:, 1:] * e_col
    return SimpleNamespace(xy=xy, xyz=xyz, uv=xy / side, faces=np.array([[0, 2, 3], [0, 3, 1]]))


def maxrss() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def main():
    budget, size = int(sys.argv[1]), int(sys.argv[2])
    vol = da.map_blocks(
        block,
        chunks=((CHUNK,) * (N // CHUNK),) * 3,
        dtype=np.uint8,
        meta=np.empty((0, 0, 0), np.uint8),
    )
    flat = flat_plane(size, 1.0)
    with dask.config.set(scheduler="threads"):
        # warm-up: compile/load kernels and build the graph machinery on a tiny request
        extract_texture(flat_plane(8, 1.0), vol, pixel_size=1.0, memory_budget=budget)
        calls.clear()
        baseline = maxrss()
        img = extract_texture(flat, vol, pixel_size=1.0, memory_budget=budget)
        peak = maxrss()
    out_bytes = sum(a.nbytes for a in (img.data, img.coords, img.uv, img.face, img.mask))
    rng = np.random.default_rng(0)
    rows, cols = np.nonzero(img.mask)
    pick = rng.choice(len(rows), size=500, replace=False)
    v = img.coords[rows[pick], cols[pick]]
    i0 = np.floor(v).astype(int)
    t = v - i0
    ref = np.zeros(len(v))
    for dz in (0, 1):
        for dy in (0, 1):
            for dx in (0, 1):
                w = (t[:, 0] if dz else 1 - t[:, 0]) * (t[:, 1] if dy else 1 - t[:, 1])
                w = w * (t[:, 2] if dx else 1 - t[:, 2])
                ref += w * value(i0[:, 0] + dz, i0[:, 1] + dy, i0[:, 2] + dx)
    err = float(np.max(np.abs(img.data[rows[pick], cols[pick]] - ref)))
    print(
        json.dumps(
            {
                "baseline": baseline,
                "peak": peak,
                "output": out_bytes,
                "budget": budget,
                "shape": list(img.data.shape),
                "masked": int(img.mask.sum()),
                "chunks_read": img.read_stats.chunks,
                "bytes_read": img.read_stats.bytes,
                "batches": img.read_stats.batches,
                "max_reads": max(calls.values()),
                "distinct": len(calls),
                "max_err": err,
                "virtual_bytes": N**3,
            }
        )
    )


if __name__ == "__main__":
    main()
