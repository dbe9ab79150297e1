"""Lumen area and diameters along a curve, from a labels volume or a thresholded image.

Every ``step`` along the curve the section perpendicular to it (:mod:`.cross_section`) is
sampled trilinearly from the lumen's indicator (``labels == label`` as 0/1) or from the
image; the lumen is where that field is ``>= level`` (0.5 for labels: the iso-surface half
way between inside and outside voxel centres; ``threshold`` for an image). Of its connected
pieces in the section, the one holding the curve point (else the nearest) is measured:

* ``area`` = pixel count · pixel_size² (world units²),
* ``d_min``, ``d_max`` = minimum and maximum caliper (Feret) diameters of its boundary,
  located to sub-pixel precision by linear interpolation of the field along rows and
  columns (rotating calipers on the convex hull),
* ``offset`` = distance of its centroid from the curve.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import ndimage as ndi

from .._budget import check_output_size
from .._validation import as_finite, as_positive
from ..geometry.arclength import check_curve
from ..geometry.frames import FRAME_ROW_BYTES, frames_of
from ..sampling.sampler import VolumeSampler
from ..sampling.transforms import WorldToVoxel
from .cross_section import section_grid, section_points

# Section side without ``size``: this many voxels, doubled while the lumen touches the edge.
_START_VOXELS = 24
_GROWTHS = 4
# Section pixels sampled per call (bounds the memory of one batch of sections).
_BATCH_PIXELS = 1 << 22


def _indicator(labels, label):
    """The lumen's 0/1 field, lazy for dask/zarr volumes."""
    import dask.array as da

    if isinstance(labels, np.ndarray):
        return labels == label
    if isinstance(labels, da.Array):
        return labels == label
    if hasattr(labels, "chunks") and hasattr(labels, "shape"):
        return da.from_array(labels, chunks=labels.chunks) == label
    return np.asarray(labels) == label


def _absent(labels, label) -> str:
    sample = np.unique(np.asarray(labels))
    shown = ", ".join(str(v) for v in sample[:10]) + (" …" if len(sample) > 10 else "")
    return (
        f"label {label!r} does not occur in labels (values present: {shown}); pass one of "
        "those labels"
    )


def _crossings(field, comp, level):
    """Sub-pixel crossings of ``field == level`` between ``comp`` and the next row out."""
    f0, f1, c0, c1 = field[:-1], field[1:], comp[:-1], comp[1:]
    i, j = np.nonzero(c0 & ~c1 & (f1 < level))
    down = i + (f0[i, j] - level) / (f0[i, j] - f1[i, j])
    i2, j2 = np.nonzero(c1 & ~c0 & (f0 < level))
    up = i2 + 1 - (f1[i2, j2] - level) / (f1[i2, j2] - f0[i2, j2])
    return np.concatenate([np.stack([down, j], 1), np.stack([up, j2], 1)]).astype(float)


def _boundary(field, comp, level):
    """The boundary of ``comp`` to sub-pixel precision, ``(P, 2)`` pixel units."""
    rows = _crossings(field, comp, level)
    cols = _crossings(field.T, comp.T, level)[:, ::-1]
    # a piece cut by the image border ends there
    edge = np.zeros_like(comp)
    edge[[0, -1], :] = True
    edge[:, [0, -1]] = True
    return np.concatenate([rows, cols, np.argwhere(comp & edge).astype(float)])


def _calipers(pts) -> tuple[float, float]:
    """Minimum and maximum caliper widths of a 2D point set (pixel units)."""
    from scipy.spatial import ConvexHull, QhullError

    if len(pts) < 2:
        return 0.0, 0.0
    try:
        hull = pts[ConvexHull(pts).vertices]
    except (QhullError, ValueError):  # collinear: a segment
        d = pts - pts.mean(axis=0)
        ext = np.ptp(d @ np.linalg.svd(d, full_matrices=False)[2][0])
        return 0.0, float(ext)
    diff = hull[:, None, :] - hull[None, :, :]
    d_max = float(np.sqrt((diff**2).sum(axis=-1).max()))
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    proj = hull @ normals.T  # (vertices, edges)
    d_min = float((proj.max(axis=0) - proj.min(axis=0)).min())
    return d_min, d_max


def _measure(field, level, px):
    """``(area, d_min, d_max, centroid (2,), touches_border)`` of the central piece."""
    inside = field >= level
    lab, count = ndi.label(inside)
    if count == 0:
        return 0.0, 0.0, 0.0, None, False
    n = field.shape[0]
    centre = (n - 1) // 2  # n is odd: the curve is the centre pixel
    k = lab[centre, centre]
    if k == 0:
        idx = np.argwhere(inside)
        near = idx[np.argmin(((idx - centre) ** 2).sum(axis=1))]
        k = lab[near[0], near[1]]
    comp = lab == k
    idx = np.argwhere(comp)
    touches = bool(comp[[0, -1], :].any() or comp[:, [0, -1]].any())
    d_min, d_max = _calipers(_boundary(field, comp, level))
    centroid = (idx.mean(axis=0) - centre) * px
    return float(len(idx)) * px * px, d_min * px, d_max * px, centroid, touches


#: Most sections one profile measures (each is a small image measured in Python): a
#: finer step would run for hours.
MAX_SECTIONS = 100_000


def check_sections(length: float, step: float) -> None:
    """Refuse a ``step`` giving more than :data:`MAX_SECTIONS` sections (hours of
    measuring), naming a ``step`` that fits."""
    count = float(length) / float(step) + 1.0
    if count > MAX_SECTIONS:
        fit = float(length) / (MAX_SECTIONS - 1)
        raise ValueError(
            f"step={step:g} gives {count:.3g} sections along the {length:g}-unit curve, more "
            f"than {MAX_SECTIONS}; use step >= {fit:.3g}"
        )


def lumen_profile(
    curve,
    labels,
    label=1,
    *,
    step,
    size=None,
    scale=None,
    translate=None,
    affine=None,
    pixel_size=None,
    threshold=None,
    up=None,
    memory_budget=None,
) -> dict:
    """Lumen area and caliper diameters every ``step`` along a curve.

    Parameters
    ----------
    curve : MarkerCurve
        The centerline (world ``(z, y, x)``).
    labels : array
        Labels volume (numpy/dask/zarr ``(Z, Y, X)`` integers), or an image when
        ``threshold`` is given.
    label : int
        The lumen's label (ignored with ``threshold``).
    step : float
        Spacing of the sections along the curve, world units (sections at ``0, step, …``
        up to ``curve.length``).
    size : float, optional
        Side of the square sections, world units. Default: 24 voxels, doubled (up to 4
        times) at the sections where the lumen reaches the edge.
    scale, translate, affine
        The layer's world transform.
    pixel_size : float, optional
        Section pixel, world units; default half the smallest voxel edge.
    threshold : float, optional
        Measure ``labels >= threshold`` of an image (trilinear) instead of a label.
    up : array_like (3,), optional
        Start normal of the frames (orients nothing measured here; kept for consistency).
    memory_budget : int, optional
        Bytes of volume chunks held at once.

    Returns
    -------
    dict of str to ndarray, each shape (K,)
        ``s`` (arc lengths), ``area`` (world units²), ``d_min``, ``d_max`` (world units),
        ``offset`` (centroid distance from the curve), ``found`` (bool: the section cuts
        the lumen; area and diameters are 0 and offset NaN where False), ``clipped``
        (bool: the lumen still reaches the section's edge, so it is cut off: values are
        lower bounds).

    Raises
    ------
    ValueError
        ``label`` absent from ``labels`` (or from every section of a lazy volume), bad
        ``step``, ``size``, ``pixel_size`` or transforms.

    Warns
    -----
    UserWarning
        When some sections are clipped by the section edge (pass a larger ``size``).
    """
    curve = check_curve(curve)
    step = as_positive(step, "step")
    w2v = WorldToVoxel.from_layer(scale, translate, affine)
    voxel = w2v.voxel_edges()
    px = 0.5 * float(voxel.min()) if pixel_size is None else as_positive(pixel_size, "pixel_size")
    if threshold is None:
        if isinstance(labels, np.ndarray) and not np.any(labels == label):
            raise ValueError(_absent(labels, label))
        field_volume, level = _indicator(labels, label), 0.5
    else:
        field_volume, level = labels, as_finite(threshold, "threshold")
    smp = VolumeSampler(
        field_volume,
        pixel_size=px,
        scale=scale,
        translate=translate,
        affine=affine,
        order=1,
        fill_value=0.0 if threshold is None else -math.inf,
        memory_budget=memory_budget,
    )
    if smp.volume.channels is not None:
        raise ValueError("labels must be a 3D (z, y, x) volume, not multichannel")
    fixed = size is not None
    side = as_positive(size, "size") if fixed else _START_VOXELS * float(voxel.max())
    check_sections(curve.length, step)
    # one frame and seven results per section, before any is allocated
    n_sections = math.floor(min(curve.length / step, 2.0**62)) + 1
    check_output_size(
        n_sections * (FRAME_ROW_BYTES + 7 * 8), "step", step, "the lumen profile",
        exponent=-1, budget=smp.limit,
    )  # fmt: skip
    s = np.arange(0.0, curve.length + 1e-9 * max(curve.length, 1.0), step)
    frames = frames_of(curve, up)
    x, _, n, b, _ = frames.at(np.clip(s, 0.0, curve.length))
    k = len(s)
    out = {
        "s": s,
        "area": np.zeros(k),
        "d_min": np.zeros(k),
        "d_max": np.zeros(k),
        "offset": np.full(k, np.nan),
        "found": np.zeros(k, bool),
        "clipped": np.zeros(k, bool),
    }
    todo = np.arange(k)
    for growth in range(1 if fixed else _GROWTHS + 1):
        offsets = section_grid(side * 2**growth, px)
        per = _BATCH_PIXELS // len(offsets) ** 2 or 1
        redo = []
        for lo in range(0, len(todo), per):
            idx = todo[lo : lo + per]
            field, _, _ = smp.sample(section_points(x[idx], n[idx], b[idx], offsets), None)
            for j, i in enumerate(idx):
                area, d_min, d_max, cen, touches = _measure(field[j], level, px)
                if cen is None:
                    continue
                out["found"][i] = True
                out["area"][i], out["d_min"][i], out["d_max"][i] = area, d_min, d_max
                out["offset"][i] = float(np.hypot(*cen))
                out["clipped"][i] = touches
                if touches:
                    redo.append(i)
        todo = np.asarray(redo, dtype=np.int64)
        if not len(todo):
            break
    if not out["found"].any():
        what = f"label {label!r}" if threshold is None else f"values >= {threshold:g}"
        raise ValueError(
            f"{what} occur(s) in none of the {k} sections along the curve; check label, the "
            "layer transforms (scale/translate) and that the curve runs through the lumen"
        )
    if out["clipped"].any():
        warnings.warn(
            f"{int(out['clipped'].sum())} of {k} sections: the lumen reaches the section edge "
            "(values are lower bounds, flagged in 'clipped'); pass a larger size",
            UserWarning,
            stacklevel=2,
        )
    return out
