"""``.npy`` arrays, memory-mapped (never pickles), without geometry."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .opened import OpenedVolume, without_geometry

__all__ = ["open_npy"]


def open_npy(path: Path) -> OpenedVolume:
    """Memory-map the ``.npy`` file at ``path`` as one lazy level (1 voxel = 1 unit)."""
    import dask.array as da

    arr = np.load(str(path), mmap_mode="r", allow_pickle=False)
    return without_geometry(da.from_array(arr, chunks="auto"), path, "npy")
