"""A vessel's centerline between two clicked points, without a segmentation (methods §9.1).

For each stretch between consecutive points (``start``, the ``waypoints``, ``end``):

1. **Region.** The box around the two points plus a margin (``max(10 voxels, 0.3 × the
   distance, 4 × radius)``) is read by slicing: a dask or zarr volume reads only the
   chunks it overlaps.
2. **Cost.** The box is smoothed (Gaussian, σ = 0.6 of the largest voxel edge). The lumen
   level ``μ`` is the median of the 3×3×3 voxels at each end point, the background ``b``
   the median of the box. The similarity ``q = clip((I − b) / (μ − b), 0, 1)`` is 1 in
   the lumen and 0 in the background, for a bright lumen (contrast CT, bright-blood MR) as
   for a dark one (black-blood MR); the cost is ``1 / (0.05 + q)²`` (about 1 in the lumen,
   400 outside). An intensity cost rather than a Hessian vesselness (Sato, Frangi): it
   needs no radius, costs one filter instead of several Hessians on the box, and does not
   fade at a stenosis or a bifurcation, where a vesselness drops; the refinement below
   does the centring a vesselness would give.
3. **Minimal path.** ``skimage.graph.MCP_Geometric`` with the voxel edges as ``sampling``.
   A path that runs through background (``q < 0.25``) for more than ``max(3 voxels,
   radius)`` means the points are not joined by one vessel: refused.
4. **Refinement.** A minimal path cuts every bend on its inner wall. The lumen is the
   connected component of ``q ≥ 0.5`` the path runs in (so a neighbouring vessel that
   does not touch it is never used); three times, every point moves to the centroid of
   the lumen's section perpendicular to the path there (weighted by ``q``: sub-voxel),
   and the path is smoothed lightly and resampled.

The stretches are joined and the control points placed every ``spacing`` on a
least-squares cubic spline through them.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage as ndi

from .._validation import as_positive
from ..geometry.curves import MarkerCurve
from ..sampling.transforms import WorldToVoxel
from ._region import orthonormal, read_region, resample, scalar_volume, tangents
from .centerline import _smooth

# Control-point spacing without ``spacing``: this many of the largest voxel edge.
_SPACING_VOXELS = 4.0
_EPS = 0.05
_REFINE_ITERATIONS = 3
# Section half-side without a radius: this many of the largest voxel edge.
_HALF_SIDE_VOXELS = 8.0
_SECTION_GROWTHS = 2
# Section pixels sampled per batch.
_BATCH_PIXELS = 1 << 21


def _world_point(p, name: str) -> np.ndarray:
    try:
        v = np.asarray(p, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a world point (z, y, x), got {p!r}") from None
    if v.shape != (3,) or not np.isfinite(v).all():
        raise ValueError(f"{name} must be 3 finite numbers (z, y, x), got {p!r}")
    return v


def _check_inside(w2v: WorldToVoxel, shape, p: np.ndarray, name: str) -> None:
    v = w2v(p)
    if np.any(v < -0.5) or np.any(v > np.asarray(shape) - 0.5):
        raise ValueError(
            f"{name} {np.round(p, 3).tolist()} lies outside the volume (voxel "
            f"{np.round(v, 1).tolist()} of a {list(shape)} volume); click inside the vessel, "
            "and check the layer's scale and translate"
        )


def _median_at(data: np.ndarray, box_point: np.ndarray) -> float:
    idx = np.clip(np.rint(box_point).astype(int), 0, np.asarray(data.shape) - 1)
    sl = tuple(slice(max(i - 1, 0), i + 2) for i in idx)
    return float(np.median(data[sl]))


def _similarity(region, a, b, name_a, name_b):
    """``q`` of the region (1 lumen, 0 background) from the levels at points ``a``, ``b``."""
    voxel = region.voxel
    g = ndi.gaussian_filter(region.data, sigma=0.6 * voxel.max() / voxel, mode="nearest")
    bg = float(np.median(g))
    # robust noise of the raw data (median absolute deviation of raw − smoothed)
    resid = region.data - g
    noise = 1.4826 * float(np.median(np.abs(resid - np.median(resid))))
    span = float(g.max() - g.min())
    floor = max(2.0 * noise, 1e-6 * span, 1e-12)
    levels = []
    for p, name in ((a, name_a), (b, name_b)):
        mu = _median_at(g, region.to_box(p))
        if abs(mu - bg) <= floor:
            raise ValueError(
                f"{name} {np.round(p, 2).tolist()} lies in the background: its intensity "
                f"({mu:.4g}) does not stand out from the surroundings ({bg:.4g}); click inside "
                "the vessel's lumen"
            )
        levels.append(mu)
    if (levels[0] - bg) * (levels[1] - bg) < 0:
        raise ValueError(
            f"{name_a} is {'brighter' if levels[0] > bg else 'darker'} and {name_b} "
            f"{'brighter' if levels[1] > bg else 'darker'} than the background ({bg:.4g}): "
            "they cannot lie in one vessel's lumen; click both inside the same vessel"
        )
    # the weaker end sets the lumen level, so the whole vessel reads as lumen
    mu = min(levels, key=lambda v: abs(v - bg))
    return np.clip((g - bg) / (mu - bg), 0.0, 1.0).astype(np.float32)


def _minimal_path(region, q, a, b) -> np.ndarray:
    from skimage.graph import MCP_Geometric

    cost = 1.0 / (_EPS + q.astype(np.float64)) ** 2
    shape = np.asarray(q.shape)
    ia = tuple(np.clip(np.rint(region.to_box(a)).astype(int), 0, shape - 1))
    ib = tuple(np.clip(np.rint(region.to_box(b)).astype(int), 0, shape - 1))
    mcp = MCP_Geometric(cost, sampling=tuple(float(v) for v in region.voxel))
    mcp.find_costs([ia], [ib])
    return np.asarray(mcp.traceback(ib), dtype=np.int64)


def _check_connected(region, q, path_idx, radius, name_a, name_b) -> None:
    """Refuse a path that leaves the lumen for longer than a voxel gap or a radius."""
    world = region.to_world(path_idx)
    low = q[tuple(path_idx.T)] < 0.25
    step = np.concatenate([[0.0], np.linalg.norm(np.diff(world, axis=0), axis=1)])
    longest, run, where = 0.0, 0.0, None
    for i in range(len(low)):
        run = run + step[i] if low[i] else 0.0
        if run > longest:
            longest, where = run, world[i]
    allowed = max(3.0 * float(region.voxel.max()), radius or 0.0)
    if longest > allowed:
        raise ValueError(
            f"no path through the vessel joins {name_a} and {name_b}: the cheapest path leaves "
            f"the lumen for {longest:.3g} (world units) near {np.round(where, 1).tolist()}; "
            "check that both points lie in the same vessel, or add waypoints along it"
        )


def _lumen_component(q: np.ndarray, path_idx: np.ndarray) -> np.ndarray:
    """``q`` kept only in the connected lumen components the path runs in."""
    lab, _ = ndi.label(q >= 0.5, structure=np.ones((3, 3, 3), bool))
    hit = np.unique(lab[tuple(path_idx.T)])
    hit = hit[hit > 0]
    if not len(hit):
        return q
    return np.where(np.isin(lab, hit), q, 0.0).astype(np.float32)


def _section_centroids(region, q, pts, half, pixel):
    """Centroid offsets (k, 3) of the lumen section ⟂ the path at each point, areas, edge."""
    t = tangents(pts)
    n, b = orthonormal(t)
    offsets = np.arange(-half, half + 0.5 * pixel, pixel)
    m = len(offsets)
    c = m // 2
    shift = np.zeros_like(pts)
    area = np.full(len(pts), np.nan)
    touches = np.zeros(len(pts), bool)
    per = max(1, _BATCH_PIXELS // (m * m))
    uu, vv = np.meshgrid(offsets, offsets, indexing="ij")
    for lo in range(0, len(pts), per):
        sl = slice(lo, lo + per)
        coords = (
            pts[sl, None, None, :]
            + uu[None, :, :, None] * n[sl, None, None, :]
            + vv[None, :, :, None] * b[sl, None, None, :]
        )
        field = region.sample(q, coords)
        for j, f in enumerate(field):
            inside = f >= 0.5
            lab, count = ndi.label(inside)
            if count == 0:
                continue
            k = lab[c, c]
            if k == 0:
                idx = np.argwhere(inside)
                near = idx[np.argmin(((idx - c) ** 2).sum(axis=1))]
                k = lab[near[0], near[1]]
            comp = lab == k
            w = f * comp
            total = float(w.sum())
            i = lo + j
            cu = float((w * uu).sum()) / total
            cv = float((w * vv).sum()) / total
            shift[i] = cu * n[i] + cv * b[i]
            area[i] = comp.sum() * pixel * pixel
            touches[i] = bool(comp[[0, -1], :].any() or comp[:, [0, -1]].any())
    return shift, area, touches


def _smooth_path(pts: np.ndarray, sigma: float) -> np.ndarray:
    out = ndi.gaussian_filter1d(pts, sigma, axis=0, mode="nearest")
    out[0], out[-1] = pts[0], pts[-1]
    return out


def _refine(region, q, path_world, radius):
    voxel = region.voxel
    step = float(voxel.min())
    pixel = 0.5 * step
    pts = _smooth_path(resample(path_world, step), 2.0)
    r_est = radius
    for _ in range(_REFINE_ITERATIONS):
        half = 3.0 * r_est if r_est else _HALF_SIDE_VOXELS * float(voxel.max())
        for _growth in range(_SECTION_GROWTHS + 1):
            shift, area, touches = _section_centroids(region, q, pts, half, pixel)
            if not touches.any():
                break
            half *= 2.0
        pts = pts + shift
        pts = resample(_smooth_path(pts, 1.5), step)
        found = np.isfinite(area)
        if found.any():
            r_est = float(np.median(np.sqrt(area[found] / math.pi)))
    return pts


def centerline_between(
    volume,
    start,
    end,
    *,
    scale=None,
    affine=None,
    spacing=None,
    radius=None,
    translate=None,
    waypoints=None,
) -> MarkerCurve:
    """The centerline of the vessel joining two world points, from the image alone.

    Parameters
    ----------
    volume : array
        Scalar volume ``(Z, Y, X)`` (numpy, dask or zarr): only the region around the
        points is read.
    start, end : array_like (3,)
        World points ``(z, y, x)`` inside the vessel's lumen (a click on each end).
    scale, affine, translate
        The image layer's world transform (napari semantics).
    spacing : float, optional
        Distance between control points, world units; default 4 voxels (largest edge).
    radius : float, optional
        Expected lumen radius, world units: sizes the sections of the refinement and the
        background gap tolerated on the path; estimated from the data when omitted.
    waypoints : array_like (k, 3), optional
        World points the centerline passes near, in order from ``start`` to ``end``
        (for a long or tortuous vessel, or to choose a branch).

    Returns
    -------
    MarkerCurve
        From ``start`` towards ``end``, on the lumen's centre.

    Raises
    ------
    ValueError
        A point outside the volume or in the background, two consecutive points closer
        than a voxel, no path through the vessel between them, a region above the memory
        budget, a non-scalar volume.
    ImportError
        scikit-image missing (install ``napari-curved-sections[vessel]``).

    Examples
    --------
    >>> import numpy as np
    >>> zz, yy, xx = np.mgrid[:24, :24, :40]
    >>> tube = ((zz - 12.0) ** 2 + (yy - 12.0) ** 2 <= 16).astype(np.float32)
    >>> c = centerline_between(tube, (12.0, 12.0, 4.0), (12.0, 12.0, 35.0))
    >>> bool(np.abs(c.points[:, :2] - 12.0).max() < 0.3)
    True
    """
    try:
        import skimage.graph  # noqa: F401
    except ImportError as exc:
        raise ImportError(
            "centerline_between needs scikit-image: pip install 'napari-curved-sections[vessel]'"
        ) from exc
    arr = scalar_volume(volume)
    w2v = WorldToVoxel.from_layer(scale, translate, affine)
    voxel = w2v.voxel_edges()
    radius = None if radius is None else as_positive(radius, "radius")
    spacing = (
        _SPACING_VOXELS * float(voxel.max())
        if spacing is None
        else as_positive(spacing, "spacing")
    )
    points = [_world_point(start, "start")]
    names = ["start"]
    if waypoints is not None:
        wp = np.asarray(waypoints, dtype=np.float64).reshape(-1, 3) if len(waypoints) else []
        for i, p in enumerate(wp):
            points.append(_world_point(p, f"waypoints[{i}]"))
            names.append(f"waypoints[{i}]")
    points.append(_world_point(end, "end"))
    names.append("end")
    for p, name in zip(points, names, strict=True):
        _check_inside(w2v, arr.shape, p, name)
    pieces = []
    for (a, na), (b, nb) in zip(
        zip(points[:-1], names[:-1], strict=True),
        zip(points[1:], names[1:], strict=True),
        strict=True,
    ):
        chord = float(np.linalg.norm(b - a))
        if chord < float(voxel.min()):
            raise ValueError(
                f"{na} and {nb} are {chord:.3g} apart, less than a voxel: pick points farther "
                "apart along the vessel"
            )
        margin = max(10.0 * float(voxel.max()), 0.3 * chord, 4.0 * (radius or 0.0))
        region = read_region(
            arr,
            w2v,
            [a, b],
            margin,
            what=f"the centerline between {na} and {nb}",
            hint="add waypoints closer together along the vessel, or raise the memory budget",
        )
        q = _similarity(region, a, b, na, nb)
        idx = _minimal_path(region, q, a, b)
        _check_connected(region, q, idx, radius, na, nb)
        q = _lumen_component(q, idx)
        piece = _refine(region, q, region.to_world(idx), radius)
        pieces.append(piece if not pieces else piece[1:])
    path = np.concatenate(pieces)
    if len(path) < 2 or float(np.linalg.norm(path[-1] - path[0])) == 0.0:
        raise ValueError("the centerline is shorter than a voxel; pick points farther apart")
    return MarkerCurve(_smooth(path, spacing))
