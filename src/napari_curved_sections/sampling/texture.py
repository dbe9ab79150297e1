"""Flat-view texture: rasterize a flat mesh and sample the volume at every pixel (methods §5).

The flat image's pixel ``(r, c)`` is centred on the flat point ``origin + (r, c) *
pixel_size`` (flat ``(row, col)`` = ``(y, x)``, world units). Its 3D position is the
barycentric interpolation of its triangle's vertices, moved by ``offset`` along the unit
normal; thick sections average (or take the max/min of) ``ceil(thickness / voxel) + 1``
layers spread over ``offset ± thickness / 2`` along that normal.

Memory: the output arrays (``data``, ``coords``, ``uv``, ``face``, ``mask``: 53 bytes per
pixel for float64 scalar data, plus normals and per-layer samples for thick or offset
sections) must fit in ``memory_budget``, and the volume chunks are read in batches of at
most ``memory_budget / 2`` bytes (a batch is briefly held twice: as read and packed).
Peak memory is thus at most ``memory_budget + output + fixed overhead``. The fixed
overhead is (a) the process before extraction — interpreter, numpy/scipy/numba/dask and
the compiled kernels, about 315 MB here, measured as peak RSS after a warm-up — plus (b)
64 MiB, which bounds what the 2048² extraction from a 64 GiB lazily generated volume
needed beyond budget + output (measured about 21 MB: dask bookkeeping, chunk generation
temporaries in the worker threads, allocator slack; one byte per volume chunk for the
touched-chunk table is included). See ``tests/sampling/test_sampling_memory.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validation import as_faces, as_finite, as_vertex_array
from ..flatten._locate import FaceIndex
from .chunks import ReadStats
from .raster import rasterize
from .sampler import VolumeSampler


@dataclass(eq=False)
class FlatImage:
    """A flat-view image with its pixel → 3D map.

    Attributes
    ----------
    data : ndarray, shape (H, W) or (H, W, C)
        Sampled values; ``fill_value`` where ``mask`` is False (never NaN where True).
        float64 for ``order=1`` or a thick ``slab="mean"``, else the volume dtype.
    coords : ndarray, shape (H, W, 3)
        World ``(z, y, x)`` position each pixel centre was sampled at (NaN outside the
        mesh).
    mask : ndarray of bool, shape (H, W)
        Inside the mesh and inside the volume.
    uv : ndarray, shape (H, W, 2)
        Surface parameters of each pixel centre (NaN outside the mesh).
    face : ndarray of int32, shape (H, W)
        Flat-mesh triangle of each pixel, -1 outside the mesh.
    pixel_size : float
        World units per pixel (both axes).
    origin : ndarray, shape (2,)
        Flat ``(row, col)`` position of pixel (0, 0)'s centre, world units. As a napari
        Image layer: ``scale=(pixel_size, pixel_size)``, ``translate=origin``.
    level : int
        Pyramid level sampled (0 for a single array).
    read_stats : ReadStats or None
        Chunks, bytes and batches read (``in_memory`` True and no chunks for a numpy
        volume) and ``nonfinite``: pixels whose sample met a NaN/inf voxel, masked.
    """

    data: np.ndarray
    coords: np.ndarray
    mask: np.ndarray
    uv: np.ndarray
    face: np.ndarray
    pixel_size: float
    origin: np.ndarray
    level: int = 0
    read_stats: ReadStats | None = None
    _mesh: dict = field(default_factory=dict, repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.face.shape

    def pixel_at(self, flat_xy) -> tuple[int, int] | None:
        """The pixel ``(row, col)`` nearest a flat ``(row, col)`` point in world units, or
        None outside the image or its mask."""
        rc = np.round((np.asarray(flat_xy, float)[-2:] - self.origin) / self.pixel_size)
        r, c = (int(x) for x in rc)
        h, w = self.shape
        if not (0 <= r < h and 0 <= c < w) or not self.mask[r, c]:
            return None
        return r, c

    def to_world(self, rows, cols) -> np.ndarray:
        """World positions ``(..., 3)`` of pixel positions ``(rows, cols)`` (broadcast).

        Integer positions give exactly ``coords[rows, cols]`` (the barycentric position of
        the pixel centre). Fractional positions are the flat point ``origin + (rows, cols)
        * pixel_size``, located in its flat triangle and mapped barycentrically (plus the
        ``offset`` along the normal), not interpolated between pixels. Points off the mesh
        give NaN.
        """
        r, c = np.broadcast_arrays(np.asarray(rows, float), np.asarray(cols, float))
        out = np.full((*r.shape, 3), np.nan)
        h, w = self.shape
        is_int = (r == np.round(r)) & (c == np.round(c)) & (r >= 0) & (c >= 0) & (r < h) & (c < w)
        ri, ci = r[is_int].astype(int), c[is_int].astype(int)
        out[is_int] = self.coords[ri, ci]
        frac = ~is_int & np.isfinite(r) & np.isfinite(c)
        if frac.any():
            pts = self.origin + np.stack([r[frac], c[frac]], axis=-1) * self.pixel_size
            out[frac] = self._locate(pts)
        return out

    def _locate(self, pts: np.ndarray) -> np.ndarray:
        """World positions of flat points (P, 2): barycentric in their flat triangle
        (the flat mesh's bucket index, built once per image)."""
        m = self._mesh
        xy, xyz, faces = m["xy"], m["xyz"], m["faces"]
        if "index" not in m:
            m["index"] = FaceIndex(xy, faces)
        face, lam = m["index"].query(np.ascontiguousarray(pts, dtype=np.float64))
        out = np.full((len(pts), 3), np.nan)
        hit = face >= 0
        out[hit] = np.einsum("pk,pki->pi", lam[hit], xyz[faces[face[hit]]])
        if m.get("offset", 0.0):
            for k in np.flatnonzero(hit):
                out[k] += m["offset"] * _normal_at(m, face[k], lam[k])
        return out


def _normal_at(m, f, lam):
    if m.get("vertex_normals") is not None:
        n = lam @ m["vertex_normals"][m["faces"][f]]
        return n / np.linalg.norm(n)
    return m["face_normals"][f]


def _flat_arrays(flat):
    """Duck-typed FlatMesh fields ``xy, xyz, uv, faces, normals`` validated."""
    try:
        xy, xyz, faces = flat.xy, flat.xyz, flat.faces
    except AttributeError:
        raise ValueError(
            "flat must be a flat mesh with xy (V, 2), xyz (V, 3), uv (V, 2) and faces (F, 3)"
        ) from None
    if np.iscomplexobj(xy):
        raise ValueError("flat.xy must be real numbers, got a complex array")
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) == 0:
        raise ValueError(f"flat.xy must be (V, 2) with V > 0; got {xy.shape}")
    n = len(xy)
    xyz = as_vertex_array(xyz, n, 3, "flat.xyz")
    uv = getattr(flat, "uv", None)
    uv = np.zeros((n, 2)) if uv is None else as_vertex_array(uv, n, 2, "flat.uv")
    faces = as_faces(faces, n, "flat.faces")
    if faces.size == 0:
        raise ValueError(f"flat.faces must be a non-empty (F, 3) int array, got {faces.shape}")
    normals = getattr(flat, "normals", None)
    for name, arr in (("xy", xy), ("xyz", xyz), ("uv", uv)):
        if not np.isfinite(arr).all():
            raise ValueError(f"flat.{name} contains NaN or inf; fix the flat mesh")
    if normals is not None:
        normals = np.ascontiguousarray(normals, dtype=np.float64)
        if normals.shape != (n, 3) or not np.isfinite(normals).all():
            raise ValueError(f"flat.normals must be finite (V, 3), got {normals.shape}")
    return xy, xyz, uv, faces, normals


def extract_texture(
    flat,
    volume,
    *,
    pixel_size,
    order=1,
    scale=None,
    translate=None,
    affine=None,
    fill_value=0,
    thickness=0.0,
    slab="mean",
    offset=0.0,
    memory_budget=None,
    level=None,
) -> FlatImage:
    """Sample a volume over a flat mesh: the flat-view image and its pixel → 3D map.

    Parameters
    ----------
    flat : FlatMesh-like
        Has ``xy`` (V, 2) flat ``(row, col)`` positions (world units), ``xyz`` (V, 3)
        world positions, ``uv`` (V, 2), ``faces`` (F, 3); optional ``normals`` (V, 3)
        (otherwise each pixel uses its triangle's normal, oriented like the flat triangle:
        see :func:`.raster.face_normals`).
    volume : array or list of arrays
        numpy/dask/zarr, (Z, Y, X) or (Z, Y, X, C ≤ 4); a list is a pyramid, largest
        first (see :mod:`.levels`).
    pixel_size : float
        World units per flat-image pixel (> 0).
    order : {0, 1}
        Nearest or trilinear (see :func:`.points.sample`).
    scale, translate, affine
        The napari layer's world transform (of level 0 for a pyramid).
    fill_value : scalar
        Value of masked pixels.
    thickness : float
        Slab thickness along the normal, world units (0 = a single layer).
    slab : {"mean", "max", "min"}
        How layers combine; a pixel is valid where at least one layer is inside the
        volume, and only inside layers count.
    offset : float
        Shift of the section along the normal, world units.
    memory_budget : int, optional
        Bytes of volume chunks in memory at once (batches of at most half of it, see the
        module docstring); the output must fit too, otherwise ``ValueError`` naming a
        pixel size that fits. Default: 1 GiB of chunks, and an output of at most
        :func:`napari_curved_sections._budget.default_budget` (half the physical memory).
    level : int, optional
        Pyramid level; None picks the coarsest level whose voxels are <= ``pixel_size``.

    Returns
    -------
    FlatImage
    """
    smp = VolumeSampler(
        volume,
        pixel_size=pixel_size,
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
    offset = as_finite(offset, "offset")
    xy, xyz, uv, faces, vnormals = _flat_arrays(flat)
    need_normals = smp.thickness > 0 or offset != 0
    lo, hi = xy.min(axis=0), xy.max(axis=0)

    def pixels(p):
        return math.prod(
            max(1, math.ceil((b - a) / p - 1e-9)) for a, b in zip(lo, hi, strict=True)
        )

    # refused before the raster or any sample is allocated
    smp.check_output(pixels, "the flat image", directions=need_normals)
    normals_arg = None if not need_normals else (vnormals if vnormals is not None else "face")
    r = rasterize(xy, faces, smp.pixel_size, xyz=xyz, uv=uv, normals=normals_arg)
    coords = r.xyz
    dirs = None
    if need_normals:
        dirs = r.normals
        if offset:
            coords += offset * dirs
    data, valid, stats = smp.sample(coords, dirs)
    mesh = {"xy": xy, "xyz": xyz, "faces": faces, "offset": offset}
    if offset:
        if vnormals is not None:
            mesh["vertex_normals"] = vnormals
        else:
            from .raster import face_normals

            mesh["face_normals"] = face_normals(xy, xyz, faces)
    return FlatImage(
        data=data,
        coords=coords,
        mask=valid,
        uv=r.uv,
        face=r.face,
        pixel_size=smp.pixel_size,
        origin=r.origin,
        level=smp.level,
        read_stats=stats,
        _mesh=mesh,
    )
