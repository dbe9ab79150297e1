"""Regular grids: triangles of a vertex grid and centred pixel offsets.

A vertex grid of ``nu × nv`` vertices is numbered row-major, vertex ``(i, j)`` = ``i * nv +
j``. Each cell is split along its ``(i, j)``–``(i + 1, j + 1)`` diagonal into two
triangles, counter-clockwise in ``(i, j)`` (= flat ``(row, col)``).

A centred axis of ``extent`` at ``pixel`` spacing has an even number ``m`` of pixel steps,
``m · pixel ≈ extent``, and ``m + 1`` samples at ``(k − m / 2) · pixel``: the centre is a
sample (the curve of a CPR, the centre pixel of a cross-section).
"""

from __future__ import annotations

import math

import numpy as np


def grid_faces(nu: int, nv: int) -> np.ndarray:
    """Two counter-clockwise triangles per cell of an ``nu × nv`` vertex grid.

    Returns
    -------
    ndarray of int64, shape (2 (nu − 1)(nv − 1), 3)
        First the triangles ``(i, j), (i + 1, j), (i + 1, j + 1)`` of every cell (in cell
        order ``i * (nv − 1) + j``), then the triangles ``(i, j), (i + 1, j + 1), (i, j + 1)``.

    Examples
    --------
    >>> grid_faces(2, 2).tolist()
    [[0, 2, 3], [0, 3, 1]]
    """
    i, j = np.meshgrid(np.arange(nu - 1), np.arange(nv - 1), indexing="ij")
    a = (i * nv + j).ravel()
    b, c, d = a + nv, a + nv + 1, a + 1
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)


def grid_face_of_vertex(nu: int, nv: int) -> np.ndarray:
    """For every vertex of the grid, a triangle of :func:`grid_faces` it is a corner of.

    The first triangle of the cell the vertex is the first corner of; vertices of the last
    row or column use the cell before (the last column's the cell's second triangle).

    Returns
    -------
    ndarray of int32, shape (nu, nv)
    """
    ci = np.minimum(np.arange(nu), nu - 2)[:, None]
    cj = np.minimum(np.arange(nv), nv - 2)[None, :]
    face = ci * (nv - 1) + cj
    last_col = np.zeros((nu, nv), bool)
    last_col[:-1, -1] = True  # (i, nv-1) is corner d of cell (i, nv-2): second triangle
    face = np.where(last_col, face + (nu - 1) * (nv - 1), face)
    return face.astype(np.int32)


def even_steps(extent: float, pixel: float) -> int:
    """Even step count ``m >= 2`` nearest ``extent / pixel`` (never raises)."""
    return max(2, 2 * math.floor(min(extent / (2 * pixel), 2**62) + 0.5))


def even_pixels(extent: float, pixel: float, name: str) -> int:
    """Even step count ``m >= 2`` with ``m · pixel ≈ extent``, else ``ValueError``.

    ``name`` is the argument ``extent`` came from, for the message.
    """
    m = 2 * math.floor(extent / (2 * pixel) + 0.5)
    if m < 2:
        raise ValueError(
            f"{name}={extent:g} is less than one pixel (pixel_size={pixel:g}); use "
            f"{name} >= {pixel:g} or a smaller pixel_size"
        )
    return m


def centred_offsets(extent: float, pixel: float, name: str) -> np.ndarray:
    """The ``m + 1`` sample offsets ``(k − m / 2) · pixel`` of a centred axis (see module).

    Raises ``ValueError`` naming ``name`` when ``extent`` is less than one pixel.
    """
    m = even_pixels(extent, pixel, name)
    return (np.arange(m + 1) - m / 2) * pixel
