"""The lumen around a centerline, segmented from the image (methods §9.4).

The threshold, when none is given, comes from the data along the curve:

1. ``μ``: the median intensity on the curve (samples every half voxel).
2. The median radial profile ``p(ρ)``: intensities on 16 rays perpendicular to the curve
   at sections every voxel, their median over rays and sections at each distance ``ρ``.
   Its far value ``p_far`` is the median of ``p`` over the last quarter of the rays'
   length (``max_radius``, default 15 voxels); the radius ``r`` is where ``p`` first
   crosses half way between ``μ`` and ``p_far``.
3. ``b``: the median of the intensities in the shell between ``2r`` and ``3r``.
4. The threshold is ``(μ + b) / 2``; the lumen is on ``μ``'s side of it (bright or dark).

The mask is the set of voxels on the lumen's side of the threshold, within ``max_radius``
(default ``3r``, bounding leaks into touching structures) of the curve, connected (26
neighbours) to the voxels the curve runs through. Only the box around the curve is read
and computed; for a dask or zarr volume the mask is a lazy dask array of the volume's
shape whose blocks outside the box are all False.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage as ndi

from .._validation import as_finite, as_positive
from ..geometry.arclength import check_curve
from ..sampling.transforms import WorldToVoxel
from ._region import orthonormal, read_region, resample, scalar_volume, tangents

_RAYS = 16
_FAR_VOXELS = 15.0
_SHELL = (2.0, 3.0)
_DEFAULT_RADII = 3.0


def _curve_samples(curve, step: float) -> np.ndarray:
    dense = curve(np.linspace(0.0, 1.0, max(64, int(np.ceil(curve.length / step)) * 4)))
    return resample(dense, step)


def _radial(region, pts, radius_max, step):
    """Intensities on rays ⟂ the curve: ``(sections, rays, radii)`` and the radii."""
    t = tangents(pts)
    n, b = orthonormal(t)
    ang = np.linspace(0.0, 2 * np.pi, _RAYS, endpoint=False)
    dirs = np.cos(ang)[None, :, None] * n[:, None, :] + np.sin(ang)[None, :, None] * b[:, None, :]
    rho = np.arange(0.0, radius_max + 0.5 * step, step)
    coords = pts[:, None, None, :] + rho[None, None, :, None] * dirs[:, :, None, :]
    return region.sample(region.data, coords, cval=np.nan), rho


def lumen_threshold(region, pts, step, far) -> tuple[float, float]:
    """``(threshold, radius)`` by the rule of the module docstring."""
    on = region.sample(region.data, pts, cval=np.nan)
    mu = float(np.nanmedian(on))
    vals, rho = _radial(region, pts, far, step)
    prof = np.nanmedian(vals, axis=(0, 1))
    p_far = float(np.nanmedian(prof[rho >= 0.75 * far]))
    half = 0.5 * (mu + p_far)
    sign = 1.0 if mu >= p_far else -1.0
    below = np.flatnonzero(sign * (prof - half) < 0)
    if not len(below) or abs(mu - p_far) <= 1e-12 * max(abs(mu), abs(p_far), 1.0):
        raise ValueError(
            f"the curve's intensity ({mu:.4g}) does not stand out from its surroundings "
            f"({p_far:.4g}) within max_radius={far:.3g}: the curve may not run in a lumen; "
            "pass threshold= or a larger max_radius"
        )
    i = int(below[0])
    if i == 0:
        radius = 0.5 * step
    else:  # linear interpolation of the crossing
        f0, f1 = prof[i - 1], prof[i]
        radius = float(rho[i - 1] + (half - f0) / (f1 - f0) * (rho[i] - rho[i - 1]))
    lo, hi = _SHELL[0] * radius, _SHELL[1] * radius
    if hi > far:  # the shell lies beyond the rays: sample further out
        vals, rho = _radial(region, pts, hi, step)
    shell = vals[:, :, (rho >= lo) & (rho <= hi)]
    b = float(np.nanmedian(shell)) if np.isfinite(shell).any() else p_far
    return 0.5 * (mu + b), radius


def segment_lumen(
    curve,
    volume,
    *,
    scale=None,
    affine=None,
    max_radius=None,
    threshold=None,
    translate=None,
):
    """A boolean mask of the vessel lumen connected to a centerline.

    Parameters
    ----------
    curve : MarkerCurve
        The centerline (world ``(z, y, x)``), e.g. from :func:`centerline_between`.
    volume : array
        Scalar volume ``(Z, Y, X)`` (numpy, dask or zarr).
    scale, affine, translate
        The image layer's world transform (napari semantics).
    max_radius : float, optional
        Largest distance from the curve kept, world units; default 3 × the radius
        estimated from the data.
    threshold : float, optional
        Intensity separating lumen and background; default from the data (module
        docstring). The lumen is on the curve's side of it.

    Returns
    -------
    mask : ndarray or dask.array.Array of bool, the volume's shape
        numpy for a numpy volume; a lazy dask array for a dask or zarr one.
        ``lumen_profile(curve, mask, 1, step=..., scale=...)`` measures it.

    Raises
    ------
    ValueError
        A curve shorter than a voxel or outside the volume, no lumen standing out along
        it, bad ``max_radius`` / ``threshold``, a region above the memory budget.
    """
    curve = check_curve(curve)
    arr = scalar_volume(volume)
    w2v = WorldToVoxel.from_layer(scale, translate, affine)
    voxel = w2v.voxel_edges()
    step = 0.5 * float(voxel.min())
    if curve.length < float(voxel.min()):
        raise ValueError(
            f"the curve is {curve.length:.3g} long, shorter than a voxel "
            f"({float(voxel.min()):.3g}): draw or compute a longer centerline"
        )
    if max_radius is not None:
        max_radius = as_positive(max_radius, "max_radius")
    far = max_radius if max_radius is not None else _FAR_VOXELS * float(voxel.max())
    pts = _curve_samples(curve, step)
    vox = w2v(pts)
    inside = np.all((vox >= -0.5) & (vox <= np.asarray(arr.shape) - 0.5), axis=1)
    if not inside.any():
        raise ValueError(
            "the curve lies outside the volume; check the layer's scale and translate"
        )
    if threshold is not None:
        level = as_finite(threshold, "threshold")
    region = None
    for _attempt in range(3):
        region = read_region(
            arr,
            w2v,
            pts[inside],
            far + float(voxel.max()),
            what="the lumen segmentation",
            hint="pass a smaller max_radius, or raise the memory budget",
        )
        if threshold is not None:
            keep = far
            break
        every = max(1, int(2 * voxel.max() / step))  # sections about every 2 voxels
        level, radius = lumen_threshold(region, pts[inside][::every], step, far)
        keep = max_radius if max_radius is not None else _DEFAULT_RADII * radius
        if max_radius is not None or _SHELL[1] * radius <= far:
            break
        far = 4.0 * radius  # a wide vessel: its shell lies beyond the rays, look further
    on = region.sample(region.data, pts[inside], cval=np.nan)
    sign = 1.0 if float(np.nanmedian(on)) >= level else -1.0
    data = region.data
    lumen = sign * (data - level) >= 0
    # within ``keep`` of the curve: the distance to the voxels the curve runs through
    seeds = np.rint(region.to_box(pts[inside])).astype(np.int64)
    seeds = seeds[np.all((seeds >= 0) & (seeds < np.asarray(data.shape)), axis=1)]
    on_curve = np.ones(data.shape, bool)
    on_curve[tuple(seeds.T)] = False
    dist = ndi.distance_transform_edt(on_curve, sampling=voxel)
    lumen &= dist <= keep
    del dist, on_curve
    lab, _ = ndi.label(lumen, structure=np.ones((3, 3, 3), bool))
    hit = np.unique(lab[tuple(seeds.T)])
    hit = hit[hit > 0]
    if not len(hit):
        raise ValueError(
            f"no voxel along the curve is on the lumen's side of the threshold {level:.4g}; "
            "pass a threshold that separates the lumen, or check the curve runs in it"
        )
    crop = np.isin(lab, hit)
    return _place(crop, region.lo, arr)


def _place(crop: np.ndarray, lo: np.ndarray, arr):
    """The crop mask in a mask of ``arr``'s shape (numpy, or a lazy dask array)."""
    shape = tuple(int(n) for n in arr.shape[:3])
    hi = lo + np.asarray(crop.shape)
    if isinstance(arr, np.ndarray):
        out = np.zeros(shape, bool)
        out[tuple(slice(int(a), int(b)) for a, b in zip(lo, hi, strict=True))] = crop
        return out
    import dask.array as da

    chunks = getattr(arr, "chunks", None)
    chunks = da.core.normalize_chunks(chunks[:3] if chunks else "auto", shape, dtype=bool)

    def block(block_info=None):
        info = block_info[None]
        (z0, z1), (y0, y1), (x0, x1) = info["array-location"]
        out = np.zeros((z1 - z0, y1 - y0, x1 - x0), bool)
        a = np.maximum([z0, y0, x0], lo)
        b = np.minimum([z1, y1, x1], hi)
        if np.all(b > a):
            dst = tuple(
                slice(int(p - q), int(r - q)) for p, r, q in zip(a, b, (z0, y0, x0), strict=True)
            )
            src = tuple(slice(int(p - q), int(r - q)) for p, r, q in zip(a, b, lo, strict=True))
            out[dst] = crop[src]
        return out

    return da.map_blocks(block, chunks=chunks, dtype=bool, meta=np.zeros((0, 0, 0), bool))
