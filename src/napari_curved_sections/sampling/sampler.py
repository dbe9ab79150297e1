"""One volume sampler: level choice, slab layers, the output budget and chunk gathering.

Every image made from a volume — a flat view (:func:`.texture.extract_texture`), a
straightened CPR or volume and a cross-section (:mod:`napari_curved_sections.vessel`) —
sets up its sampling here, so the same rules hold everywhere:

* the pyramid level is the coarsest whose voxels are <= ``pixel_size`` (or ``level``);
* a slab of ``thickness`` is ``ceil(thickness / voxel) + 1`` layers spread over
  ``± thickness / 2`` along per-sample directions, combined by ``slab`` (mean, max, min)
  over the layers inside the volume;
* the output must fit the budget — ``memory_budget`` when given, otherwise
  :func:`napari_curved_sections._budget.default_budget` — and is checked by
  :meth:`VolumeSampler.check_output` *before* anything of output size is allocated;
  a refusal is a ``ValueError`` naming ``pixel_size`` (or ``thickness``) and a value that
  fits;
* volume chunks are read by :func:`.chunks.gather` in batches within ``memory_budget``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .._budget import default_budget, fitting_value, format_bytes
from .._validation import as_positive, check_budget, check_nonnegative, check_order, check_slab
from .chunks import ReadStats, gather, output_dtype
from .levels import as_levels, choose_level, factors
from .transforms import WorldToVoxel

#: Bytes per output pixel besides the data: coords (24), uv (16), face (4), mask and its
#: complement (2) — the arrays every flat image holds.
PIXEL_BYTES = 24 + 16 + 4 + 1 + 1
#: Bytes per pixel of a per-pixel direction (normals of a thick or offset section).
DIRECTION_BYTES = 24


def pixel_nbytes(channels: int, itemsize: int, layers: int, directions: bool) -> int:
    """Bytes of output one pixel costs: data + :data:`PIXEL_BYTES`, directions, slab layers.

    A slab of ``layers > 1`` holds every layer's samples and mask at once, then the
    reduction's accumulator, count and validity.
    """
    total = channels * itemsize + PIXEL_BYTES
    if directions:
        total += DIRECTION_BYTES
    if layers > 1:
        total += layers * (channels * itemsize + 1) + channels * 8 + 8 + 1
    return total


def output_nbytes(h: int, w: int, channels: int, itemsize: int, layers: int, normals: bool):
    """Bytes of the output arrays of an ``h × w`` image (see :func:`pixel_nbytes`)."""
    return h * w * pixel_nbytes(channels, itemsize, layers, normals)


class VolumeSampler:
    """A validated volume, its level for ``pixel_size``, transform, slab and budgets.

    Parameters
    ----------
    volume : array or list of arrays
        numpy/dask/zarr ``(Z, Y, X)`` or ``(Z, Y, X, C ≤ 4)``; a list is a pyramid, largest
        first (see :mod:`.levels`).
    pixel_size : float
        World units per output pixel (> 0): chooses the level.
    scale, translate, affine
        The napari layer's world transform (of level 0 for a pyramid).
    order : {0, 1}
        Nearest or trilinear.
    fill_value : scalar
        Value of samples outside the volume (checked against the output dtype).
    thickness : float
        Slab thickness, world units (0: one layer).
    slab : {"mean", "max", "min"}
        How layers combine.
    memory_budget : int, optional
        Bytes of volume chunks held at once; also the output's limit. None: 1 GiB of
        chunks and :func:`~napari_curved_sections._budget.default_budget` of output.
    level : int, optional
        Pyramid level; None picks it from ``pixel_size``.

    Attributes
    ----------
    volume : Volume
        The chosen level.
    level : int
    w2v : WorldToVoxel
        World → voxel of the chosen level.
    n_layers : int
        Slab layers (1 without thickness).
    dtype : numpy.dtype
        Output dtype of one layer (float64 for ``order=1``).
    limit : int
        Bytes the output may take.
    """

    def __init__(
        self,
        volume,
        *,
        pixel_size,
        scale=None,
        translate=None,
        affine=None,
        order=1,
        fill_value=0,
        thickness=0.0,
        slab="mean",
        memory_budget=None,
        level=None,
    ):
        self.pixel_size = as_positive(pixel_size, "pixel_size")
        self.order = check_order(order)
        self.slab = check_slab(slab)
        self.thickness = check_nonnegative(thickness, "thickness")
        self.budget = check_budget(memory_budget)
        self.limit = default_budget() if self.budget is None else self.budget
        self.fill_value = fill_value  # checked against the output dtype by gather
        levels = as_levels(volume)
        w2v0 = WorldToVoxel.from_layer(scale, translate, affine)
        self.level = choose_level(levels, w2v0, self.pixel_size, level)
        self.volume = levels[self.level]
        self.w2v = w2v0.downsampled(factors(levels)[self.level])
        self.voxel = float(self.w2v.voxel_edges().min())
        self.n_layers = self.layers_for(self.thickness)
        self.dtype = output_dtype(self.volume, self.order)

    @property
    def channels(self) -> int:
        return self.volume.n_channels

    def layers_for(self, thickness: float) -> int:
        """Slab layers of ``thickness``: ``ceil(thickness / voxel) + 1`` (1 for 0)."""
        return math.ceil(thickness / self.voxel - 1e-9) + 1 if thickness > 0 else 1

    def pixel_nbytes(self, directions: bool = False, layers: int | None = None) -> int:
        """Output bytes per pixel (:func:`pixel_nbytes` for this volume and slab)."""
        n_l = self.n_layers if layers is None else layers
        return pixel_nbytes(self.channels, self.dtype.itemsize, n_l, directions or n_l > 1)

    def check_output(
        self,
        pixels: Callable[[float], float],
        what: str,
        *,
        directions: bool = False,
        extra: Callable[[float], float] | None = None,
        hint: str = "",
        pixel_size: float | None = None,
    ) -> None:
        """Refuse, before allocating, an output that does not fit :attr:`limit`.

        Parameters
        ----------
        pixels : callable
            ``pixels(p)``: pixel count of the output at pixel size ``p`` (a float, may be
            astronomically large).
        what : str
            What is refused ("the straightened CPR" …), for the message.
        directions : bool
            Each pixel carries a direction (a thick or offset section).
        extra : callable, optional
            ``extra(p)``: bytes besides the pixels (per-row frames …) at pixel size ``p``.
        hint : str
            Another way out, appended to the message (e.g. "a smaller size").
        pixel_size : float, optional
            The ``pixel_size`` the caller was given, when :attr:`pixel_size` is adjusted
            from it (default :attr:`pixel_size`).

        Raises
        ------
        ValueError
            Naming ``thickness`` and a value that fits when a thinner slab would fit,
            else ``pixel_size`` and a value that fits.
        """
        extra = extra or (lambda p: 0.0)

        def need(p, layers=None):
            try:
                return float(pixels(p)) * self.pixel_nbytes(directions, layers) + float(extra(p))
            except OverflowError:  # astronomically many pixels
                return math.inf

        ps = self.pixel_size if pixel_size is None else float(pixel_size)
        limit = self.limit
        total = need(ps)
        if total <= limit:
            return
        shown = f"{format_bytes(total)} ({total:.0f} bytes)"
        more = f"; {hint}" if hint else ""
        if self.n_layers > 2 and need(ps, 2) <= limit:  # a thinner slab fits

            def need_thick(t):
                return need(ps, self.layers_for(t))

            fit = fitting_value(need_thick, self.thickness, limit, larger=False)
            raise ValueError(
                f"{what} at thickness={self.thickness:g} ({self.n_layers} slab layers) needs "
                f"{shown} of output, more than memory_budget={limit}; use thickness <= "
                f"{fit:g}{more} or raise memory_budget"
            )
        fit = fitting_value(need, ps, limit, larger=True)
        raise ValueError(
            f"{what} at pixel_size={ps:g} needs {shown} of output, more than "
            f"memory_budget={limit}; use pixel_size >= {fit:g}{more} or raise memory_budget"
        )

    def sample(self, points: np.ndarray, dirs: np.ndarray | None = None, stats=None):
        """Sample at world ``points`` (..., 3); slab layers along ``dirs`` (..., 3).

        Parameters
        ----------
        points : ndarray, shape (..., 3)
            World positions (float64; non-finite rows are outside).
        dirs : ndarray, shape (..., 3), optional
            Per-point slab directions (unit); needed only when :attr:`n_layers` > 1.
        stats : ReadStats, optional
            Accumulates what is read (a new one by default).

        Returns
        -------
        data : ndarray, shape (...) or (..., C)
            ``fill_value`` where ``mask`` is False.
        mask : ndarray of bool, shape (...)
            At least one layer inside the volume.
        stats : ReadStats
        """
        lead = points.shape[:-1]
        base = np.ascontiguousarray(points.reshape(-1, 3), dtype=np.float64)
        if self.n_layers > 1:
            if dirs is None:
                raise ValueError("a thick slab needs per-point directions")
            d = np.ascontiguousarray(np.broadcast_to(dirs, points.shape).reshape(-1, 3), float)
            half = self.thickness / 2
            offs = np.linspace(-half, half, self.n_layers)
        else:
            d, offs = np.zeros((1, 3)), np.zeros(1)
        if stats is None:
            stats = ReadStats(in_memory=self.volume.in_memory)
        values, mask = gather(
            self.volume, base, d, offs, self.w2v, self.order, self.fill_value, self.budget, stats
        )
        if self.n_layers == 1:
            data, valid = values[0], mask[0]
        else:
            data, valid = reduce_layers(values, mask, self.slab, self.fill_value)
        del values, mask
        data = data.reshape((*lead, self.channels))
        if self.volume.channels is None:
            data = data[..., 0]
        return data, valid.reshape(lead), stats


def reduce_layers(values, mask, slab, fill_value):
    """Combine layers ``values`` (L, N, C) with ``mask`` (L, N) → ``(data (N, C), valid)``.

    Only layers inside the volume count; ``fill_value`` where none is.
    """
    valid = mask.any(axis=0)
    n_l = values.shape[0]
    if slab == "mean":
        acc = np.zeros(values.shape[1:])
        count = np.zeros(values.shape[1])
        for layer in range(n_l):
            m = mask[layer]
            acc[m] += values[layer][m]
            count += m
        with np.errstate(invalid="ignore", divide="ignore"):
            acc /= count[:, None]
        data = acc
    else:
        dt = values.dtype
        if dt.kind == "f":
            extreme = -np.inf if slab == "max" else np.inf
        elif dt == np.bool_:
            extreme = slab == "min"
        else:
            info = np.iinfo(dt)
            extreme = info.min if slab == "max" else info.max
        data = np.full(values.shape[1:], extreme, dtype=dt)
        pick = np.maximum if slab == "max" else np.minimum
        for layer in range(n_l):
            m = mask[layer]
            data[m] = pick(data[m], values[layer][m])
    data[~valid] = fill_value
    return data, valid
