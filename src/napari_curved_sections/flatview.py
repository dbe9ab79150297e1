"""A surface's flat view over a volume: one object for the whole flatten → texture loop.

This is the model behind the flat-view widget (and usable from the console): it keeps
what is expensive to rebuild (surface samples, the radial flattener, a (u, v) texture
atlas sampled once from the volume) so that moving the focus or turning the plane
re-flattens at interactive rates without reading the volume (SPEC §4.8), and it produces
the exact result — a fresh flattening at full steps and a fresh extraction — on release.
No napari import.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from .flatten import (
    Distortion,
    FlatMesh,
    OptimalPlane,
    SurfaceSamples,
    coarse_steps,
    distortion,
    flatten_bennis,
    flatten_parallel,
    flatten_radial,
    flatten_ruled,
    optimal_plane,
    roi_face_mask,
    roi_to_uv,
)
from .geometry import RuledSurface, Surface
from .sampling import FlatImage, SurfaceTexture, extract_texture, surface_texture
from .sampling import texture_from_atlas as _texture_from_atlas

METHODS = ("parallel", "radial", "ruled", "bennis")
# Atlas resolution cap per direction for the interactive (no volume read) path.
_ATLAS_MAX = 1024
# Frame budget for the coarse radial flattening while dragging (ms).
_DRAG_BUDGET_MS = 15.0


@dataclass(frozen=True)
class FlatSettings:
    """Everything that defines a flat view (serializable; see :mod:`.io`).

    Attributes
    ----------
    method : {"parallel", "radial", "ruled", "bennis"}
    focus : (float, float) or None
        Surface parameters ``(u, v)``; None: the centre of the parameter rectangle.
    angle : float
        Degrees. Parallel planes: ``φ`` rotating ``N_p`` within ``(u_1, u_2)`` of the
        optimal plane; radial planes: the reference direction's angle about the normal.
    normal : tuple of 3 floats or None
        Explicit plane normal for parallel planes (None: optimal plane).
    dtheta : float
        Angular step of radial planes, degrees (0.5 = full quality).
    pixel_size : float
        Flat image pixel, world units (mm).
    order : {0, 1}
        Nearest or trilinear sampling.
    thickness, slab, offset
        Thick-slab integration along the normal (see :func:`.extract_texture`).
    roi : tuple of (u, v) pairs or None
        Region of interest in surface parameters: the plane is optimal for it, the
        focus its centroid.
    """

    method: str = "parallel"
    focus: tuple[float, float] | None = None
    angle: float = 0.0
    normal: tuple[float, float, float] | None = None
    dtheta: float = 0.5
    pixel_size: float = 1.0
    order: int = 1
    thickness: float = 0.0
    slab: str = "mean"
    offset: float = 0.0
    roi: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")


@dataclass(eq=False)
class FlatResult:
    """One rendering of a flat view.

    Attributes
    ----------
    flat : FlatMesh
    image : FlatImage
        Texture (from the volume, or from the atlas when ``preview``).
    settings : FlatSettings
    preview : bool
        True for the coarse, atlas-textured drag frame.
    plane : OptimalPlane or None
    distortion : Distortion
        Computed on first access (a drag frame that is not inspected never pays for it).
    distortion_map : ndarray, shape (H, W), float64
        ``D`` of the face under each pixel; 1.0 outside the mesh (black = isometric),
        never NaN. Flipped faces carry twice the maximum so they stand out; see
        ``flipped_map``.
    flipped_map : ndarray of bool, shape (H, W)
        Pixels on flipped (folded-over) faces.
    """

    flat: FlatMesh
    image: FlatImage
    settings: FlatSettings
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
    surface : Surface
        Ruled, Coons or parametric surface (world coordinates).
    volume : array-like or list of levels
        numpy / dask / zarr ``(Z, Y, X[, C])`` or a multiscale list (largest first).
    scale, translate, affine
        The volume layer's world transform (napari semantics).
    settings : FlatSettings, optional
    steps : (float, float), optional
        Full-quality parameter steps (default: about 20,000 triangles).
    fill_value : float
    memory_budget : int, optional
        Bytes for the chunked extraction.
    preview_factor : float, default 1.0
        Drag frames (``preview=True``) are rasterized at ``pixel_size * preview_factor``
        (e.g. 2: a quarter of the pixels), the release frame at ``pixel_size``.

    Examples
    --------
    >>> view = FlatView(surface, volume, scale=(2.5, 1.7, 1.7))      # doctest: +SKIP
    >>> result = view.render()                   # exact: flattening + volume read
    >>> frame = view.render(focus=(0.4, 1.2), preview=True)  # drag frame: atlas only
    """

    surface: Surface
    volume: object
    scale: object = None
    translate: object = None
    affine: object = None
    settings: FlatSettings = field(default_factory=FlatSettings)
    steps: tuple[float, float] | None = None
    fill_value: float = 0.0
    memory_budget: int | None = None
    preview_factor: float = 1.0

    def __post_init__(self):
        if not isinstance(self.surface, Surface):
            raise ValueError(f"surface must be a Surface, got {type(self.surface).__name__}")
        if self.settings.method == "ruled" and not isinstance(self.surface, RuledSurface):
            raise ValueError("the ruled unroll needs a RuledSurface; choose another method")
        self._samples: SurfaceSamples | None = None
        self._atlas: SurfaceTexture | None = None
        self._coarse = None
        self._planes: dict = {}

    # ---- caches -------------------------------------------------------------------------
    @property
    def samples(self) -> SurfaceSamples:
        """Surface samples at full steps (cached normals/curvedness)."""
        if self._samples is None:
            self._samples = SurfaceSamples(self.surface, self.steps)
        return self._samples

    def plane(self, roi=None) -> OptimalPlane:
        """Optimal plane of the whole surface, or of a ``(u, v)`` ROI polygon (cached)."""
        key = None if roi is None else tuple(map(tuple, np.asarray(roi, float)))
        if key not in self._planes:
            self._planes[key] = optimal_plane(self.samples, roi=roi)
        return self._planes[key]

    def atlas(self) -> SurfaceTexture:
        """(u, v) texture atlas sampled once from the volume (for drag frames)."""
        if self._atlas is None:
            self._atlas = surface_texture(
                self.surface,
                self.volume,
                order=self.settings.order,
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
        u = np.linspace(*self.surface.u_range, 65)
        v = np.linspace(*self.surface.v_range, 65)
        mid_u = 0.5 * sum(self.surface.u_range)
        mid_v = 0.5 * sum(self.surface.v_range)
        len_u = np.linalg.norm(np.diff(self.surface(u, mid_v), axis=0), axis=1).sum()
        len_v = np.linalg.norm(np.diff(self.surface(mid_u, v), axis=0), axis=1).sum()
        px = self.settings.pixel_size
        return (
            int(np.clip(np.ceil(len_u / px), 16, _ATLAS_MAX)),
            int(np.clip(np.ceil(len_v / px), 16, _ATLAS_MAX)),
        )

    # ---- flattening ---------------------------------------------------------------------
    def focus(self, settings: FlatSettings | None = None) -> tuple[float, float]:
        """The focus in ``(u, v)``: the ROI centroid, the settings' focus, or the centre."""
        s = settings or self.settings
        if s.roi is not None:
            return tuple(self.plane(s.roi).focus)
        if s.focus is not None:
            return (float(s.focus[0]), float(s.focus[1]))
        return (0.5 * sum(self.surface.u_range), 0.5 * sum(self.surface.v_range))

    def flatten(self, settings: FlatSettings | None = None, *, coarse: bool = False):
        """Flatten with ``settings`` (default: the view's) -> ``(FlatMesh, plane)``."""
        s = settings or self.settings
        focus = self.focus(s)
        if s.method == "ruled":
            return flatten_ruled(self.surface), None
        if s.method == "bennis":
            return flatten_bennis(self.samples, focus), None
        if s.method == "radial":
            if coarse:
                if self._coarse is None:
                    self._coarse = coarse_steps(self.surface, _DRAG_BUDGET_MS, focus=focus)
                c = self._coarse
                flat = flatten_radial(
                    self.surface,
                    focus,
                    dtheta=max(c.dtheta, s.dtheta),
                    reference=s.angle,
                    steps=c.steps,
                )
            else:
                flat = flatten_radial(
                    self.surface, focus, dtheta=s.dtheta, reference=s.angle, steps=self.steps
                )
            return flat, None
        if s.normal is not None:
            return flatten_parallel(self.samples, focus, normal=s.normal, angle=s.angle), None
        plane = self.plane(s.roi)
        return flatten_parallel(self.samples, focus, normal=plane, angle=s.angle), plane

    # ---- rendering ----------------------------------------------------------------------
    def render(self, *, preview: bool = False, **changes) -> FlatResult:
        """Flatten and texture.

        Parameters
        ----------
        preview : bool
            False: full steps and a fresh extraction from the volume at the exact 3D
            positions (what a release shows). True: coarse steps where the method has
            them, texture looked up in the (u, v) atlas — no volume read (a drag frame).
        **changes
            Fields of :class:`FlatSettings` to change for this and later renders
            (e.g. ``focus=(u, v)``, ``angle=30``).
        """
        if changes:
            self.settings = replace(self.settings, **changes)
        s = self.settings
        flat, plane = self.flatten(s, coarse=preview)
        if preview:
            image = _texture_from_atlas(
                flat,
                self.atlas(),
                pixel_size=s.pixel_size * max(float(self.preview_factor), 1.0),
                fill_value=self.fill_value,
            )
        else:
            image = extract_texture(
                flat,
                self.volume,
                pixel_size=s.pixel_size,
                order=s.order,
                scale=self.scale,
                translate=self.translate,
                affine=self.affine,
                fill_value=self.fill_value,
                thickness=s.thickness,
                slab=s.slab,
                offset=s.offset,
                memory_budget=self.memory_budget,
            )
        return FlatResult(flat=flat, image=image, settings=s, preview=preview, plane=plane)

    def roi_from_flat(self, result: FlatResult, polygon_xy) -> np.ndarray:
        """Map a closed polygon drawn on ``result``'s flat view to a ``(u, v)`` ROI."""
        return roi_to_uv(result.flat, polygon_xy)

    def roi_report(self, result: FlatResult, roi_uv) -> dict:
        """Mean D inside the ROI and over the whole surface for one result."""
        mask = roi_face_mask(result.flat, roi_uv)
        return {"roi": result.distortion.region(mask), "surface": result.distortion.mean}
