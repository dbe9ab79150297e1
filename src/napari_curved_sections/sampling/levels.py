"""Pyramid (multiscale) levels: validation, downsample factors and level choice.

A pyramid is a list of arrays, largest first, as napari multiscale layers take them. The
downsample factor of level ``i`` is ``shape_0 / shape_i`` per spatial axis and, as in
napari, level-``i`` voxel ``j`` sits at level-0 voxel ``j * factor`` (corner aligned): its
world transform is the layer's with ``scale * factor``.
"""

from __future__ import annotations

import numpy as np

from .chunks import Volume, as_volume
from .transforms import WorldToVoxel


def as_levels(volume) -> list[Volume]:
    """One :class:`Volume` per level (a single array is a one-level pyramid)."""
    if isinstance(volume, (list, tuple)):
        if not volume:
            raise ValueError("volume is an empty list; pass an array or a non-empty pyramid")
        levels = [as_volume(v, f"volume[{i}]") for i, v in enumerate(volume)]
    else:
        levels = [as_volume(volume)]
    ch = {lv.channels for lv in levels}
    if len(ch) > 1:
        raise ValueError("pyramid levels have different channel counts; pass one pyramid")
    for i in range(1, len(levels)):
        if any(a < b for a, b in zip(levels[i - 1].shape, levels[i].shape, strict=True)):
            raise ValueError(
                f"pyramid level {i} (shape {levels[i].shape}) is larger than level {i - 1} "
                f"(shape {levels[i - 1].shape}); order levels largest first"
            )
    return levels


def factors(levels: list[Volume]) -> list[np.ndarray]:
    """Downsample factor per level and spatial axis, ``shape_0 / shape_i``."""
    base = np.array(levels[0].shape, float)
    return [base / np.array(lv.shape, float) for lv in levels]


def choose_level(levels, w2v: WorldToVoxel, pixel_size: float, level=None) -> int:
    """The level to sample: ``level`` if given, else the coarsest with voxels <= pixel_size.

    A level's voxel size is its longest world voxel edge; if even level 0 is coarser than
    ``pixel_size``, level 0 is used.
    """
    if level is not None:
        if (
            isinstance(level, bool)
            or not isinstance(level, (int, np.integer))
            or not (0 <= level < len(levels))
        ):
            raise ValueError(
                f"level must be an int in [0, {len(levels) - 1}] or None, got {level!r}"
            )
        return int(level)
    best = 0
    for i, f in enumerate(factors(levels)):
        if w2v.downsampled(f).voxel_edges().max() <= pixel_size * (1 + 1e-9):
            best = i
    return best
