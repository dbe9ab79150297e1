"""A marker curve along the skeleton of a segmented vessel.

The label is skeletonized (``skimage.morphology.skeletonize``, 3D thinning), the skeleton's
26-neighbour graph built with skan, its edges weighted by world length (anisotropic
voxels and the layer affine included). The path is the shortest one between ``start`` and
``end`` (world points snapped to the nearest skeleton voxel) — in a branching tree the
unique path between them — or, without them, the longest shortest path (the tree's
diameter; with one point, the farthest skeleton voxel from it). The voxel staircase of the
path is smoothed by a least-squares cubic spline in arc length with knots every
``spacing``, and the control points are that spline every ``spacing``.

scikit-image and skan are optional dependencies (the ``vessel`` extra): they are imported
when this function runs, never at package import.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_positive
from ..geometry.curves import MarkerCurve
from ..sampling.transforms import WorldToVoxel
from .lumen import _absent

# Default control-point spacing in voxels (of the largest voxel edge).
_SPACING_VOXELS = 4.0


def _voxel_to_world(w2v: WorldToVoxel, v: np.ndarray) -> np.ndarray:
    w = v * w2v.scale + w2v.translate
    if w2v.linear_inv is not None:
        w = w @ np.linalg.inv(w2v.linear_inv).T + w2v.offset
    return w


def _point(p, name: str) -> np.ndarray | None:
    if p is None:
        return None
    try:
        v = np.asarray(p, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a world point (z, y, x), got {p!r}") from None
    if v.shape != (3,) or not np.isfinite(v).all():
        raise ValueError(f"{name} must be 3 finite numbers (z, y, x), got {p!r}")
    return v


def _smooth(path: np.ndarray, spacing: float) -> np.ndarray:
    """Control points every ``spacing`` of a least-squares cubic spline through ``path``."""
    from scipy.interpolate import make_lsq_spline

    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    total = float(arc[-1])
    n_pts = max(2, math.ceil(total / spacing - 1e-9) + 1)
    n_inner = n_pts - 2
    # Schoenberg-Whitney needs enough distinct samples per knot span; fall back to fewer
    # knots (a smoother spline) when the path is short
    while n_inner >= 0:
        inner = np.linspace(0.0, total, n_inner + 2)[1:-1]
        knots = np.concatenate([[0.0] * 4, inner, [total] * 4])
        try:
            spline = make_lsq_spline(arc, path, knots, k=3)
        except (ValueError, np.linalg.LinAlgError):
            n_inner -= 1
            continue
        # the voxel staircase is longer than the smooth curve: space the control points by
        # the smoothed curve's own arc length
        u = np.linspace(0.0, total, 16 * n_pts + 1)
        dense = spline(u)
        arc_s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
        n_out = max(2, math.ceil(arc_s[-1] / spacing - 1e-9) + 1)
        return spline(np.interp(np.linspace(0.0, arc_s[-1], n_out), arc_s, u))
    return path[[0, -1]]


def centerline_from_labels(
    labels,
    label=1,
    *,
    scale=None,
    translate=None,
    affine=None,
    start=None,
    end=None,
    spacing=None,
) -> MarkerCurve:
    """Centerline of a segmented vessel as a marker curve.

    Parameters
    ----------
    labels : array
        Labels volume ``(Z, Y, X)`` (numpy, dask or zarr; read whole, cropped to the
        label's bounding box).
    label : int
        The vessel's label.
    scale, translate, affine
        The labels layer's world transform (napari semantics).
    start, end : array_like (3,), optional
        World points ``(z, y, x)`` snapped to the nearest skeleton voxel; the path runs
        between them. Without them: the skeleton's longest path (with only ``start``: to
        the farthest skeleton voxel from it; with only ``end``: from there to ``end``).
    spacing : float, optional
        Distance between control points, world units; default 4 voxels (largest edge).

    Returns
    -------
    MarkerCurve
        Control points about every ``spacing``, from ``start`` towards ``end``.

    Raises
    ------
    ValueError
        ``label`` absent, a skeleton that does not connect ``start`` and ``end`` (they
        snap to different pieces), bad points or spacing.
    ImportError
        scikit-image or skan missing (install ``napari-curved-sections[vessel]``).
    """
    try:
        import skan
        from skimage.morphology import skeletonize
    except ImportError as exc:
        raise ImportError(
            "centerline_from_labels needs scikit-image and skan: pip install "
            "'napari-curved-sections[vessel]'"
        ) from exc
    from scipy.sparse.csgraph import connected_components, dijkstra

    w2v = WorldToVoxel.from_layer(scale, translate, affine)
    start, end = _point(start, "start"), _point(end, "end")
    spacing = (
        _SPACING_VOXELS * float(w2v.voxel_edges().max())
        if spacing is None
        else as_positive(spacing, "spacing")
    )
    arr = np.asarray(labels)
    if arr.ndim != 3:
        raise ValueError(f"labels must be a 3D (z, y, x) volume, got shape {arr.shape}")
    mask = arr == label
    if not mask.any():
        raise ValueError(_absent(arr, label))
    lo = np.argwhere(mask).min(axis=0)
    hi = np.argwhere(mask).max(axis=0) + 1
    crop = np.pad(mask[tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))], 1)
    skel = skeletonize(crop)
    if not skel.any():
        raise ValueError(f"label {label!r} has an empty skeleton; it is too thin or too small")
    graph, coords = skan.csr.skeleton_to_csgraph(skel)[:2]
    # skan >= 0.12 gives a tuple of index arrays (one per axis); older versions (N, 3)
    coords = np.stack(coords, axis=1) if isinstance(coords, tuple) else np.asarray(coords)
    coords = coords.astype(np.float64)
    if coords.shape[0] == graph.shape[0] - 1:  # skan < 0.9: node 0 is a dummy
        coords = np.vstack([np.full((1, 3), np.nan), coords])
    world = _voxel_to_world(w2v, coords + lo - 1)
    graph = graph.tocsr().copy()
    rows = np.repeat(np.arange(graph.shape[0]), np.diff(graph.indptr))
    graph.data = np.linalg.norm(world[rows] - world[graph.indices], axis=1)
    nodes = np.flatnonzero(np.isfinite(world[:, 0]))

    def snap(p):
        return int(nodes[np.argmin(np.linalg.norm(world[nodes] - p, axis=1))])

    def farthest(src):
        dist, pred = dijkstra(graph, indices=src, return_predecessors=True)
        dist = np.where(np.isfinite(dist), dist, -1.0)
        return int(np.argmax(dist)), pred

    if start is not None and end is not None:
        a, b = snap(start), snap(end)
        _, comp = connected_components(graph, directed=False)
        if comp[a] != comp[b]:
            raise ValueError(
                f"the skeleton of label {label!r} does not connect start and end: they snap "
                f"to different pieces ({int(comp.max()) + 1} pieces); fill the gap in the "
                "segmentation or pick two points on the same connected vessel"
            )
    elif start is not None:
        a = snap(start)
        b, _ = farthest(a)
    elif end is not None:
        b = snap(end)
        a, _ = farthest(b)
    else:
        comp = connected_components(graph, directed=False)[1]
        biggest = np.argmax(np.bincount(comp[nodes]))
        a, _ = farthest(int(nodes[comp[nodes] == biggest][0]))
        b, _ = farthest(a)
    _, pred = dijkstra(graph, indices=a, return_predecessors=True)
    path = [b]
    while path[-1] != a:
        path.append(int(pred[path[-1]]))
    pts = world[np.asarray(path[::-1])]
    if len(pts) < 2:
        raise ValueError(
            "start and end snap to the same skeleton voxel; pick points farther apart"
        )
    return MarkerCurve(_smooth(pts, spacing))
