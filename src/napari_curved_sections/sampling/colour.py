"""Colour (RGB) and multichannel volumes: dtype of flat images, vertex colours, channel stacks.

The sampling kernels work per channel in float64 (trilinear) or in the volume dtype
(nearest). A colour image is only shown faithfully in the volume's own integer dtype (a
napari RGB layer of float64 0-255 values is drawn clipped white), so flat images of
integer channel volumes are brought back to that dtype: values rounded to the nearest
integer (``np.rint``, halves to even), then clipped to the dtype's range
(:func:`keep_dtype`). Scalar volumes keep the float64 output, which the
existing measurements rely on.

Slabs of colour volumes combine *per channel*: ``slab="max"`` (MIP) takes the largest R,
the largest G and the largest B along the normal independently, so a pixel's colour can
mix channels from different depths and need not be a colour present in the volume (a red
structure above a green one gives yellow). ``"mean"`` is the average colour; ``"min"``
the per-channel minimum (a "darkest" projection).

No napari import: the vertex colours are plain RGBA arrays napari's Surface layer takes
as ``vertex_colors``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "check_channels",
    "check_rgb",
    "flat_dtype",
    "keep_dtype",
    "stack_channels",
    "vertex_colours",
]


def check_rgb(shape, name: str = "volume") -> None:
    """Raise ``ValueError`` unless ``shape`` is an RGB volume ``(Z, Y, X, 3)``.

    A volume marked RGB with another channel count (an RGBA or 2-/4-channel stack) is
    refused with what to do instead.
    """
    shape = tuple(int(s) for s in shape)
    if len(shape) != 4:
        raise ValueError(
            f"{name} is marked RGB but has shape {shape}; an RGB volume is (z, y, x, 3) with "
            "the colour axis last"
        )
    if shape[3] != 3:
        raise ValueError(
            f"{name} is marked RGB but has {shape[3]} channels (shape {shape}); RGB needs "
            "exactly 3 (drop the alpha channel with volume[..., :3], or open the channels "
            "as separate layers with channel_axis=-1 and flatten them as channels)"
        )


def flat_dtype(volume) -> np.dtype | None:
    """The dtype a flat image of ``volume`` keeps: its own for integer channel volumes.

    Parameters
    ----------
    volume : array-like or list of arrays
        ``(Z, Y, X)`` or ``(Z, Y, X, C)``; a pyramid is judged by its first level.

    Returns
    -------
    numpy.dtype or None
        The volume dtype for a 4D (channels-last) integer or bool volume; None (keep the
        sampled dtype) for scalar or floating volumes.
    """
    level = volume[0] if isinstance(volume, (list, tuple)) else volume
    shape, dtype = getattr(level, "shape", None), getattr(level, "dtype", None)
    if shape is None or dtype is None or len(shape) != 4:
        return None
    dtype = np.dtype(dtype)
    return dtype if dtype.kind in "uib" else None


def keep_dtype(data, dtype) -> np.ndarray:
    """``data`` (float samples) in ``dtype``: rounded to the nearest integer and clipped.

    Parameters
    ----------
    data : ndarray
        Sampled values (NaN-free where they are used; NaN becomes the dtype's 0).
    dtype : numpy.dtype or None
        Target dtype; None or a floating dtype returns ``data`` unchanged.

    Returns
    -------
    ndarray
        ``data`` itself when it already has ``dtype``.
    """
    arr = np.asarray(data)
    if dtype is None:
        return arr
    dtype = np.dtype(dtype)
    if arr.dtype == dtype or dtype.kind == "f":
        return arr
    if dtype == np.bool_:
        return np.rint(np.nan_to_num(arr)) > 0
    info = np.iinfo(dtype)
    out = np.rint(np.nan_to_num(arr.astype(np.float64, copy=False)))
    return np.clip(out, info.min, info.max).astype(dtype)


def vertex_colours(values, contrast_limits, gamma: float = 1.0, mask=None) -> np.ndarray:
    """RGBA vertex colours ``(V, 4)`` float32 in [0, 1] of RGB samples, as napari draws RGB.

    Parameters
    ----------
    values : array-like, shape (V, 3)
        Sampled R, G, B (any range).
    contrast_limits : (float, float)
        The RGB layer's contrast limits: ``lo`` maps to 0, ``hi`` to 1 (clipped).
    gamma : float
        The layer's gamma, applied after the contrast stretch.
    mask : array-like of bool, shape (V,), optional
        False (outside the volume) gives black.

    Returns
    -------
    ndarray of float32, shape (V, 4)
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"values must be (V, 3) R, G, B samples, got shape {v.shape}")
    lo, hi = (float(c) for c in contrast_limits)
    span = hi - lo if hi != lo else 1.0
    rgb = np.clip((v - lo) / span, 0.0, 1.0)
    if gamma != 1.0:
        rgb **= float(gamma)
    if mask is not None:
        rgb[~np.asarray(mask, bool)] = 0.0
    out = np.ones((len(v), 4), np.float32)
    out[:, :3] = rgb
    return out


def stack_channels(arrays, names=None):
    """One ``(Z, Y, X, C)`` volume from C channel volumes ``(Z, Y, X)`` (lazy if any is).

    Parameters
    ----------
    arrays : sequence of array-like
        numpy, dask or zarr arrays of the same 3D shape and dtype (what napari's
        ``channel_axis`` makes of one multichannel image), at most 4.
    names : sequence of str, optional
        Names for messages (layer names).

    Returns
    -------
    ndarray or dask.array.Array
        numpy when every channel is numpy, else a dask stack (nothing is read).

    Raises
    ------
    ValueError
        Fewer than 1 or more than 4 channels, a channel that is not 3D, different shapes
        or different dtypes.
    """
    arrays = list(arrays)
    check_channels(arrays, names)
    if all(isinstance(a, np.ndarray) for a in arrays):
        return np.stack(arrays, axis=-1)
    import dask.array as da

    return da.stack([da.asarray(a) for a in arrays], axis=-1)


def check_channels(arrays, names=None) -> None:
    """Raise ``ValueError`` unless ``arrays`` can be stacked by :func:`stack_channels`.

    Only shapes and dtypes are read (nothing is computed).
    """
    from .chunks import MAX_CHANNELS

    arrays = list(arrays)
    names = [f"channel {i}" for i in range(len(arrays))] if names is None else list(names)
    if not 1 <= len(arrays) <= MAX_CHANNELS:
        raise ValueError(f"need 1 to {MAX_CHANNELS} channels, got {len(arrays)}")
    for a, n in zip(arrays, names, strict=True):
        if len(a.shape) != 3:
            raise ValueError(
                f"channel {n!r} has shape {tuple(a.shape)}; each channel must be one 3D "
                "volume (z, y, x) (open a multichannel image with channel_axis so that its "
                "channel axis is split off)"
            )
    shapes = {tuple(a.shape) for a in arrays}
    if len(shapes) > 1:
        desc = ", ".join(f"{n!r} {tuple(a.shape)}" for a, n in zip(arrays, names, strict=True))
        raise ValueError(f"channels must have the same shape; got {desc}")
    dtypes = {np.dtype(a.dtype) for a in arrays}
    if len(dtypes) > 1:
        desc = ", ".join(f"{n!r} {np.dtype(a.dtype)}" for a, n in zip(arrays, names, strict=True))
        raise ValueError(
            f"channels must have the same dtype; got {desc}; cast them to one dtype first"
        )
