"""A marker curve along the skeleton of a segmented vessel.

The label is read chunk by chunk (only its bounding box is held), then skeletonized
(``skimage.morphology.skeletonize``, 3D thinning) on a grid twice as fine, eroded by one
fine voxel: 3D thinning deletes a straight bar or tube of even width entirely (no voxel is
its middle), and every width ``w`` becomes the odd ``2w - 1`` there; a skeleton voxel
``j`` of the fine grid is the point ``j / 2`` of the labels' grid. The skeleton's
26-neighbour graph is built with skan, its edges weighted by world length (anisotropic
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

import itertools
import math
import warnings

import numpy as np

from .._validation import as_positive
from ..geometry.curves import MarkerCurve
from ..sampling.transforms import WorldToVoxel

# Default control-point spacing in voxels (of the largest voxel edge).
_SPACING_VOXELS = 4.0
#: Bytes of the fine (2x) grid per voxel of the label's bounding box during thinning:
#: 8 fine voxels, their eroded copy and skimage's working copies.
_THINNING_BYTES_PER_VOXEL = 48


#: Most bytes of labels read at once while looking for the label: larger chunks (a dask
#: array of one 1 GiB chunk) are read in pieces of this size.
_READ_BYTES = 16 * 2**20
#: Most chunks read again to list the values present when the label is absent.
_VALUE_BLOCKS = 64
#: Chunks looked at per call of the scheduler (the graph held at a time stays small).
_BATCH = 1024
#: Pieces of a too-large chunk read at once (in parallel).
_GROUP = 2


def _read_chunks(labels) -> tuple:
    """Per-axis chunk sizes to read ``labels`` by: its own chunks (dask, zarr; slabs for a
    plain array), each split until one holds at most :data:`_READ_BYTES`."""
    shape = tuple(int(n) for n in labels.shape)
    chunks = getattr(labels, "chunks", None)
    if chunks is not None and isinstance(chunks[0], (tuple, list)):  # dask: sizes per axis
        sizes = [[int(c) for c in axis] for axis in chunks]
    elif chunks is not None:  # zarr (h5py): one chunk shape
        sizes = [[int(c)] * (n // int(c)) + ([n % int(c)] if n % int(c) else []) for n, c in
                 zip(shape, chunks, strict=True)]  # fmt: skip
    else:
        sizes = [[n] for n in shape]
    itemsize = np.dtype(getattr(labels, "dtype", np.uint8)).itemsize
    widest = [max(a, default=1) for a in sizes]
    while math.prod(widest) * itemsize > _READ_BYTES and max(widest) > 1:
        axis = int(np.argmax(widest))
        sizes[axis] = [part for c in sizes[axis] for part in ((c + 1) // 2, c // 2) if part]
        widest[axis] = max(sizes[axis])
    return tuple(tuple(a) for a in sizes)


def _block_box(block, label):
    """``(lower, upper)`` corner of ``label`` in one block (None when absent)."""
    hit = np.asarray(block) == label
    if not hit.any():
        return None
    idx = [np.flatnonzero(hit.any(axis=tuple(j for j in range(3) if j != i))) for i in range(3)]
    return [int(i[0]) for i in idx], [int(i[-1]) + 1 for i in idx]


def _label_box(labels, label) -> tuple:
    """``(mask of the label in its bounding box, box lower corner)``, or ``(None, values
    present)`` when absent.

    ``labels`` is read through a dask array of at most :data:`_READ_BYTES` per chunk (its
    own chunks, split further when larger), in one call of the active scheduler: only a
    few chunks and the box are ever held, never the whole volume (a dask array of one
    1 GiB chunk is sliced before it is read, a zarr array read chunk by chunk). The box's
    size is checked against the memory budget before it is read."""
    import dask
    import dask.array as da

    shape = tuple(int(n) for n in labels.shape)
    if isinstance(labels, np.ndarray) and labels.nbytes <= _READ_BYTES:
        arr = da.from_array(labels, chunks=-1)
    elif isinstance(labels, da.Array):
        if any(math.isnan(c) for axis in labels.chunks for c in axis):
            raise ValueError(
                "labels is a dask array of unknown chunk sizes; call "
                "labels.compute_chunk_sizes() first"
            )
        arr = labels
    else:  # zarr, a memory map, any sliceable array: read by its own chunks
        arr = da.from_array(labels, chunks=_read_chunks(labels), asarray=True, lock=False)
    sizes = _read_chunks(arr)
    cells = list(itertools.product(*(range(len(c)) for c in sizes)))
    edges = [np.concatenate([[0], np.cumsum(c)]).astype(int) for c in sizes]
    if sizes == arr.chunks:  # chunks small enough: a box per chunk, in the scheduler
        blocks = arr.to_delayed(optimize_graph=True)

        def boxes(batch):
            return dask.compute(*[dask.delayed(_block_box)(blocks[c], label) for c in batch])
    else:  # chunks too large: pieces sliced (a sliceable source reads only the piece)

        def boxes(batch):
            out = []
            for k in range(0, len(batch), _GROUP):  # a few pieces held at a time
                # each piece optimized alone: its slice fuses into the read (together, the
                # shared chunk would be read whole)
                group = [dask.optimize(piece(c))[0] for c in batch[k : k + _GROUP]]
                got = dask.compute(*group, optimize_graph=False)
                out += [_block_box(b, label) for b in got]
            return out

    def piece(cell):
        return arr[tuple(slice(e[i], e[i + 1]) for e, i in zip(edges, cell, strict=True))]

    lo, hi = np.array(shape), np.zeros(3, int)
    for at in range(0, len(cells), _BATCH):  # a bounded graph at a time
        batch = cells[at : at + _BATCH]
        for cell, box in zip(batch, boxes(batch), strict=True):
            if box is not None:
                corner = np.array([e[i] for e, i in zip(edges, cell, strict=True)])
                lo, hi = np.minimum(lo, corner + box[0]), np.maximum(hi, corner + box[1])
    if (hi <= lo).any():
        seen = set()
        for cell in cells[:_VALUE_BLOCKS]:  # absent: some values present, for the message
            seen.update(np.unique(np.asarray(piece(cell).compute())).tolist())
            if len(seen) > 10:
                break
        return None, sorted(seen)
    from .._budget import check_output_size

    voxels = float(np.prod(hi - lo))
    check_output_size(
        voxels * (arr.dtype.itemsize + 1 + _THINNING_BYTES_PER_VOXEL), "label", label,
        "the label's skeleton (its bounding box)", exponent=0,
    )  # fmt: skip
    box = tuple(slice(int(a), int(b)) for a, b in zip(lo, hi, strict=True))
    return np.asarray(arr[box].compute()) == label, tuple(int(a) for a in lo)


def _thin(mask: np.ndarray, skeletonize) -> np.ndarray:
    """Voxel coordinates (in ``mask``'s grid, halves included) of the skeleton of ``mask``
    thinned on the 2x grid eroded by one fine voxel (every width odd, none vanishes)."""
    from scipy.ndimage import binary_erosion

    fine = np.pad(mask.repeat(2, 0).repeat(2, 1).repeat(2, 2), 2)
    # erosion by the 2x2x2 cube anchored at its first corner: widths 2w -> 2w - 1, the
    # result centred on the coarse voxel centres (fine voxel j <-> coarse j / 2)
    eroded = binary_erosion(fine, np.ones((2, 2, 2), bool), origin=(-1, -1, -1))
    skel = skeletonize(eroded)
    return skel, -2  # fine index j (with the 2-voxel pad) -> coarse (j - 2) / 2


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


#: A loop of the skeleton shorter than this (voxels) is a staircase artefact (three
#: voxels touching diagonally), not a hole in the vessel.
_MIN_LOOP = 8


def _loops(graph, node: int, label) -> list | None:
    """Warn when the skeleton piece holding ``node`` has loops (a centerline is one path
    through it); for a single ring (spurs allowed) return its voxels in order round the
    ring, else None."""
    from scipy.sparse.csgraph import breadth_first_order

    piece = breadth_first_order(graph, node, directed=False, return_predecessors=False)
    sub = (graph[piece][:, piece] > 0).astype(np.int8).tocsr()
    loops = int(sub.nnz // 2 - len(piece) + 1)
    if loops <= 0:
        return None
    # prune leaves until none is left: what remains is the loops' core
    keep = np.ones(len(piece), bool)
    degree = np.diff(sub.indptr).astype(np.int64)
    leaves = list(np.flatnonzero(degree <= 1))
    while leaves:
        i = leaves.pop()
        if not keep[i]:
            continue
        keep[i] = False
        for j in sub.indices[sub.indptr[i] : sub.indptr[i + 1]]:
            if keep[j]:
                degree[j] -= 1
                if degree[j] == 1:
                    leaves.append(j)
    core = np.flatnonzero(keep)
    if len(core) < _MIN_LOOP:
        return None
    if loops == 1 and np.all(degree[core] == 2):
        order, prev, cur = [int(core[0])], -1, int(core[0])
        while True:
            nbrs = sub.indices[sub.indptr[cur] : sub.indptr[cur + 1]]
            nxt = [int(j) for j in nbrs if keep[j] and j != prev]
            if not nxt or nxt[0] == order[0]:
                break
            prev, cur = cur, nxt[0]
            order.append(cur)
        warnings.warn(
            f"the skeleton of label {label!r} is a ring: the centerline goes once round it "
            "(pass start and end for a part of it)",
            stacklevel=3,
        )
        return [int(piece[i]) for i in order]
    warnings.warn(
        f"the skeleton of label {label!r} has {loops} loop(s) (a hole or a fused branch in "
        "the segmentation); the centerline is one path through it — pass start and end to "
        "choose which",
        stacklevel=3,
    )
    return None


def _depth(crop, coords, pad, w2v) -> np.ndarray:
    """World distance to the label's boundary at each skeleton node (NaN for skan's dummy)."""
    from scipy.ndimage import distance_transform_edt

    edt = distance_transform_edt(np.pad(crop, 1), sampling=w2v.voxel_edges())
    out = np.full(len(coords), np.nan)
    ok = np.isfinite(coords[:, 0])
    idx = np.rint((coords[ok] + pad) / 2.0).astype(int) + 1
    idx = np.clip(idx, 0, np.array(edt.shape) - 1)
    out[ok] = edt[tuple(idx.T)]
    return out


def _trim_caps(path, world, depth, *, trim_start: bool, trim_end: bool) -> np.ndarray:
    """Drop the skeleton's run into a rounded end: from a free end inwards, the points
    whose distance to the boundary still grows like the length walked (a cap's medial
    axis is its centre; thinning keeps a tail to the tip)."""

    def cut(p):
        pts = world[p]
        walked = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        inside = np.flatnonzero(walked > depth[p] + 0.5 * np.nanmin(depth[p]))
        k = int(inside[0]) - 1 if len(inside) else 0
        return max(min(k, len(p) // 4), 0)  # never more than a quarter of the path

    if trim_start:
        path = path[cut(path) :]
    if trim_end:
        k = cut(path[::-1])
        path = path[: len(path) - k]
    return path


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
        Labels volume ``(Z, Y, X)`` (numpy, dask or zarr; a chunked one is read a chunk at
        a time and only the label's bounding box is held).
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
    if len(getattr(labels, "shape", ())) != 3:
        raise ValueError(
            f"labels must be a 3D (z, y, x) volume, got shape {getattr(labels, 'shape', None)}"
        )
    crop, lo = _label_box(labels, label)
    if crop is None:
        shown = ", ".join(str(v) for v in lo[:10]) + (" …" if len(lo) > 10 else "")
        raise ValueError(
            f"label {label!r} does not occur in labels (values present: {shown}); pass one "
            "of those labels"
        )
    skel, pad = _thin(crop, skeletonize)
    if not skel.any():
        raise ValueError(f"label {label!r} has an empty skeleton; it is too thin or too small")
    graph, coords = skan.csr.skeleton_to_csgraph(skel)[:2]
    # skan >= 0.12 gives a tuple of index arrays (one per axis); older versions (N, 3)
    coords = np.stack(coords, axis=1) if isinstance(coords, tuple) else np.asarray(coords)
    coords = coords.astype(np.float64)
    if coords.shape[0] == graph.shape[0] - 1:  # skan < 0.9: node 0 is a dummy
        coords = np.vstack([np.full((1, 3), np.nan), coords])
    world = _voxel_to_world(w2v, (coords + pad) / 2.0 + np.asarray(lo, float))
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
    ring = _loops(graph, a, label)
    if ring is not None and start is None and end is None:  # a ring: all the way round
        pts = world[np.asarray(ring)]
        return MarkerCurve(_smooth(pts, spacing))
    _, pred = dijkstra(graph, indices=a, return_predecessors=True)
    path = [b]
    while path[-1] != a:
        path.append(int(pred[path[-1]]))
    path = np.asarray(path[::-1])
    if start is None or end is None:  # a free end runs into the vessel's cap: trimmed
        depth = _depth(crop, coords, pad, w2v)
        path = _trim_caps(path, world, depth, trim_start=start is None, trim_end=end is None)
    pts = world[path]
    if len(pts) < 2:
        raise ValueError(
            "start and end snap to the same skeleton voxel; pick points farther apart"
        )
    return MarkerCurve(_smooth(pts, spacing))
