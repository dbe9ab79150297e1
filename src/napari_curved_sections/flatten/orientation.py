"""Which anatomical direction a flat view's rows and columns point to (its labels).

World is napari's ``(z, y, x)`` = RAS+ reversed, i.e. ``(S, A, R)``: +z superior, +y
anterior, +x right. At a flat point, the flat -> 3D map of the face under it is affine;
its Jacobian's columns are the world directions of +row and +col.
"""

from __future__ import annotations

import numpy as np

from .flatmesh import FlatMesh

__all__ = ["LETTERS", "direction_letter", "flat_axes"]

#: letters of the world axes (z, y, x): (positive, negative)
LETTERS = (("S", "I"), ("A", "P"), ("R", "L"))


def direction_letter(vector) -> str:
    """The letter of a world ``(z, y, x)`` vector's dominant direction (S/I, A/P, R/L).

    Raises
    ------
    ValueError
        Not a finite non-zero 3-vector.
    """
    v = np.asarray(vector, dtype=float)
    if v.shape != (3,) or not np.isfinite(v).all() or not np.any(v):
        raise ValueError(f"vector must be a finite non-zero (3,) vector, got {vector!r}")
    axis = int(np.argmax(np.abs(v)))
    return LETTERS[axis][0 if v[axis] > 0 else 1]


def flat_axes(flat: FlatMesh, point=None) -> dict:
    """Unit world vectors of +row and +col of a flat mesh at a flat point.

    Parameters
    ----------
    flat : FlatMesh
    point : (float, float), optional
        Flat ``(row, col)``; default the mesh's ``focus_xy`` (the centroid of the flat
        vertices when it has none).

    Returns
    -------
    dict
        ``row`` and ``col``: ndarray (3,) unit world ``(z, y, x)`` vectors; ``labels``:
        ``(str, str)``, the letter of each one's dominant direction.

    Raises
    ------
    ValueError
        The point is off the flat mesh, or its face is degenerate.
    """
    if point is None:
        point = flat.focus_xy if flat.focus_xy is not None else flat.xy.mean(axis=0)
    p = np.asarray(point, dtype=float)
    if p.shape != (2,):
        raise ValueError(f"point must be a flat (row, col) pair, got shape {p.shape}")
    face, _ = flat.locate(p[None])
    if face[0] < 0:
        raise ValueError(f"point {tuple(p)} is off the flat mesh; give a point on it")
    tri = flat.faces[face[0]]
    e2 = (flat.xy[tri[1:]] - flat.xy[tri[0]]).T  # (2, 2): flat edges as columns
    e3 = (flat.xyz[tri[1:]] - flat.xyz[tri[0]]).T  # (3, 2): their 3D images
    if abs(np.linalg.det(e2)) <= 1e-14 * max(float(np.abs(e2).max()), 1e-300) ** 2:
        raise ValueError(f"face {int(face[0])} under {tuple(p)} is degenerate in the flat view")
    jac = e3 @ np.linalg.inv(e2)  # (3, 2): d xyz / d (row, col)
    out = {}
    for key, col in (("row", jac[:, 0]), ("col", jac[:, 1])):
        norm = np.linalg.norm(col)
        if not norm > 0:
            raise ValueError(f"face {int(face[0])} under {tuple(p)} is degenerate in 3D")
        out[key] = col / norm
    out["labels"] = (direction_letter(out["row"]), direction_letter(out["col"]))
    return out
