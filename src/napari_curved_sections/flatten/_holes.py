"""Holes of a surface in its flat meshes: faces over them are dropped, counted (methods §9.3).

A surface whose ``masked`` attribute is True (a height field with columns where the sheet was
not found) says through ``surface.mask(u, v)`` which parameters are backed by data. Every
flattening passes its mesh through :func:`drop_holes`: a face with a vertex over a hole is
removed, vertices no kept face uses are removed, the lines of distance preservation and the
reference curve are cut at the holes. The flat view then shows the holes as pixels outside
the mesh (masked, never a value), and ``info`` counts them: ``n_hole_faces``,
``n_hole_vertices``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .flatmesh import FlatMesh


def drop_holes(flat: FlatMesh, surface) -> FlatMesh:
    """``flat`` without the faces over ``surface``'s holes (``flat`` itself when none)."""
    if not getattr(surface, "masked", False):
        return flat
    ok = np.asarray(surface.mask(flat.uv[:, 0], flat.uv[:, 1]), dtype=bool)
    keep_f = ok[flat.faces].all(axis=1)
    flat.info["n_hole_faces"] = int((~keep_f).sum())
    if keep_f.all():
        flat.info["n_hole_vertices"] = 0
        return flat
    faces = flat.faces[keep_f]
    if len(faces) == 0:
        raise ValueError(
            "the flattening lies entirely over holes of the surface (columns where it was not "
            "found); move the focus onto the surface's data"
        )
    used = np.zeros(flat.n_vertices, dtype=bool)
    used[faces.ravel()] = True
    new = np.full(flat.n_vertices, -1, dtype=np.int64)
    new[used] = np.arange(int(used.sum()))
    lines = [piece for line in flat.lines for piece in _runs(new[line])]
    reference = None
    if flat.reference is not None:
        pieces = _runs(new[flat.reference])
        reference = max(pieces, key=len) if pieces else np.zeros(0, dtype=np.int64)
    info = dict(flat.info, n_hole_vertices=int((~used).sum()))
    return dataclasses.replace(
        flat,
        xy=flat.xy[used],
        xyz=flat.xyz[used],
        uv=flat.uv[used],
        faces=new[faces],
        lines=lines,
        reference=reference,
        info=info,
    )


def _runs(idx: np.ndarray) -> list[np.ndarray]:
    """Maximal runs of kept (``>= 0``) indices with at least 2 vertices."""
    good = idx >= 0
    if good.all():
        return [idx] if len(idx) > 1 else []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], good.astype(np.int8), [0]])))
    return [idx[a:b] for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a > 1]
