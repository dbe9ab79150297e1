"""Height-field surfaces: a sheet seen along one axis, from labels or the image (methods §10.1).

A sheet seen along ``axis`` (z for an epithelium imaged from above) is, per column of the two
other (lateral) axes, one position along ``axis``. The surface is then the graph
``(u, v) ↦ h(u, v)`` placed in the volume: parameters ``u, v`` are the lateral world
coordinates before the layer's affine (``index * scale + translate`` of the first and second
lateral axis in (z, y, x) order), ``h`` the world coordinate along ``axis``, and the point
``(h, u, v)`` in axis order is mapped through the affine. It is an ordinary
:class:`~.surface.Surface`: derivatives are analytic (a bicubic spline), every flattening,
texture, distortion, measurement and export applies.

Heights per column:

* from labels (:func:`height_field_from_labels`): the label's indicator along the column,
  smoothed by a Gaussian of ``σ = 1`` voxel, crosses 0.5 — on a clean step exactly at the
  boundary between the last outside and the first inside voxel, sub-voxel on ragged ones;
  an isolated stray voxel (peak 0.40) never crosses. Of several crossings the first seen
  from ``side`` is kept. A sheet one voxel thin (no smoothed crossing) falls back to the
  first labelled voxel ∓ half a voxel. A column without the label, or labelled from the
  volume's edge on, is a hole;
* from the image (:func:`height_field_from_image`): the column smoothed along the axis
  (``σ = 1`` voxel); ``method="max"`` takes its maximum, ``"mincost"`` the minimum-cost surface
  with a bounded slope (Li, Wu, Chen & Sonka 2006, a minimum closed set by one max-flow);
  the position is the centroid of the peak's part above half its height (the middle of a
  thick sheet, sub-voxel). A column whose peak does not stand out of its median by
  :data:`STANDS_OUT` noise deviations (robust: the median absolute first difference,
  pooled over a tile, scaled to the smoothed profile), or that has fewer than
  :data:`MIN_NEIGHBOURS` such columns around it, is a hole.

Fit: heights are median-filtered over 3 × 3 valid columns (image only), then smoothed by a
normalized Gaussian (holes carry no weight) of ``smoothing`` world units, then interpolated
by a bicubic B-spline (the smoothing-then-interpolating form of a smoothing spline). Holes
stay holes: :meth:`HeightFieldSurface.mask` is False there; flattenings drop the faces and
flat images mask the pixels over them (the spline bridges them only so that the surface is
one smooth piece, nothing over a hole is shown).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .._validation import as_finite
from . import _hf_kernels as _hk
from .surface import Surface

#: Gaussian σ (voxels) of the smoothing along the axis, and its radius (truncate 4 σ).
AXIS_SIGMA = 1.0
_RADIUS = 4
#: A column's smoothed peak must exceed its median by this many noise deviations.
STANDS_OUT = 6.5
#: A sheet column needs at least this many sheet columns among its 8 neighbours.
MIN_NEIGHBOURS = 3
#: Steepest slope the minimum-cost surface may take, world units per world unit.
MAX_SLOPE = 2.0
#: Largest cost volume (voxels) the minimum-cost surface is solved on in one max-flow.
MINCOST_MAX_VOXELS = 4_000_000
#: Normalized-convolution weight below which a smoothed height counts as unsupported.
_MIN_WEIGHT = 1e-3
#: Pad (grid nodes) of the odd reflection that keeps the spline's slope at the edges.
_PAD = 8

_SIDES = ("low", "high")
_METHODS = ("max", "mincost")


@dataclass(frozen=True)
class _Placement:
    """Data → world of the height field: axis, positive scale, translate and affine."""

    axis: int
    scale: np.ndarray
    translate: np.ndarray
    linear: np.ndarray | None
    offset: np.ndarray

    @property
    def lateral(self) -> tuple[int, int]:
        return tuple(d for d in range(3) if d != self.axis)


def _placement(axis, scale, translate, affine) -> _Placement:
    from ..sampling.transforms import WorldToVoxel

    if axis not in (0, 1, 2) or isinstance(axis, bool):
        raise ValueError(f"axis must be 0, 1 or 2 (z, y or x), got {axis!r}")
    w2v = WorldToVoxel.from_layer(scale, translate, affine)
    if np.any(w2v.scale < 0):
        raise ValueError(
            f"scale must be positive for a height field, got {w2v.scale.tolist()}; flip the "
            "array (e.g. volume[::-1]) instead of using a negative scale"
        )
    linear = None if w2v.linear_inv is None else np.linalg.inv(w2v.linear_inv)
    return _Placement(int(axis), w2v.scale.copy(), w2v.translate.copy(), linear, w2v.offset.copy())


class HeightFieldSurface(Surface):
    """A sheet ``h(u, v)`` along ``axis`` over a grid of columns (methods §10.1).

    Parameters
    ----------
    heights : array_like, shape (n1, n2)
        Per column, the sheet's position along ``axis`` in voxel index units (fractional);
        NaN marks a hole. Rows follow the first lateral axis, columns the second.
    axis : {0, 1, 2}, default 0
        The axis the sheet is seen along (0 = z).
    scale, translate, affine : optional
        The napari layer's data → world transform (positive ``scale``).
    smoothing : float, optional
        Gaussian σ of the height smoothing, world units (0: interpolate the heights as
        they are). Default: one voxel along ``axis`` (the height quantization).
    source : dict, optional
        How it was made (kept for sessions: the function and its parameters).

    Attributes
    ----------
    heights : ndarray (n1, n2)
        The raw heights (voxel units, NaN = hole), read-only.
    valid : ndarray of bool (n1, n2)
        Columns backed by data.
    smoothed : ndarray (n1, n2)
        The heights the spline interpolates (voxel units; filled over holes).
    n_holes : int
        Columns without data.

    Examples
    --------
    >>> h = np.fromfunction(lambda i, j: 5 + 0.1 * i, (10, 12))
    >>> s = HeightFieldSurface(h, scale=(2.0, 1.0, 1.0), smoothing=0)
    >>> s.u_range, s.v_range
    ((0.0, 9.0), (0.0, 11.0))
    >>> [round(float(c), 6) for c in s(3.0, 4.0)]
    [10.6, 3.0, 4.0]
    """

    def __init__(
        self,
        heights,
        *,
        axis=0,
        scale=None,
        translate=None,
        affine=None,
        smoothing=None,
        source=None,
    ):
        h = np.array(heights, dtype=np.float64)
        if h.ndim != 2:
            raise ValueError(f"heights must be a 2D (n1, n2) grid, got shape {h.shape}")
        if min(h.shape) < 2:
            raise ValueError(
                f"heights needs at least 2 columns along each lateral axis, got {h.shape}"
            )
        if np.isinf(h).any():
            raise ValueError("heights contains inf; mark holes with NaN")
        self.place = _placement(axis, scale, translate, affine)
        self.axis = self.place.axis
        valid = np.isfinite(h)
        if not valid.any():
            raise ValueError("heights has no valid column (all NaN): there is no surface")
        s = self.place.scale
        la, lb = self.place.lateral
        if smoothing is None:
            smoothing = float(s[self.axis])
        self.smoothing = float(as_finite(smoothing, "smoothing"))
        if self.smoothing < 0:
            raise ValueError(f"smoothing must be >= 0 world units, got {smoothing!r}")
        self.heights, self.valid = h, valid
        h.setflags(write=False)
        valid.setflags(write=False)
        self.n_holes = int((~valid).sum())
        self.source = dict(source or {})
        sm = _smooth(h, valid, (self.smoothing / s[la], self.smoothing / s[lb]))
        sm.setflags(write=False)
        self.smoothed = sm
        self._coef = _spline_coefficients(s[self.axis] * sm + self.place.translate[self.axis])
        t = self.place.translate
        self._origin = np.array([t[la], t[lb]])
        self._step = np.array([s[la], s[lb]])
        n1, n2 = h.shape
        self.u_range = (float(t[la]), float(t[la] + s[la] * (n1 - 1)))
        self.v_range = (float(t[lb]), float(t[lb] + s[lb] * (n2 - 1)))

    # ---- the surface protocol ----------------------------------------------------------
    masked = True

    def mask(self, u, v) -> np.ndarray:
        """True where ``(u, v)`` lies in a column backed by data (its nearest column)."""
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        n1, n2 = self.valid.shape
        i = np.clip(np.rint((u - self._origin[0]) / self._step[0]), 0, n1 - 1)
        j = np.clip(np.rint((v - self._origin[1]) / self._step[1]), 0, n2 - 1)
        ok = np.isfinite(i) & np.isfinite(j)
        out = np.zeros(u.shape, dtype=bool)
        out[ok] = self.valid[i[ok].astype(np.int64), j[ok].astype(np.int64)]
        return out

    def data_centre(self) -> tuple[float, float]:
        """``(u, v)`` of the valid column nearest the centre of the parameter rectangle."""
        n1, n2 = self.valid.shape
        i, j = np.nonzero(self.valid)
        d = ((i - 0.5 * (n1 - 1)) * self._step[0]) ** 2 + (
            (j - 0.5 * (n2 - 1)) * self._step[1]
        ) ** 2
        k = int(np.argmin(d))
        return (
            float(self._origin[0] + i[k] * self._step[0]),
            float(self._origin[1] + j[k] * self._step[1]),
        )

    def height(self, u, v, du: int = 0, dv: int = 0) -> np.ndarray:
        """World height along ``axis`` (before the affine) and its derivatives."""
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        x = (u - self._origin[0]) / self._step[0]
        y = (v - self._origin[1]) / self._step[1]
        out = _bspline_eval(self._coef, x.ravel(), y.ravel(), [(du, dv)])[0]
        return out.reshape(u.shape) / (self._step[0] ** du * self._step[1] ** dv)

    def _evaluate(self, u, v, order):
        u, v = np.broadcast_arrays(u, v)
        shape = u.shape
        x = ((u - self._origin[0]) / self._step[0]).ravel()
        y = ((v - self._origin[1]) / self._step[1]).ravel()
        ders = [(0, 0)] if order == 0 else [(0, 0), (1, 0), (0, 1)]
        if order == 2:
            ders += [(2, 0), (1, 1), (0, 2)]
        vals = _bspline_eval(self._coef, x, y, ders)
        su, sv = self._step
        ax, (la, lb) = self.axis, self.place.lateral
        n = x.size
        out = []
        for (du, dv), hv in zip(ders, vals, strict=True):
            q = np.zeros((n, 3))
            q[:, ax] = hv / (su**du * sv**dv)
            if (du, dv) == (0, 0):
                q[:, la], q[:, lb] = u.ravel(), v.ravel()
            elif (du, dv) == (1, 0):
                q[:, la] = 1.0
            elif (du, dv) == (0, 1):
                q[:, lb] = 1.0
            if self.place.linear is not None:
                q = q @ self.place.linear.T
                if (du, dv) == (0, 0):
                    q += self.place.offset
            out.append(q.reshape(shape + (3,)))
        return out


# ---- smoothing and the spline ------------------------------------------------------------
def _smooth(h, valid, sigma_px) -> np.ndarray:
    """Normalized Gaussian smoothing of the valid heights; unsupported nodes take the
    nearest supported value (so the spline is defined everywhere, holes stay masked)."""
    w = valid.astype(np.float64)
    data = np.where(valid, h, 0.0)
    if max(sigma_px) > 0:
        num = ndimage.gaussian_filter(data, sigma_px, mode="nearest")
        den = ndimage.gaussian_filter(w, sigma_px, mode="nearest")
        ok = den > _MIN_WEIGHT
        out = np.where(ok, num / np.where(ok, den, 1.0), 0.0)
    else:
        out, ok = data, valid
    if not ok.all():
        _, idx = ndimage.distance_transform_edt(~ok, return_indices=True)
        out = out[idx[0], idx[1]]
    return out


def _spline_coefficients(z: np.ndarray) -> np.ndarray:
    """Cubic B-spline coefficients interpolating ``z`` at the grid nodes, padded by
    ``_PAD + 2`` (an odd reflection beyond the edges keeps their slope)."""
    ext = np.pad(z, _PAD, mode="reflect", reflect_type="odd")
    coef = ndimage.spline_filter(ext, order=3, mode="mirror")
    return np.pad(coef, 2, mode="edge")


def _basis(t: np.ndarray, d: int) -> np.ndarray:
    """Uniform cubic B-spline basis (4, N) at ``t`` ∈ [0, 1), derivative order ``d``."""
    if d == 0:
        s = 1.0 - t
        return (
            np.stack([s**3, 3 * t**3 - 6 * t**2 + 4, -3 * t**3 + 3 * t**2 + 3 * t + 1, t**3]) / 6
        )
    if d == 1:
        return np.stack([-((1.0 - t) ** 2), 3 * t**2 - 4 * t, -3 * t**2 + 2 * t + 1, t**2]) / 2
    return np.stack([1.0 - t, 3 * t - 2, -3 * t + 1, t])


def _bspline_eval(coef, x, y, ders) -> list[np.ndarray]:
    """Values of the padded spline at grid positions ``(x, y)`` (N,), per ``(dx, dy)``."""
    off = _PAD + 2
    n1, n2 = coef.shape[0] - 2 * off, coef.shape[1] - 2 * off
    x = np.clip(x, 0.0, n1 - 1.0)
    y = np.clip(y, 0.0, n2 - 1.0)
    i = np.minimum(np.floor(x), n1 - 2).astype(np.int64)
    j = np.minimum(np.floor(y), n2 - 2).astype(np.int64)
    tx, ty = x - i, y - j
    # the 4 × 4 coefficients around each point: (4, 4, N)
    rows = (i + off - 1)[None, :] + np.arange(4)[:, None]
    cols = (j + off - 1)[None, :] + np.arange(4)[:, None]
    c = coef[rows[:, None, :], cols[None, :, :]]
    bx = {d: _basis(tx, d) for d in {dx for dx, _ in ders}}
    by = {d: _basis(ty, d) for d in {dy for _, dy in ders}}
    return [np.einsum("kn,ln,kln->n", bx[dx], by[dy], c) for dx, dy in ders]


# ---- heights from labels ------------------------------------------------------------------
def height_field_from_labels(
    labels,
    label,
    *,
    axis=0,
    side="low",
    scale=None,
    affine=None,
    smoothing=None,
    translate=None,
) -> HeightFieldSurface:
    """The boundary of one label seen along ``axis``, as a height-field surface (methods §10.1).

    Parameters
    ----------
    labels : ndarray, dask array or zarr-like, shape (Z, Y, X), integer or bool
        Chunked arrays are read tile by tile from the ``side`` end along ``axis``, and a
        tile stops once each of its columns has crossed into the label: chunks beyond the
        boundary are never read.
    label : int
        The label value whose boundary is wanted.
    axis : {0, 1, 2}, default 0
        The axis the sheet is seen along.
    side : {"low", "high"}, default "low"
        Which boundary: the label entered from index 0 upward (``"low"``) or from the last
        index downward (``"high"``). Of several crossings in one column, the first seen
        from that side.
    scale, affine, translate : optional
        The layer's data → world transform (napari convention, positive ``scale``).
    smoothing : float, optional
        Gaussian σ of the height smoothing, world units; default one voxel along ``axis``.

    Returns
    -------
    HeightFieldSurface
        ``source`` holds ``{"kind": "labels", "label", "axis", "side", "smoothing"}`` and
        ``info`` the read statistics (``chunks``, ``bytes``) and ``n_thin`` (columns that
        used the one-voxel fallback).

    Raises
    ------
    ValueError
        ``label`` absent from ``labels`` (on the chosen side of every column), a bad
        ``axis``/``side``, a non-integer volume.

    Examples
    --------
    >>> z = np.arange(20)[:, None, None]
    >>> lab = np.broadcast_to((z >= 7).astype(np.uint8), (20, 6, 8))
    >>> s = height_field_from_labels(lab, 1, scale=(0.5, 1, 1))
    >>> round(float(s(2.0, 3.0)[0]), 6)  # between voxels 6 and 7: 6.5 * 0.5
    3.25
    """
    from ..sampling.columns import ColumnReader

    if side not in _SIDES:
        raise ValueError(f'side must be "low" or "high", got {side!r}')
    lab = _as_label(label)
    place = _placement(axis, scale, translate, affine)  # validated before any read
    reader = ColumnReader(labels, place.axis, "labels")
    dt = reader.vol.dtype
    if not (np.issubdtype(dt, np.integer) or dt == np.bool_):
        raise ValueError(f"labels must be an integer (or bool) label volume, got dtype {dt}")
    n_axis = reader.shape[place.axis]
    la, lb = place.lateral
    heights = np.full((reader.shape[la], reader.shape[lb]), np.nan)
    seen = np.zeros(heights.shape, dtype=bool)
    n_thin = 0
    for tile in reader.tiles():
        sa, sb = reader.tile_slices(tile)
        t_h, t_seen, thin = _label_tile(reader, tile, lab, side, n_axis)
        heights[sa, sb], seen[sa, sb] = t_h, t_seen
        n_thin += thin
    if not seen.any():
        raise ValueError(
            f"label {lab} does not occur in labels (no column contains it); pick a label "
            "that is present"
        )
    if not np.isfinite(heights).any():
        raise ValueError(
            f"label {lab} is never entered from the {side} side along axis {place.axis}: it "
            f"touches the volume's edge in every column; use side="
            f"{'high' if side == 'low' else 'low'!r} or another axis"
        )
    surf = HeightFieldSurface(
        heights,
        axis=place.axis,
        scale=scale,
        translate=translate,
        affine=affine,
        smoothing=smoothing,
        source={
            "kind": "labels",
            "label": lab,
            "axis": place.axis,
            "side": side,
            "smoothing": smoothing,
        },
    )
    surf.info = {"chunks": reader.stats.chunks, "bytes": reader.stats.bytes, "n_thin": n_thin}
    return surf


def _as_label(label) -> int:
    if isinstance(label, (bool, np.bool_)):
        return int(label)
    if isinstance(label, (int, np.integer)):
        return int(label)
    if isinstance(label, float) and float(label).is_integer():
        return int(label)
    raise ValueError(f"label must be an integer label value, got {label!r}")


def _label_tile(reader, tile, label, side, n_axis):
    """Crossings of one tile: ``(heights (t1, t2) voxel units, seen, n_thin)``.

    Chunks are read from the ``side`` end until every column has met the label and the
    smoothing window past its first labelled voxel is in (or the column is read to the
    end), then the smoothed crossing is searched from there (``_hf_kernels.crossings``);
    columns where it is not found yet (a stray voxel far before the sheet, a sheet one
    voxel thin) are read to the end.
    """
    order = list(range(reader.n_axis_chunks))
    if side == "high":
        order.reverse()
    parts, read, first = [], 0, None
    for n_read, k in enumerate(order, start=1):
        block = reader.read(tile, [k]) == label
        if side == "high":
            block = block[::-1]
        parts.append(block)
        if first is None:
            first = np.full(block.shape[1:], -1, dtype=np.int64)
        new = (first < 0) & block.any(axis=0)
        if new.any():
            first[new] = read + np.argmax(block[:, new], axis=0)
        read += block.shape[0]
        if n_read < len(order) and (first >= 0).all():
            if int(first.max()) + _WINDOW + _RADIUS + 1 < read:  # the window is in
                break
    seen = first >= 0
    found, status = _crossings(parts, first, read == n_axis)
    if ((status == _hk.STATUS_NONE) & seen).any() and read < n_axis:
        # stray voxels before the boundary, or a thin sheet: the rest of the column
        rest = [reader.read(tile, [k]) == label for k in order[len(parts) :]]
        parts += [r[::-1] for r in rest] if side == "high" else rest
        found, status = _crossings(parts, first, True)
    done = status != _hk.STATUS_NONE
    thin = seen & ~done & (first > 0)  # one voxel thin: no smoothed crossing
    found[thin] = first[thin] - 0.5
    if side == "high":
        found = (n_axis - 1) - found
    return found, seen, int(thin.sum())


#: Voxels past a column's first labelled voxel read before its crossing is searched.
_WINDOW = 8


def _weights() -> np.ndarray:
    x = np.arange(-_RADIUS, _RADIUS + 1)
    g = np.exp(-0.5 * (x / AXIS_SIGMA) ** 2)
    return g / g.sum()


def _crossings(parts, first, complete):
    """``(crossing (t1, t2), status)`` of the indicator blocks read so far (see
    ``_hf_kernels.crossings``)."""
    stack = parts[0] if len(parts) == 1 else np.concatenate(parts)
    stack = np.ascontiguousarray(stack).view(np.uint8)
    out = np.empty(first.shape)
    status = np.empty(first.shape, dtype=np.int8)
    _hk.crossings(stack, np.ascontiguousarray(first), _weights(), bool(complete), out, status)
    return out, status


# ---- heights from the image ----------------------------------------------------------------
def height_field_from_image(
    volume,
    *,
    axis=0,
    scale=None,
    affine=None,
    smoothing=None,
    method="max",
    translate=None,
) -> HeightFieldSurface:
    """The middle of the brightest sheet along ``axis``, as a height-field surface (methods §10.1).

    Parameters
    ----------
    volume : ndarray, dask array or zarr-like, shape (Z, Y, X)
        Real-valued. Read tile by tile (whole columns along ``axis``), each chunk once.
    axis : {0, 1, 2}, default 0
    scale, affine, translate : optional
        The layer's data → world transform (positive ``scale``).
    smoothing : float, optional
        Gaussian σ of the height smoothing, world units; default one voxel along ``axis``.
    method : {"max", "mincost"}, default "max"
        ``"max"``: per column, the maximum of the axis-smoothed profile. ``"mincost"``: the
        surface of least total cost ``-intensity`` whose height changes by at most
        :data:`MAX_SLOPE` world units per world unit between neighbouring columns (solved
        exactly as a minimum closed set, one max-flow; volumes up to
        :data:`MINCOST_MAX_VOXELS` voxels).

    Returns
    -------
    HeightFieldSurface
        Columns where no sheet stands out (see :data:`STANDS_OUT`) are holes. ``source``
        holds ``{"kind": "image", "axis", "method", "smoothing"}``; ``info`` the read
        statistics and ``n_flat`` (columns masked as no sheet).

    Raises
    ------
    ValueError
        A bad ``axis``/``method``, a complex or non-numeric volume, no column with a sheet,
        or (``"mincost"``) a volume too large for one max-flow.
    """
    from ..sampling.columns import ColumnReader

    if method not in _METHODS:
        raise ValueError(f'method must be "max" or "mincost", got {method!r}')
    place = _placement(axis, scale, translate, affine)
    reader = ColumnReader(volume, place.axis, "volume")
    n_axis = reader.shape[place.axis]
    la, lb = place.lateral
    shape2 = (reader.shape[la], reader.shape[lb])
    if method == "mincost":
        voxels = n_axis * shape2[0] * shape2[1]
        if voxels > MINCOST_MAX_VOXELS:
            raise ValueError(
                f'method="mincost" solves one max-flow over the whole volume; this one has '
                f"{voxels} voxels, more than {MINCOST_MAX_VOXELS}: crop the volume (or "
                'downsample it) or use method="max"'
            )
    heights = np.full(shape2, np.nan)
    med_all, noise_all = np.zeros(shape2), np.ones(shape2)
    smoothed = np.empty((n_axis, *shape2), np.float32) if method == "mincost" else None
    for tile in reader.tiles():
        sa, sb = reader.tile_slices(tile)
        block = reader.read(tile, range(reader.n_axis_chunks)).astype(np.float32)
        if not np.isfinite(block).all():  # NaN voxels: the column's median (no peak)
            block = np.where(np.isfinite(block), block, np.nan)
            fill = np.nan_to_num(np.nanmedian(block, axis=0))
            block = np.where(np.isfinite(block), block, fill[None])
        s = ndimage.gaussian_filter1d(block, AXIS_SIGMA, axis=0, mode="nearest")
        # the noise deviation pooled over the tile (one column's is itself too noisy)
        noise_all[sa, sb] = float(np.median(_noise(block))) * _smoothed_noise_factor()
        med_all[sa, sb] = np.median(s, axis=0)
        if smoothed is not None:
            smoothed[:, sa, sb] = s
            continue
        k = np.argmax(s, axis=0)
        heights[sa, sb] = _peak_centre(s, k, med_all[sa, sb])
        strength_tile = np.take_along_axis(s, k[None], 0)[0] - med_all[sa, sb]
        med_all[sa, sb] = strength_tile  # reused below as the peak prominence
    if smoothed is not None:
        k = _mincost(smoothed, place)
        prominence = np.take_along_axis(smoothed, k[None], 0)[0] - med_all
        heights = _peak_centre(smoothed, k, med_all)
    else:
        prominence = med_all
    strength = prominence / noise_all
    flat = ~(strength > STANDS_OUT)
    heights[flat] = np.nan
    isolated = np.isfinite(heights) & (_neighbours(np.isfinite(heights)) < MIN_NEIGHBOURS)
    heights[isolated] = np.nan
    flat |= isolated
    if not np.isfinite(heights).any():
        raise ValueError(
            "no sheet stands out of the noise in any column along axis "
            f"{place.axis} (peak - median < {STANDS_OUT:g} noise deviations everywhere); "
            "check the layer and the axis"
        )
    heights = _median3(heights)
    surf = HeightFieldSurface(
        heights,
        axis=place.axis,
        scale=scale,
        translate=translate,
        affine=affine,
        smoothing=smoothing,
        source={"kind": "image", "axis": place.axis, "method": method, "smoothing": smoothing},
    )
    surf.info = {
        "chunks": reader.stats.chunks,
        "bytes": reader.stats.bytes,
        "n_flat": int(flat.sum()),
    }
    return surf


def _neighbours(valid: np.ndarray) -> np.ndarray:
    """Number of valid columns among the 8 neighbours of each column."""
    k = np.ones((3, 3), dtype=np.int64)
    k[1, 1] = 0
    return ndimage.convolve(valid.astype(np.int64), k, mode="constant")


def _noise(block: np.ndarray) -> np.ndarray:
    """Robust noise deviation per column from its first differences (MAD / √2)."""
    d = np.abs(np.diff(block, axis=0))
    mad = 1.4826 * np.median(d, axis=0) / math.sqrt(2.0)
    span = np.ptp(block, axis=0)
    return np.maximum(mad, 1e-6 * np.maximum(span, 1e-30))


def _smoothed_noise_factor() -> float:
    """Noise deviation after the axis smoothing over the raw one: ``sqrt(Σ g²)``."""
    x = np.arange(-_RADIUS, _RADIUS + 1)
    g = np.exp(-0.5 * (x / AXIS_SIGMA) ** 2)
    g /= g.sum()
    return float(np.sqrt((g**2).sum()))


def _peak_centre(s: np.ndarray, k: np.ndarray, base: np.ndarray) -> np.ndarray:
    """Centroid (voxel units) of each column's peak part above half its height over ``base``.

    ``s`` (n, t1, t2), ``k`` (t1, t2) the peak index; the part is the contiguous run around
    ``k`` where ``s`` exceeds ``(s[k] + base) / 2``.
    """
    n = s.shape[0]
    peak = np.take_along_axis(s, k[None], 0)[0]
    half = 0.5 * (peak + base)
    above = s > half[None]
    z = np.arange(n)[:, None, None]
    # the run around k: no sub-threshold voxel between z and k
    below = ~above
    below_cum = np.cumsum(below, axis=0)
    at_k = np.take_along_axis(below_cum, k[None], 0)[0]
    run = above & (below_cum == at_k[None])
    w = np.where(run, s - half[None], 0.0)
    tot = w.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = (w * z).sum(axis=0) / tot
    return np.where(tot > 0, c, k.astype(np.float64))


def _median3(h: np.ndarray) -> np.ndarray:
    """3 × 3 median over the valid neighbours of each valid column (outlier columns)."""
    valid = np.isfinite(h)
    pad = np.pad(np.where(valid, h, np.nan), 1, constant_values=np.nan)
    n1, n2 = h.shape
    stack = np.stack([pad[a : a + n1, b : b + n2] for a in range(3) for b in range(3)], axis=0)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        med = np.nanmedian(stack, axis=0)
    return np.where(valid, med, np.nan)


def _mincost(s: np.ndarray, place: _Placement) -> np.ndarray:
    """Height index per column of the minimum-cost surface on ``-s`` (Li et al. 2006).

    Nodes ``(z, p)``; weights ``w(z, p) = c(z, p) - c(z - 1, p)`` (``w(0, p) = c(0, p) - K``,
    all bottom nodes negative so the closed set is never empty); infinite arcs
    ``(z, p) → (z - 1, p)`` and ``(z, p) → (max(0, z - Δ), q)`` for lateral neighbours ``q``.
    The minimum closed set is the source side of a minimum s-t cut (the largest one), found
    by the push-relabel kernel on the implicit graph (:mod:`._mincost_kernels`); a column's
    surface is its highest node in that set. ``|f(p) - f(q)| <= Δ`` holds by construction.
    """
    from ._mincost_kernels import min_closed_set

    n, n1, n2 = s.shape
    lo, hi = float(s.min()), float(s.max())
    span = hi - lo if hi > lo else 1.0
    m = n * n1 * n2
    # integer costs in [0, q] (the flows are int64; q as when they had to fit int32)
    q = int(max(1, min(1000, (2**30) // (4 * m + 4))))
    c = np.rint(q * (hi - s) / span).astype(np.int64)
    w = np.empty_like(c)
    w[0] = c[0] - (q + 1)
    w[1:] = c[1:] - c[:-1]
    delta = np.empty(4, dtype=np.int64)
    s_ax = place.scale[place.axis]
    for d, lat_axis in enumerate(place.lateral):  # +i, -i along the first lateral axis, ...
        delta[2 * d : 2 * d + 2] = max(1, math.floor(MAX_SLOPE * place.scale[lat_axis] / s_ax))
    top = np.empty((n1, n2), dtype=np.int64)
    min_closed_set(np.ascontiguousarray(w), delta, top)
    return top
