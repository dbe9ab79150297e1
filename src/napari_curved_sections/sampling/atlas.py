"""Textures for 3D Surface layers and the (u, v) atlas that dragging reuses (methods §4.8, §5).

An *atlas* is an image over the parameter rectangle ``u_range × v_range``: texel ``(i, j)``
holds the volume sampled at the surface point of parameters
``u_i = u0 + (i + 0.5) (u1 - u0) / Hu``, ``v_j = v0 + (j + 0.5) (v1 - v0) / Hv``. It is
sampled from the volume once, through the same chunked path as every other sample; a
re-flattened mesh (which carries (u, v) per vertex) is then textured by a bilinear lookup
in the atlas, without reading the volume (:func:`texture_from_atlas`).

napari Surface layers take ``texture=`` a 2D image and ``texcoords=`` (V, 2); napari
flips the texture vertically before handing it to OpenGL, so the texture coordinate of
texel ``(i, j)``'s centre is ``((j + 0.5) / Hv, 1 - (i + 0.5) / Hu)``:
``texcoords = (v_norm, 1 - u_norm)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._budget import check_output_size
from .._validation import as_points, as_positive, check_budget, check_order
from . import _kernels
from .chunks import ReadStats, gather
from .levels import as_levels, choose_level, factors
from .raster import rasterize
from .texture import FlatImage, _flat_arrays
from .transforms import WorldToVoxel

#: Fewest parameter samples per direction of the mesh built for a surface.
MIN_MESH_SAMPLES = 33


@dataclass(eq=False)
class SurfaceTexture:
    """Per-vertex samples and an optional (u, v) atlas for a napari Surface layer.

    Attributes
    ----------
    vertices : ndarray, shape (V, 3)
        World ``(z, y, x)`` vertex positions.
    faces : ndarray of int, shape (F, 3)
    values : ndarray, shape (V,) or (V, C)
        Volume sampled at the vertices (``fill_value`` where ``mask`` is False).
    mask : ndarray of bool, shape (V,)
        Vertex inside the volume.
    uv : ndarray, shape (V, 2) or None
        Surface parameters per vertex (None for a mesh given without them).
    atlas : ndarray, shape (Hu, Hv) or (Hu, Hv, C), or None
        Volume sampled over the parameter rectangle (see the module docstring).
    atlas_mask : ndarray of bool, shape (Hu, Hv) or None
        Texel on the surface and inside the volume.
    texcoords : ndarray, shape (V, 2) or None
        napari ``texcoords`` for ``atlas`` as ``texture``, in [0, 1].
    u_range, v_range : (float, float) or None
        The parameter rectangle the atlas covers.
    read_stats : ReadStats or None
        What the atlas read (``in_memory`` True for a numpy volume; None without atlas).
    level, atlas_level : int
        Pyramid levels sampled for the vertices (finest level whose voxels are no larger
        than the median mesh edge) and for the atlas (likewise for the texel spacing).
    """

    vertices: np.ndarray
    faces: np.ndarray
    values: np.ndarray
    mask: np.ndarray
    uv: np.ndarray | None = None
    atlas: np.ndarray | None = None
    atlas_mask: np.ndarray | None = None
    texcoords: np.ndarray | None = None
    u_range: tuple[float, float] | None = None
    v_range: tuple[float, float] | None = None
    read_stats: ReadStats | None = None
    level: int = 0
    atlas_level: int | None = None

    def layer_data(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(vertices, faces, values)`` for ``napari.layers.Surface`` (scalar volumes)."""
        return self.vertices, self.faces, self.values


def _is_surface(obj) -> bool:
    return (
        callable(obj)
        and hasattr(obj, "u_range")
        and hasattr(obj, "v_range")
        and hasattr(obj, "mesh")
    )


def _surface_mesh(surface, voxel: float):
    """Mesh faithful at ``voxel`` (the surface's optimal steps) with >= 33 samples/axis."""
    u0, u1 = map(float, surface.u_range)
    v0, v1 = map(float, surface.v_range)
    try:
        u, v = surface.grid(surface.optimal_steps(voxel))
    except (AttributeError, TypeError):
        u, v = np.linspace(u0, u1, MIN_MESH_SAMPLES), np.linspace(v0, v1, MIN_MESH_SAMPLES)
    if len(u) < MIN_MESH_SAMPLES:
        u = np.linspace(u0, u1, MIN_MESH_SAMPLES)
    if len(v) < MIN_MESH_SAMPLES:
        v = np.linspace(v0, v1, MIN_MESH_SAMPLES)
    if hasattr(surface, "mesh_from_grid"):
        return surface.mesh_from_grid(u, v)
    return surface.mesh(len(u), len(v))


def _median_edge(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Median world length of the mesh edges (inf for a mesh without faces)."""
    if not len(faces):
        return np.inf
    e = vertices[faces] - vertices[np.roll(faces, 1, axis=1)]
    return float(np.median(np.linalg.norm(e, axis=-1)))


def _texel_size(grid: np.ndarray) -> float:
    """Median world spacing of texel centres ``grid`` (Hu, Hv, 3), the finer direction."""
    sizes = []
    for axis in (0, 1):
        if grid.shape[axis] > 1:
            d = np.linalg.norm(np.diff(grid, axis=axis), axis=-1)
            if np.isfinite(d).any():
                sizes.append(float(np.nanmedian(d)))
    return min(sizes) if sizes else np.inf


def _as_mesh(mesh):
    if not isinstance(mesh, (tuple, list)) or len(mesh) not in (2, 3):
        raise ValueError(
            "surface_or_mesh must be a surface (u_range, v_range, __call__, mesh) or a tuple "
            "(vertices, faces) / (vertices, faces, uv)"
        )
    vertices = np.ascontiguousarray(mesh[0], dtype=np.float64)
    faces = np.ascontiguousarray(mesh[1], dtype=np.int64)
    uv = None if len(mesh) == 2 else np.ascontiguousarray(mesh[2], dtype=np.float64)
    n = len(vertices)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or n == 0:
        raise ValueError(f"mesh vertices must be (V, 3) world points, got {vertices.shape}")
    if (
        faces.ndim != 2
        or faces.shape[1] != 3
        or (faces.size and (faces.min() < 0 or faces.max() >= n))
    ):
        raise ValueError("mesh faces must be (F, 3) indices into the vertices")
    if uv is not None and (uv.shape != (n, 2) or not np.isfinite(uv).all()):
        raise ValueError(f"mesh uv must be finite (V, 2), got {uv.shape}")
    return vertices, faces, uv


#: Bytes per atlas texel while it is sampled: its 3D point, value, mask and the gather's
#: per-sample work arrays (an order-of-magnitude estimate).
ATLAS_BYTES_PER_TEXEL = 128


def _atlas_shape(atlas_shape):
    try:
        hu, hv = (int(s) for s in atlas_shape)
    except (TypeError, ValueError):
        raise ValueError(f"atlas_shape must be (Hu, Hv) ints, got {atlas_shape!r}") from None
    if hu < 1 or hv < 1 or (hu, hv) != tuple(atlas_shape):
        raise ValueError(f"atlas_shape must be two positive ints, got {atlas_shape!r}")
    return hu, hv


def texcoords_for(uv: np.ndarray, u_range, v_range) -> np.ndarray:
    """napari ``texcoords`` (V, 2) of parameters ``uv`` for an atlas over the rectangle."""
    un = (uv[:, 0] - u_range[0]) / (u_range[1] - u_range[0])
    vn = (uv[:, 1] - v_range[0]) / (v_range[1] - v_range[0])
    return np.clip(np.stack([vn, 1.0 - un], axis=1), 0.0, 1.0)


def surface_texture(
    surface_or_mesh,
    volume,
    *,
    order=1,
    scale=None,
    translate=None,
    affine=None,
    fill_value=0,
    atlas_shape=None,
    memory_budget=None,
) -> SurfaceTexture:
    """Sample a volume on a surface: per-vertex values and optionally a (u, v) atlas.

    Parameters
    ----------
    surface_or_mesh : surface or tuple
        A surface (``u_range``, ``v_range``, ``__call__(u, v) -> (..., 3)``,
        ``mesh(nu, nv)``; meshed at its optimal steps for the volume's voxel size, at least
        33 samples per direction), or ``(vertices (V, 3), faces (F, 3)[, uv (V, 2)])``.
    volume : ndarray, dask or zarr array, (Z, Y, X) or (Z, Y, X, C ≤ 4), or a pyramid
        A list of levels, largest first, as for :func:`.texture.extract_texture`; levels
        are chosen by the mesh edge length and the atlas texel spacing.
    order, scale, translate, affine, fill_value, memory_budget
        As for :func:`.points.sample`.
    atlas_shape : (int, int), optional
        ``(Hu, Hv)`` texels of the atlas; None: no atlas. For a surface the atlas samples
        the exact surface points; for a mesh, the barycentric position of each texel
        centre in the mesh's (u, v) triangulation (the mesh needs uv).

    Returns
    -------
    SurfaceTexture
    """
    order = check_order(order)
    budget = check_budget(memory_budget)
    w2v = WorldToVoxel.from_layer(scale, translate, affine)
    if _is_surface(surface_or_mesh):
        surf = surface_or_mesh
        vertices, faces, uv = _surface_mesh(surf, float(w2v.voxel_edges().min()))
        vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        u_range = tuple(map(float, surf.u_range))
        v_range = tuple(map(float, surf.v_range))
    else:
        surf = None
        vertices, faces, uv = _as_mesh(surface_or_mesh)
        u_range = v_range = None
        if uv is not None:
            u_range = (float(uv[:, 0].min()), float(uv[:, 0].max()))
            v_range = (float(uv[:, 1].min()), float(uv[:, 1].max()))
    levels = as_levels(volume)
    vertices = as_points(vertices, "mesh vertices")
    lv = choose_level(levels, w2v, _median_edge(vertices, faces))
    vol = levels[lv]
    vals, m = gather(
        vol,
        vertices,
        np.zeros((1, 3)),
        np.zeros(1),
        w2v.downsampled(factors(levels)[lv]),
        order,
        fill_value,
        budget,
    )
    values = vals[0] if vol.channels is not None else vals[0, :, 0]
    mask = m[0]
    out = SurfaceTexture(
        vertices, faces, values, mask, uv=uv, u_range=u_range, v_range=v_range, level=lv
    )
    if atlas_shape is None:
        return out
    hu, hv = _atlas_shape(atlas_shape)
    check_output_size(
        float(hu) * hv * ATLAS_BYTES_PER_TEXEL, "atlas_shape", (hu, hv), "the atlas", exponent=2
    )
    if uv is None:
        raise ValueError(
            "an atlas needs (u, v) per vertex: pass (vertices, faces, uv) or a surface"
        )
    if u_range[1] <= u_range[0] or v_range[1] <= v_range[0]:
        raise ValueError(f"the (u, v) range {u_range} × {v_range} is empty; no atlas possible")
    if surf is not None:
        uc = u_range[0] + (np.arange(hu) + 0.5) * (u_range[1] - u_range[0]) / hu
        vc = v_range[0] + (np.arange(hv) + 0.5) * (v_range[1] - v_range[0]) / hv
        pts = np.ascontiguousarray(np.asarray(surf(uc[:, None], vc[None, :]), float))
        pts = pts.reshape(-1, 3)
    else:
        texel_xy = np.stack(
            [
                (uv[:, 0] - u_range[0]) / (u_range[1] - u_range[0]) * hu,
                (uv[:, 1] - v_range[0]) / (v_range[1] - v_range[0]) * hv,
            ],
            axis=1,
        )
        r = rasterize(texel_xy, faces, 1.0, xyz=vertices, origin=(0.5, 0.5), shape=(hu, hv))
        pts = r.xyz.reshape(-1, 3)
    lv_a = choose_level(levels, w2v, _texel_size(pts.reshape(hu, hv, 3)))
    vol = levels[lv_a]
    stats = ReadStats(in_memory=vol.in_memory)
    vals, m = gather(
        vol,
        pts,
        np.zeros((1, 3)),
        np.zeros(1),
        w2v.downsampled(factors(levels)[lv_a]),
        order,
        fill_value,
        budget,
        stats,
    )
    atlas = vals[0].reshape(hu, hv, vol.n_channels)
    out.atlas = atlas[..., 0] if vol.channels is None else atlas
    out.atlas_mask = m[0].reshape(hu, hv)
    out.texcoords = texcoords_for(uv, u_range, v_range)
    out.read_stats = stats
    out.atlas_level = lv_a
    return out


def texture_from_atlas(
    flat, atlas, *, pixel_size, u_range=None, v_range=None, fill_value=0
) -> FlatImage:
    """Texture a flat mesh from an atlas by (u, v) lookup, without reading any volume.

    Parameters
    ----------
    flat : FlatMesh-like
        ``xy``, ``xyz``, ``uv``, ``faces`` as for :func:`.texture.extract_texture`.
    atlas : SurfaceTexture or ndarray (Hu, Hv[, C])
        A :class:`SurfaceTexture` with an atlas (its ranges and texel mask are used), or a
        plain atlas array with ``u_range``/``v_range`` (default: the bounds of
        ``flat.uv``).
    pixel_size : float
        World units per flat-image pixel.
    fill_value : scalar
        Value of masked pixels.

    Returns
    -------
    FlatImage
        ``data`` is float64, the bilinear interpolation of the atlas at each pixel's
        (u, v) (texel centres as in the module docstring; clamped to the edge texels),
        over valid texels only (weights renormalized, so fill values never bleed in);
        ``mask`` is inside the mesh and on a valid texel (nearest texel of ``atlas_mask``).
    """
    ps = as_positive(pixel_size, "pixel_size")
    xy, xyz, uv, faces, _ = _flat_arrays(flat)
    amask = None
    if isinstance(atlas, SurfaceTexture):
        if atlas.atlas is None:
            raise ValueError("this SurfaceTexture has no atlas; pass atlas_shape to build one")
        u_range = atlas.u_range if u_range is None else u_range
        v_range = atlas.v_range if v_range is None else v_range
        amask, atlas = atlas.atlas_mask, atlas.atlas
    img = np.asarray(atlas)
    if img.ndim not in (2, 3):
        raise ValueError(f"atlas must be (Hu, Hv) or (Hu, Hv, C), got shape {img.shape}")
    scalar = img.ndim == 2
    img3 = np.ascontiguousarray(img[..., None] if scalar else img)
    hu, hv = img3.shape[:2]
    u_range = (uv[:, 0].min(), uv[:, 0].max()) if u_range is None else u_range
    v_range = (uv[:, 1].min(), uv[:, 1].max()) if v_range is None else v_range
    du, dv = float(u_range[1]) - float(u_range[0]), float(v_range[1]) - float(v_range[0])
    if not (du > 0 and dv > 0):
        raise ValueError(f"u_range and v_range must be increasing, got {u_range}, {v_range}")
    r = rasterize(xy, faces, ps, xyz=xyz, uv=uv)
    h, w = r.face.shape
    out = np.empty((h * w, img3.shape[2]))
    mask = np.empty(h * w, np.bool_)
    valid = np.ones((hu, hv), np.bool_) if amask is None else np.ascontiguousarray(amask, bool)
    _kernels.atlas_lookup(
        img3,
        valid,
        r.uv.reshape(-1, 2),
        r.face.reshape(-1),
        float(u_range[0]),
        hu / du,
        float(v_range[0]),
        hv / dv,
        float(fill_value),
        out,
        mask,
    )
    data = out.reshape(h, w, -1)
    return FlatImage(
        data=data[..., 0] if scalar else data,
        coords=r.xyz,
        mask=mask.reshape(h, w),
        uv=r.uv,
        face=r.face,
        pixel_size=ps,
        origin=r.origin,
        _mesh={"xy": xy, "xyz": xyz, "faces": faces, "offset": 0.0},
    )
