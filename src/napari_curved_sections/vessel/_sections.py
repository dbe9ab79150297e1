"""Shared plumbing of the vessel samplers: volume levels, slab layers, gathering, checks."""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_positive, check_budget, check_nonnegative, check_order, check_slab
from ..sampling.chunks import ReadStats, gather, output_dtype
from ..sampling.levels import as_levels, choose_level, factors
from ..sampling.texture import _reduce, output_nbytes
from ..sampling.transforms import WorldToVoxel


class Sampler:
    """A validated volume (level chosen for ``pixel_size``) with its transform and options."""

    def __init__(
        self,
        volume,
        *,
        pixel_size,
        scale,
        translate,
        affine,
        order,
        fill_value,
        thickness,
        slab,
        memory_budget,
        level=None,
    ):
        self.pixel_size = as_positive(pixel_size, "pixel_size")
        self.order = check_order(order)
        self.slab = check_slab(slab)
        self.thickness = check_nonnegative(thickness, "thickness")
        self.budget = check_budget(memory_budget)
        self.fill_value = fill_value  # checked against the output dtype by gather
        levels = as_levels(volume)
        w2v0 = WorldToVoxel.from_layer(scale, translate, affine)
        self.level = choose_level(levels, w2v0, self.pixel_size, level)
        self.volume = levels[self.level]
        self.w2v = w2v0.downsampled(factors(levels)[self.level])
        voxel = float(self.w2v.voxel_edges().min())
        t = self.thickness
        self.n_layers = math.ceil(t / voxel - 1e-9) + 1 if t > 0 else 1

    def check_output(self, h: int, w: int, what: str) -> None:
        """Raise if an ``(h, w)`` image does not fit ``memory_budget`` (say what to change)."""
        if self.budget is None:
            return
        need = output_nbytes(
            h,
            w,
            self.volume.n_channels,
            output_dtype(self.volume, self.order).itemsize,
            self.n_layers,
            self.n_layers > 1,
        )
        if need > self.budget:
            raise ValueError(
                f"the {what} ({h} x {w} pixels) needs {need} bytes of output, more than "
                f"memory_budget={self.budget}; use a larger pixel_size, a smaller size, or "
                "raise memory_budget"
            )

    def sample(self, points: np.ndarray, dirs: np.ndarray | None):
        """Sample at world ``points`` (..., 3), slab layers along ``dirs`` (..., 3) or None.

        Returns ``(data (...) or (..., C), mask (...), read_stats or None)``.
        """
        lead = points.shape[:-1]
        base = np.ascontiguousarray(points.reshape(-1, 3), dtype=np.float64)
        if self.n_layers > 1:
            d = np.ascontiguousarray(dirs.reshape(-1, 3), dtype=np.float64)
            half = self.thickness / 2
            offs = np.linspace(-half, half, self.n_layers)
        else:
            d, offs = np.zeros((1, 3)), np.zeros(1)
        stats = None if self.volume.in_memory else ReadStats()
        values, mask = gather(
            self.volume, base, d, offs, self.w2v, self.order, self.fill_value, self.budget, stats
        )
        if self.n_layers == 1:
            data, valid = values[0], mask[0]
        else:
            data, valid = _reduce(values, mask, self.slab, self.fill_value)
        data = data.reshape((*lead, self.volume.n_channels))
        if self.volume.channels is None:
            data = data[..., 0]
        return data, valid.reshape(lead), stats


def even_pixels(extent: float, pixel: float, name: str) -> int:
    """Even pixel count ``m >= 2`` with ``m * pixel ≈ extent`` (the centre is a pixel)."""
    m = 2 * math.floor(extent / (2 * pixel) + 0.5)
    if m < 2:
        raise ValueError(
            f"{name}={extent:g} is less than one pixel (pixel_size={pixel:g}); use "
            f"{name} >= {pixel:g} or a smaller pixel_size"
        )
    return m


def readonly(*arrays) -> None:
    """Mark result arrays read-only (results are values, not buffers to edit)."""
    for a in arrays:
        if isinstance(a, np.ndarray):
            a.setflags(write=False)
