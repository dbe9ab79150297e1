"""A surface's flat view over a volume: one object for the whole flatten → texture loop.

This is the model behind the flat-view widget (and usable from the console): it keeps
what is expensive to rebuild (surface samples, the radial flattener, a (u, v) texture
atlas sampled once from the volume) so that moving the focus or turning the plane
re-flattens at interactive rates without reading the volume (methods §4.8), and it produces
the exact result — a fresh flattening at full steps and a fresh extraction — on release.
No napari import.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .flatten import (
    Distortion,
    FlatMesh,
    OptimalPlane,
    SurfaceSamples,
    coarse_steps,
    default_focus,
    distortion,
    flatten,
    optimal_plane,
    roi_face_mask,
    roi_to_uv,
)
from .flatten.distortion import distortion_map
from .geometry import MeshSurface, RuledSurface, Surface
from .geometry.meshes import isocurve_lengths
from .sampling import FlatImage, SurfaceTexture, extract_texture, surface_texture
from .sampling import texture_from_atlas as _texture_from_atlas
from .sampling.colour import flat_dtype, keep_dtype
from .spec import FlattenSpec

__all__ = ["FlatResult", "FlatView", "texture_from_spec"]

# Atlas resolution cap per direction for the interactive (no volume read) path.
_ATLAS_MAX = 1024
# Frame budget for the coarse radial flattening while dragging (ms).
_DRAG_BUDGET_MS = 15.0


@dataclass(eq=False)
class FlatResult:
    """One rendering of a flat view.

    Attributes
    ----------
    flat : FlatMesh
    image : FlatImage
        Texture (from the volume, or from the atlas when ``preview``).
    spec : FlattenSpec
    preview : bool
        True for the coarse, atlas-textured drag frame.
    plane : OptimalPlane or None
    distortion : Distortion
        Computed on first access (a drag frame that is not inspected never pays for it).
    distortion_map : ndarray, shape (H, W), float64
        ``D`` of the face under each pixel, NaN off the mesh (as exported: see
        :func:`~napari_curved_sections.flatten.distortion.distortion_map`).
    display_distortion : ndarray, shape (H, W), float64
        The map for display, never NaN: 1.0 off the mesh (black = isometric), a face
        without a defined ``D`` at the maximum, flipped faces at twice the maximum so they
        stand out; see ``flipped_map``.
    flipped_map : ndarray of bool, shape (H, W)
        Pixels on flipped (folded-over) faces.
    """

    flat: FlatMesh
    image: FlatImage
    spec: FlattenSpec
    preview: bool = False
    plane: OptimalPlane | None = None

    @cached_property
    def distortion(self) -> Distortion:
        return distortion(self.flat)

    @cached_property
    def _flipped_faces(self) -> np.ndarray:
        return self.flat.flipped()

    @cached_property
    def distortion_map(self) -> np.ndarray:
        return distortion_map(self.image, self.distortion)

    @cached_property
    def display_distortion(self) -> np.ndarray:
        dist = self.distortion
        face = self.image.face
        inside = face >= 0
        per_face = np.where(np.isfinite(dist.per_face), dist.per_face, dist.max)
        per_face = np.where(self._flipped_faces, max(dist.max, 1.0) * 2.0, per_face)
        return np.where(inside, per_face[np.where(inside, face, 0)], 1.0)

    @cached_property
    def flipped_map(self) -> np.ndarray:
        face = self.image.face
        inside = face >= 0
        return inside & self._flipped_faces[np.where(inside, face, 0)]

    @property
    def n_flipped(self) -> int:
        return int(self._flipped_faces.sum())


@dataclass(eq=False)
class FlatView:
    """Flatten a surface and texture it from a volume, with a fast interactive path.

    Parameters
    ----------
    surface : Surface or MeshSurface
        Ruled, Coons or parametric surface, or a disk-topology triangle mesh (world
        coordinates; a mesh's ``(u, v)`` are its Tutte parameters, methods §10.2).
    volume : array-like or list of levels
        numpy / dask / zarr ``(Z, Y, X[, C])`` or a multiscale list (largest first).
    scale, translate, affine
        The volume layer's world transform (napari semantics).
    spec : FlattenSpec, optional
        What the view shows (default: parallel planes at 1 world unit per pixel).
    fill_value : float
    memory_budget : int, optional
        Bytes for the chunked extraction.
    preview_factor : float, default 1.0
        Drag frames (``preview=True``) are rasterized at ``pixel_size * preview_factor``
        (e.g. 2: a quarter of the pixels), the release frame at ``pixel_size``.

    Examples
    --------
    >>> import numpy as np
    >>> from napari_curved_sections import CoonsSurface, FlattenSpec
    >>> rows = [np.array([[z, 20 + 3 * np.sin(x / 9), x] for x in np.linspace(5, 45, 5)])
    ...         for z in (5.0, 15.0, 25.0)]
    >>> volume = np.random.default_rng(0).random((32, 40, 50))
    >>> view = FlatView(CoonsSurface(rows), volume, spec=FlattenSpec(pixel_size=1.0))
    >>> result = view.render()                  # exact: flattening + volume read
    >>> frame = view.render(focus=(0.4, 1.2), preview=True)  # drag frame: atlas only
    >>> frame.preview, frame.spec.focus
    (True, [0.4, 1.2])
    """

    surface: Surface
    volume: object
    scale: object = None
    translate: object = None
    affine: object = None
    spec: FlattenSpec = field(default_factory=FlattenSpec)
    fill_value: float = 0.0
    memory_budget: int | None = None
    preview_factor: float = 1.0

    def __post_init__(self):
        if not isinstance(self.surface, (Surface, MeshSurface)):
            raise ValueError(
                f"surface must be a Surface or MeshSurface, got {type(self.surface).__name__}"
            )
        self.spec = FlattenSpec.validated(self.spec)
        if self.spec.method == "ruled" and not isinstance(self.surface, RuledSurface):
            raise ValueError("the ruled unroll needs a RuledSurface; choose another method")
        self._samples: SurfaceSamples | None = None
        self._atlas: SurfaceTexture | None = None
        self._coarse = None
        self._planes: dict = {}

    # ---- caches -------------------------------------------------------------------------
    @property
    def is_mesh(self) -> bool:
        """True for a :class:`~.geometry.MeshSurface` (flattened by its plane sections)."""
        return isinstance(self.surface, MeshSurface)

    @property
    def samples(self) -> SurfaceSamples:
        """Surface samples at the spec's steps (cached normals/curvedness)."""
        steps = None if self.spec.steps is None else tuple(self.spec.steps)
        if self._samples is None or (steps is not None and steps != self._samples.steps):
            self._samples = SurfaceSamples(self.surface, steps)
            self._planes.clear()
        return self._samples

    def plane(self, roi=None, objective: str = "distortion") -> OptimalPlane:
        """Optimal plane of the whole surface, or of a ``(u, v)`` ROI polygon (cached per
        ROI and objective; measured at the default focus, so a drag reuses it)."""
        key = (None if roi is None else tuple(map(tuple, np.asarray(roi, float))), objective)
        if key not in self._planes:
            # a mesh: the curvedness heuristic over its faces (methods §10.2)
            source = self.surface if self.is_mesh else self.samples
            self._planes[key] = optimal_plane(source, roi=roi, objective=objective)
        return self._planes[key]

    def atlas(self) -> SurfaceTexture:
        """(u, v) texture atlas sampled once from the volume (for drag frames)."""
        if self._atlas is None:
            m = self.surface
            self._atlas = surface_texture(
                (m.vertices, m.faces, m.uv) if self.is_mesh else m,
                self.volume,
                order=self.spec.order,
                scale=self.scale,
                translate=self.translate,
                affine=self.affine,
                fill_value=self.fill_value,
                atlas_shape=self._atlas_shape(),
                memory_budget=self.memory_budget,
            )
        return self._atlas

    def _atlas_shape(self) -> tuple[int, int]:
        # about one texel per pixel of the flat image along each parameter direction
        px = self.spec.pixel_size
        if self.is_mesh:  # the Tutte disk: its diameter spans about the mesh's extent
            len_u = len_v = 2.0 * float(np.ptp(self.surface.vertices, axis=0).max())
        else:
            (len_u,), (len_v,) = isocurve_lengths(self.surface, samples=65, lines=1)
        return (
            int(np.clip(np.ceil(len_u / px), 16, _ATLAS_MAX)),
            int(np.clip(np.ceil(len_v / px), 16, _ATLAS_MAX)),
        )

    # ---- flattening ---------------------------------------------------------------------
    def focus(self, spec: FlattenSpec | None = None) -> tuple[float, float]:
        """The focus in ``(u, v)``: the ROI centroid, the spec's focus, or the centre."""
        s = spec or self.spec
        return default_focus(self.surface, s.focus, s.roi)

    def flatten(self, spec: FlattenSpec | None = None, *, coarse: bool = False):
        """Flatten with ``spec`` (default: the view's) -> ``(FlatMesh, plane)``.

        ``coarse``: the drag frame's cheaper radial flattening (coarser steps and Δθ
        within a frame budget); other methods are fast enough at full steps.
        """
        s = spec or self.spec
        if self.is_mesh:  # plane sections of the mesh, fast at full steps
            plane = None
            if s.method == "parallel" and s.normal is None:
                plane = self.plane(s.roi, s.objective_value)
            return flatten(self.surface, s, plane=plane), plane
        if s.method == "radial":
            if coarse:
                if self._coarse is None:
                    self._coarse = coarse_steps(self.surface, _DRAG_BUDGET_MS, focus=self.focus(s))
                c = self._coarse
                s = s.replace(dtheta=max(c.dtheta, s.dtheta_value), steps=list(c.steps))
            return flatten(self.surface, s), None
        if s.method == "parallel" and s.normal is None:
            plane = self.plane(s.roi, s.objective_value)
            return flatten(self.samples, s, plane=plane), plane
        return flatten(self.samples, s), None

    # ---- rendering ----------------------------------------------------------------------
    def preview_pixel_size(self, spec=None) -> float:
        """Pixel size of a drag frame for ``spec`` (default: the current one): the
        spec's ``pixel_size`` times ``preview_factor`` (never finer)."""
        s = self.spec if spec is None else spec
        return s.pixel_size * max(float(self.preview_factor), 1.0)

    def preview_image(self, flat, spec=None) -> FlatImage:
        """A drag frame's image of the flat mesh ``flat``: looked up in the (u, v) atlas
        at :meth:`preview_pixel_size`, no volume read; integer colour volumes keep their
        dtype."""
        image = _texture_from_atlas(
            flat,
            self.atlas(),
            pixel_size=self.preview_pixel_size(spec),
            fill_value=self.fill_value,
        )
        image.data = keep_dtype(image.data, flat_dtype(self.volume))
        return image

    def render(self, *, preview: bool = False, spec=None, **changes) -> FlatResult:
        """Flatten and texture.

        Parameters
        ----------
        preview : bool
            False: full steps and a fresh extraction from the volume at the exact 3D
            positions (what a release shows). True: coarse steps where the method has
            them, texture looked up in the (u, v) atlas — no volume read (a drag frame).
        spec : FlattenSpec, optional
            A whole new spec for this and later renders.
        **changes
            Fields of :class:`FlattenSpec` to change for this and later renders
            (e.g. ``focus=(u, v)``, ``phi=30``).
        """
        if spec is not None:
            self.spec = FlattenSpec.validated(spec)
        if changes:
            self.spec = self.spec.replace(**changes)
        s = self.spec
        flat, plane = self.flatten(s, coarse=preview)
        if preview:
            image = self.preview_image(flat, s)
        else:
            image = texture_from_spec(
                flat,
                self.volume,
                s,
                scale=self.scale,
                translate=self.translate,
                affine=self.affine,
                fill_value=self.fill_value,
                memory_budget=self.memory_budget,
            )
        return FlatResult(flat=flat, image=image, spec=s, preview=preview, plane=plane)

    def roi_from_flat(self, result: FlatResult, polygon_xy) -> np.ndarray:
        """Map a closed polygon drawn on ``result``'s flat view to a ``(u, v)`` ROI."""
        return roi_to_uv(result.flat, polygon_xy)

    def roi_report(self, result: FlatResult, roi_uv) -> dict:
        """Mean D inside the ROI and over the whole surface for one result."""
        mask = roi_face_mask(result.flat, roi_uv)
        return {"roi": result.distortion.region(mask), "surface": result.distortion.mean}


def texture_from_spec(
    flat,
    volume,
    spec,
    *,
    scale=None,
    translate=None,
    affine=None,
    memory_budget=None,
    level=None,
    fill_value=0,
) -> FlatImage:
    """Sample the flat image of ``flat`` with the pixel size, interpolation and slab of ``spec``.

    Parameters
    ----------
    flat : FlatMesh
    volume : array or list of arrays
        numpy / dask / zarr volume ``(Z, Y, X[, C])`` or a pyramid (largest first).
    spec : FlattenSpec or dict
        ``pixel_size`` (world units), ``order``, ``thickness``, ``slab``, ``offset``.
    scale, translate, affine
        The volume's napari world transform (level 0).
    memory_budget : int, optional
        Bytes, see :func:`~.sampling.extract_texture`.
    level : int, optional
        Pyramid level (default: chosen from the pixel size).
    fill_value : scalar
        Value of masked pixels.

    Returns
    -------
    FlatImage
        For an integer channel volume (e.g. uint8 RGB) ``data`` keeps the volume dtype:
        interpolated values are rounded and clipped (:func:`~.sampling.colour.keep_dtype`).
    """
    spec = FlattenSpec.validated(spec)
    image = extract_texture(
        flat,
        volume,
        pixel_size=spec.pixel_size,
        order=spec.order,
        scale=scale,
        translate=translate,
        affine=affine,
        fill_value=fill_value,
        thickness=spec.thickness,
        slab=spec.slab,
        offset=spec.offset,
        memory_budget=memory_budget,
        level=level,
    )
    image.data = keep_dtype(image.data, flat_dtype(volume))
    return image
