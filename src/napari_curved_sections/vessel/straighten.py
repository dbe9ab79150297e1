"""The straightened CPR of a marker curve: a flat image on rotation-minimizing frames.

Row ``r`` is the arc length ``s = r · pixel_size`` (0 at the first control point, the
last row at ``curve.length``); column ``c`` is the lateral offset ``l = c · pixel_size −
width / 2`` along ``N_φ = cos φ N + sin φ B``, the rotation-minimizing normal turned by
``angle`` φ about ``T`` (methods §8.2). Pixel ``(r, c)`` is sampled at ``curve(s) + l N_φ(s)``;
a thick slab spreads layers over ``± thickness / 2`` along ``B_φ = T × N_φ``. The flat
``(row, col)`` position of a pixel is ``(s, l)``: ``origin = (0, −width / 2)``.

Folding: ``d/ds (curve + l N_φ + b B_φ) = (1 − l k_N − b k_B) T`` with ``k_N = T'·N_φ``,
``k_B = T'·B_φ``, so neighbouring rows cross where ``l k_N + b k_B >= 1`` — the width
exceeds the radius of curvature on the inner side of a bend. Those pixels are flagged
(``folded``), like folded triangles of a flat mesh, and a :class:`FoldedSectionWarning`
says which width would not fold.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .._validation import as_finite, as_positive
from ..flatten.flatmesh import FlatMesh
from ..geometry.arclength import check_curve
from ..geometry.frames import FRAME_ROW_BYTES, CurveFrames, frames_of, turn
from ..geometry.grids import centred_offsets, even_steps, grid_face_of_vertex, grid_faces
from ..sampling.sampler import VolumeSampler
from ..sampling.texture import FlatImage
from . import _kernels

#: Output bytes per block of a straightened volume (rows per chunk follow from it).
VOLUME_BLOCK_BYTES = 16 << 20


class OutsideVolumeWarning(UserWarning):
    """A straightened CPR with no pixel inside the volume (a blank image)."""


def readonly(*arrays) -> None:
    """Mark result arrays read-only (results are values, not buffers to edit)."""
    for a in arrays:
        if isinstance(a, np.ndarray):
            a.setflags(write=False)


def arc_steps(length: float, pixel_size: float) -> tuple[int, float]:
    """``(n, px)``: ``n >= 1`` steps of ``px = length / n ≈ pixel_size`` along the curve."""
    n = max(1, round(min(length / pixel_size, 2.0**62)))
    return n, length / n


class FoldedSectionWarning(UserWarning):
    """A straightened CPR (or volume) whose sections fold over inside a bend."""


@dataclass(frozen=True)
class ArcGrid:
    """Rows along the curve and columns across it: ``s = r · px``, ``l = c · px − w / 2``."""

    pixel_size: float
    s: np.ndarray
    lateral: np.ndarray

    @classmethod
    def build(cls, length: float, width: float, pixel_size: float) -> ArcGrid:
        check_rows(length, pixel_size)
        n, px = arc_steps(length, pixel_size)  # so that the last row is the curve's end
        s = np.arange(n + 1) * px
        s[-1] = length
        return cls(px, s, centred_offsets(width, px, "width"))

    @staticmethod
    def pixels(length: float, width: float, pixel_size: float) -> tuple[int, int]:
        """``(rows, columns)`` of the grid at ``pixel_size``, without allocating it."""
        n, px = arc_steps(length, pixel_size)
        return n + 1, even_steps(width, px) + 1

    @property
    def width(self) -> float:
        return float(self.lateral[-1] - self.lateral[0])


def check_rows(length: float, pixel_size: float) -> None:
    """Refuse a curve shorter than one pixel (say which pixel size would do)."""
    if length < pixel_size:
        raise ValueError(
            f"the curve is {length:g} long, shorter than one pixel (pixel_size="
            f"{pixel_size:g}); use pixel_size <= {length:g} or a longer curve"
        )


def _turned_frames(curve, up, s, angle):
    """``(frames, points, T, N_φ, B_φ, k_N, k_B)`` at arc lengths ``s``: the frames turned by
    ``angle`` and the curvature vector's components along ``N_φ`` and ``B_φ`` (the rows'
    frames are cached with the curve: :meth:`CurveFrames.rows`)."""
    frames = frames_of(curve, up)
    x, t, n, b, kv = frames.rows(s)
    n, b = turn(n, b, angle)
    return frames, x, t, n, b, np.einsum("ij,ij->i", kv, n), np.einsum("ij,ij->i", kv, b)


@functools.lru_cache(maxsize=4)
def _face_map(h: int, w: int) -> np.ndarray:
    """:func:`grid_face_of_vertex` of an ``(h, w)`` image, shared read-only (a CPR redone at
    the same size reuses it)."""
    face = grid_face_of_vertex(h, w)
    face.setflags(write=False)
    return face


def _max_width(kn, kb, half_depth) -> float:
    """Widest band (centred) that folds nowhere: ``min 2 (1 − h |k_B|) / |k_N|``."""
    room = 1.0 - half_depth * np.abs(kb)
    bent = np.abs(kn) > 0
    if not bent.any():
        return math.inf
    return float(np.min(2.0 * np.clip(room[bent], 0.0, None) / np.abs(kn[bent])))


def _warn_folding(folded_rows, n_rows, kn, kb, half_depth, width, what):
    k = int(folded_rows.sum())
    if k:
        warnings.warn(
            f"{k} of {n_rows} rows of the {what} fold over (the band is wider than the "
            f"radius of curvature inside a bend; flagged in .folded); use width < "
            f"{_max_width(kn, kb, half_depth):.4g} (was {width:g}) or a smoother curve",
            FoldedSectionWarning,
            stacklevel=3,
        )


@dataclass(eq=False)
class StraightenedImage(FlatImage):
    """A straightened CPR: a :class:`FlatImage` whose rows follow the curve.

    Besides the :class:`FlatImage` fields (``coords``, ``mask``, ``to_world`` … with
    ``uv`` = flat position ``(s, l)`` and ``face`` the pixel's triangle of :attr:`flat`):

    Attributes
    ----------
    s : ndarray, shape (H,)
        Arc length of each row, ``s[r] = r · pixel_size``, ``s[-1] == curve.length``.
    lateral : ndarray, shape (W,)
        Lateral offset of each column along ``normal``, centred (``lateral[W // 2] == 0``).
    points : ndarray, shape (H, 3)
        ``curve(s)``.
    tangent, normal, binormal : ndarray, shape (H, 3)
        The frame of each row: ``T``, ``N_φ`` (the columns' direction) and ``B_φ = T × N_φ``
        (the slab's direction).
    curvature : ndarray, shape (H, 2)
        ``(T'·N_φ, T'·B_φ)``, world units⁻¹.
    folded : ndarray of bool, shape (H, W)
        Pixels whose section crosses its neighbour's (see the module docstring).
    angle : float
        Rotation of the columns about ``T``, degrees.
    thickness : float
        Slab thickness along ``binormal``.
    """

    s: np.ndarray = None
    lateral: np.ndarray = None
    points: np.ndarray = None
    tangent: np.ndarray = None
    normal: np.ndarray = None
    binormal: np.ndarray = None
    curvature: np.ndarray = None
    folded: np.ndarray = None
    angle: float = 0.0
    thickness: float = 0.0
    _frames: CurveFrames | None = field(default=None, repr=False)

    def __post_init__(self):
        readonly(
            self.data, self.coords, self.mask, self.uv, self.face, self.origin, self.s,
            self.lateral, self.points, self.tangent, self.normal, self.binormal,
            self.curvature, self.folded,
        )  # fmt: skip

    @property
    def length(self) -> float:
        """Curve length: ``(H − 1) · pixel_size``."""
        return float(self.s[-1])

    @property
    def width(self) -> float:
        """Band width: ``(W − 1) · pixel_size``."""
        return float(self.lateral[-1] - self.lateral[0])

    @property
    def folded_rows(self) -> np.ndarray:
        """Rows with at least one folded pixel, shape (H,)."""
        return self.folded.any(axis=1)

    def row_of(self, s) -> np.ndarray:
        """Fractional row of arc lengths ``s`` (``s / pixel_size``)."""
        return np.asarray(s, dtype=np.float64) / self.pixel_size

    @cached_property
    def flat(self) -> FlatMesh:
        """The image's flat mesh (a vertex at each pixel centre; method ``"straightened"``).

        For :func:`~napari_curved_sections.io.export_flat_view` and distortion maps. Its
        ``info["folded_faces"]`` flags triangles with a folded vertex.
        """
        h, w = self.shape
        faces = grid_faces(h, w)
        folded = self.folded.ravel()[faces].any(axis=1)
        return FlatMesh(
            xy=self.uv.reshape(-1, 2),
            xyz=self.coords.reshape(-1, 3),
            uv=self.uv.reshape(-1, 2),
            faces=faces,
            method="straightened",
            lines=[np.arange(h) * w + w // 2],
            info={"folded_faces": folded, "angle": self.angle},
        )

    def _locate(self, pts: np.ndarray) -> np.ndarray:
        """Exact world positions ``curve(s) + l N_φ(s)`` of flat points ``(s, l)``."""
        out = np.full((len(pts), 3), np.nan)
        tol = 1e-9 * max(self.length, self.width, 1.0)
        half = self.width / 2
        on = (
            (pts[:, 0] >= -tol)
            & (pts[:, 0] <= self.length + tol)
            & (np.abs(pts[:, 1]) <= half + tol)
        )
        if on.any():
            s = np.clip(pts[on, 0], 0.0, self.length)
            x, _, n, b, _ = self._frames.at(s)
            n, _ = turn(n, b, self.angle)
            out[on] = x + pts[on, 1:2] * n
        return out


def straighten(
    curve,
    volume,
    *,
    width,
    pixel_size,
    up=None,
    angle=0.0,
    scale=None,
    translate=None,
    affine=None,
    order=1,
    thickness=0.0,
    slab="mean",
    memory_budget=None,
    fill_value=0,
    level=None,
) -> StraightenedImage:
    """The straightened CPR of a volume along a marker curve.

    Parameters
    ----------
    curve : MarkerCurve
        The centerline, world ``(z, y, x)``.
    volume : array or list of arrays
        numpy/dask/zarr ``(Z, Y, X)`` or ``(Z, Y, X, C ≤ 4)``; a list is a pyramid, largest
        first (the coarsest level whose voxels are <= ``pixel_size`` is read).
    width : float
        Width of the band across the curve, world units; rounded to an even number of
        pixels so that the centre column lies on the curve.
    pixel_size : float
        World units per pixel. Adjusted to ``curve.length / round(curve.length /
        pixel_size)`` so that rows span the curve exactly: ``(H − 1) · pixel_size ==
        curve.length``.
    up : array_like (3,), optional
        World direction of the start normal (see :func:`rotation_minimizing_frames`);
        default anterior ``(0, 1, 0)``.
    angle : float
        Rotation of the columns' direction about the curve, degrees (0: ``N``, 90: ``B``).
    scale, translate, affine
        The napari layer's world transform.
    order : {0, 1}
        Nearest or trilinear.
    thickness : float
        Slab thickness along ``B_φ`` (perpendicular to the image), world units.
    slab : {"mean", "max", "min"}
        How slab layers combine (mean, MIP, MinIP).
    memory_budget : int, optional
        Bytes of volume chunks held at once; the output must fit too.
    fill_value : scalar
        Value of pixels outside the volume.
    level : int, optional
        Pyramid level to read (default: chosen from ``pixel_size``).

    Returns
    -------
    StraightenedImage
        A :class:`FlatImage` (``data``, ``coords``, ``mask``, ``to_world`` …) with the
        frames, ``s``, ``lateral`` and the ``folded`` flags.

    Raises
    ------
    TypeError
        ``curve`` is not a MarkerCurve.
    ValueError
        A curve shorter than one pixel, a width under one pixel, bad sampling options, or
        an output larger than ``memory_budget``.

    Warns
    -----
    FoldedSectionWarning
        When some rows fold over (``width`` larger than twice the radius of curvature);
        the message gives the widest band that does not fold.
    """
    curve = check_curve(curve)
    ps = as_positive(pixel_size, "pixel_size")
    width = as_positive(width, "width")
    angle = as_finite(angle, "angle")
    check_rows(curve.length, ps)
    smp = VolumeSampler(
        volume,
        pixel_size=arc_steps(curve.length, ps)[1],
        scale=scale,
        translate=translate,
        affine=affine,
        order=order,
        fill_value=fill_value,
        thickness=thickness,
        slab=slab,
        memory_budget=memory_budget,
        level=level,
    )
    smp.check_output(
        lambda p: math.prod(ArcGrid.pixels(curve.length, width, p)),
        "the straightened CPR",
        directions=smp.n_layers > 1,
        extra=lambda p: ArcGrid.pixels(curve.length, width, p)[0] * FRAME_ROW_BYTES,
        hint="a smaller width",
        pixel_size=ps,
    )
    grid = ArcGrid.build(curve.length, width, ps)
    h, w = len(grid.s), len(grid.lateral)
    frames, x, t, n, b, kn, kb = _turned_frames(curve, up, grid.s, angle)
    coords, uv = np.empty((h, w, 3)), np.empty((h, w, 2))
    folded = np.empty((h, w), np.bool_)
    _kernels.cpr_grid(x, n, t, kn, kb, grid.s, grid.lateral, smp.thickness / 2, coords, uv, folded)
    _warn_folding(folded.any(axis=1), h, kn, kb, smp.thickness / 2, grid.width, "CPR")
    dirs = b[:, None, :] if smp.n_layers > 1 else None
    data, mask, stats = smp.sample(coords, dirs)
    if h and not mask.any():
        warnings.warn(
            f"the straightened CPR lies wholly outside the volume (0 of {h * w} pixels "
            "inside): check the curve and the volume's scale / translate",
            OutsideVolumeWarning,
            stacklevel=2,
        )
    return StraightenedImage(
        data=data,
        coords=coords,
        mask=mask,
        uv=uv,
        face=_face_map(h, w),
        pixel_size=grid.pixel_size,
        origin=np.array([0.0, grid.lateral[0]]),
        level=smp.level,
        read_stats=stats,
        s=grid.s,
        lateral=grid.lateral,
        points=x,
        tangent=t,
        normal=n,
        binormal=b,
        curvature=np.stack([kn, kb], axis=1),
        folded=folded,
        angle=angle,
        thickness=smp.thickness,
        _frames=frames,
    )


@dataclass(eq=False)
class StraightenedVolume:
    """A straightened volume: a lazy dask array with its voxel → world map.

    Voxel ``(r, c, k)`` lies at ``curve(s_r) + l_c N_φ(s_r) + d_k B_φ(s_r)``, with ``s``,
    ``lateral`` and ``depth`` on the same pixel grid (``pixel_size`` on all three axes;
    ``origin = (0, −width / 2, −depth / 2)``).

    Attributes
    ----------
    data : dask.array.Array, shape (H, W, D) or (H, W, D, C)
        Chunked along the arc (``data.chunks[0]``); only the volume chunks a block touches
        are read when it is computed. ``fill_value`` outside the volume.
    coords : dask.array.Array, shape (H, W, D, 3)
        World ``(z, y, x)`` of every voxel, same row chunks.
    s, lateral, depth : ndarray
        Arc length of each row, lateral and depth offsets, world units.
    points, tangent, normal, binormal : ndarray, shape (H, 3)
        The frame of each row (``normal`` = ``N_φ``, ``binormal`` = ``B_φ``).
    folded_rows : ndarray of bool, shape (H,)
        Rows where some voxel's section folds over (see :func:`straighten`).
    pixel_size : float
    origin : ndarray, shape (3,)
    """

    data: object
    coords: object
    s: np.ndarray
    lateral: np.ndarray
    depth: np.ndarray
    points: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray
    binormal: np.ndarray
    folded_rows: np.ndarray
    pixel_size: float
    origin: np.ndarray

    def __post_init__(self):
        readonly(
            self.s, self.lateral, self.depth, self.points, self.tangent, self.normal,
            self.binormal, self.folded_rows, self.origin,
        )  # fmt: skip

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(self.data.shape)

    def to_world(self, rows, cols, layers) -> np.ndarray:
        """World positions ``(..., 3)`` of integer voxel indices (broadcast)."""
        idx = (np.asarray(a, dtype=np.int64) for a in (rows, cols, layers))
        r, c, k = np.broadcast_arrays(*idx)
        return (
            self.points[r]
            + self.lateral[c][..., None] * self.normal[r]
            + self.depth[k][..., None] * self.binormal[r]
        )


def straighten_volume(
    curve,
    volume,
    *,
    width,
    depth,
    pixel_size,
    up=None,
    angle=0.0,
    scale=None,
    translate=None,
    affine=None,
    order=1,
    fill_value=0,
    memory_budget=None,
    chunk_rows=None,
) -> StraightenedVolume:
    """The straightened volume along a marker curve, as a lazy dask array.

    Parameters
    ----------
    curve : MarkerCurve
    volume : array
        numpy/dask/zarr ``(Z, Y, X)`` or ``(Z, Y, X, C ≤ 4)``.
    width, depth : float
        Extent across the curve along ``N_φ`` and ``B_φ``, world units (each rounded to an
        even number of pixels: the curve is the centre voxel of every row).
    pixel_size : float
        World units per voxel, adjusted as in :func:`straighten`.
    up, angle, scale, translate, affine, order, fill_value
        As in :func:`straighten`.
    memory_budget : int, optional
        Bytes of volume chunks one block holds at once.
    chunk_rows : int, optional
        Rows per block (default: about 16 MiB of output per block).

    Returns
    -------
    StraightenedVolume
        Nothing is read until ``data`` (or a block of it) is computed.
    """
    import dask.array as da

    curve = check_curve(curve)
    ps = as_positive(pixel_size, "pixel_size")
    width = as_positive(width, "width")
    depth = as_positive(depth, "depth")
    angle = as_finite(angle, "angle")
    check_rows(curve.length, ps)
    smp = VolumeSampler(
        volume,
        pixel_size=arc_steps(curve.length, ps)[1],
        scale=scale,
        translate=translate,
        affine=affine,
        order=order,
        fill_value=fill_value,
        memory_budget=memory_budget,
    )
    if chunk_rows is not None:
        if isinstance(chunk_rows, bool) or not isinstance(chunk_rows, (int, np.integer)):
            raise ValueError(f"chunk_rows must be a positive int or None, got {chunk_rows!r}")
        if chunk_rows < 1:
            raise ValueError(f"chunk_rows must be >= 1, got {chunk_rows}")

    def block(p):  # voxels of one block (the eager part is per row)
        rows, cols = ArcGrid.pixels(curve.length, width, p)
        deep = even_steps(depth, arc_steps(curve.length, p)[1]) + 1
        return min(rows, 1 if chunk_rows is None else int(chunk_rows)) * cols * deep

    smp.check_output(
        block,
        "a block of the straightened volume"
        if chunk_rows is None
        else (f"a block of {chunk_rows} rows of the straightened volume"),
        extra=lambda p: ArcGrid.pixels(curve.length, width, p)[0] * FRAME_ROW_BYTES,
        hint="a smaller width or depth" + ("" if chunk_rows is None else ", fewer chunk_rows"),
        pixel_size=ps,
    )
    grid = ArcGrid.build(curve.length, width, ps)
    px = grid.pixel_size
    dz = centred_offsets(depth, px, "depth")
    _, x, t, n, b, kn, kb = _turned_frames(curve, up, grid.s, angle)
    half_w, half_d = grid.width / 2, (dz[-1] - dz[0]) / 2
    folded = 1.0 - half_w * np.abs(kn) - half_d * np.abs(kb) <= 0
    _warn_folding(folded, len(grid.s), kn, kb, half_d, grid.width, "straightened volume")

    h, w, dd = len(grid.s), len(grid.lateral), len(dz)
    c = smp.channels
    dtype = smp.dtype
    if chunk_rows is None:
        chunk_rows = max(1, VOLUME_BLOCK_BYTES // max(1, w * dd * c * dtype.itemsize))
    rows = da.core.normalize_chunks((int(chunk_rows),), (h,))[0]
    lat, deep = grid.lateral, dz

    def block_coords(r0, r1):
        return (
            x[r0:r1, None, None, :]
            + lat[None, :, None, None] * n[r0:r1, None, None, :]
            + deep[None, None, :, None] * b[r0:r1, None, None, :]
        )

    def values_block(block_info=None):
        r0, r1 = block_info[None]["array-location"][0]
        return smp.sample(block_coords(r0, r1), None)[0]

    def coords_block(block_info=None):
        r0, r1 = block_info[None]["array-location"][0]
        return block_coords(r0, r1)

    vshape = (rows, (w,), (dd,)) + (((c,),) if smp.volume.channels is not None else ())
    data = da.map_blocks(
        values_block, chunks=vshape, dtype=dtype, meta=np.empty((0,) * len(vshape), dtype)
    )
    coords = da.map_blocks(
        coords_block,
        chunks=(rows, (w,), (dd,), (3,)),
        dtype=np.float64,
        meta=np.empty((0, 0, 0, 0)),
    )
    return StraightenedVolume(
        data=data,
        coords=coords,
        s=grid.s,
        lateral=lat,
        depth=dz,
        points=x,
        tangent=t,
        normal=n,
        binormal=b,
        folded_rows=folded,
        pixel_size=px,
        origin=np.array([0.0, lat[0], dz[0]]),
    )
