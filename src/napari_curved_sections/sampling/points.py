"""Sample a volume at world points: the public entry of the chunked sampling path.

Points are ``(..., 3)`` napari world coordinates ``(z, y, x)``; the layer's ``scale``,
``translate`` and ``affine`` convert them to voxel indices (see :mod:`.transforms`).
"""

from __future__ import annotations

import math

import numpy as np

from .._budget import default_budget
from .._validation import as_points, check_budget, check_order
from .chunks import as_volume, gather, output_dtype
from .transforms import WorldToVoxel


def sample(
    volume,
    points,
    *,
    order=1,
    scale=None,
    translate=None,
    affine=None,
    fill_value=0,
    memory_budget=None,
):
    """Sample a volume at world points, reading only the chunks the points touch.

    Parameters
    ----------
    volume : ndarray, dask.array.Array or zarr.Array, shape (Z, Y, X) or (Z, Y, X, C)
        Any real numeric or bool dtype. A 4D array is always channels last with
        ``C <= 4`` (RGB, RGBA, small multichannel); a 4th spatial axis is refused.
    points : array-like, shape (..., 3)
        World coordinates ``(z, y, x)``; must be finite. Points outside the volume are
        not an error: they get ``fill_value`` and ``mask`` False.
    order : {0, 1}
        0 = nearest voxel (halves round up, as ``scipy.ndimage.map_coordinates``), 1 =
        trilinear.
    scale, translate : sequence of 3 float, optional
        The napari layer's scale and translate (world units per voxel, world offset).
    affine : (4, 4) or (3, 3) array-like, optional
        The napari layer's affine, applied after scale/translate:
        ``world = A @ (voxel * scale + translate) + b``.
    fill_value : scalar
        Value of samples outside the volume. With ``order=0`` it must be representable
        in the volume dtype.
    memory_budget : int, optional
        Bytes of volume chunks held in memory at once (default 1 GiB; read in batches of
        at most half of it, each batch packed into one buffer). The output ``values`` +
        ``mask`` must fit too (without a budget: half the physical memory), else
        ``ValueError``. Ignored for chunk reads of numpy
        volumes, which are already in memory.

    Returns
    -------
    values : ndarray, shape (...) or (..., C)
        float64 for ``order=1``; the volume dtype for ``order=0``. A sample is inside when
        its voxel coordinate ``v`` satisfies ``0 <= v <= n - 1`` on every axis (all
        interpolation neighbours exist); inside values equal
        ``scipy.ndimage.map_coordinates(volume, v, order=order, mode="constant")`` and
        are never NaN (for float volumes without NaN).
    mask : ndarray of bool, shape (...)
        True where the point is inside the volume.

    Raises
    ------
    ValueError
        Bad volume (2D, 5D, too many channels, non-numeric), non-finite points, order
        not in {0, 1}, transforms of the wrong shape, an unrepresentable ``fill_value``,
        or a budget smaller than the output or one chunk.

    Examples
    --------
    >>> import numpy as np
    >>> vol = np.arange(27.0).reshape(3, 3, 3)
    >>> values, mask = sample(vol, [[1.0, 1.0, 1.5], [5.0, 0.0, 0.0]], scale=(1, 1, 1))
    >>> values, mask
    (array([13.5,  0. ]), array([ True, False]))
    """
    vol = as_volume(volume)
    order = check_order(order)
    w2v = WorldToVoxel.from_layer(scale, translate, affine)
    budget = check_budget(memory_budget)
    limit = default_budget() if budget is None else budget
    n_c = vol.n_channels
    # checked before any copy: a broadcast (or lazily strided) array of points costs
    # nothing until it is made contiguous float64 beside the output
    per_point = n_c * output_dtype(vol, order).itemsize + 1
    shape = getattr(points, "shape", None)  # arrays only: a list is converted just once
    n = math.prod(tuple(shape)[:-1]) if shape is not None and len(shape) >= 1 else 0
    if n * per_point > limit:
        raise ValueError(
            f"the output for {n} points needs {n * per_point} bytes (and their float64 "
            f"copy {24 * n}), more than memory_budget={limit}; sample fewer points per "
            f"call (at most {max(limit // per_point, 1)}) or raise memory_budget"
        )
    pts = as_points(points)
    lead = pts.shape[:-1]
    base = np.ascontiguousarray(pts.reshape(-1, 3))
    need = base.shape[0] * per_point
    if need > limit:
        raise ValueError(
            f"the output for {base.shape[0]} points needs {need} bytes, more than "
            f"memory_budget={limit}; sample fewer points per call (at most "
            f"{max(limit // per_point, 1)}) or raise memory_budget"
        )
    values, mask = gather(vol, base, np.zeros((1, 3)), np.zeros(1), w2v, order, fill_value, budget)
    values = values[0].reshape((*lead, n_c))
    if vol.channels is None:
        values = values[..., 0]
    return values, mask[0].reshape(lead)
