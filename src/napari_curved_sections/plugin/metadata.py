"""Versioned, validated layer metadata: one model per layer role, under one key.

Every layer the plugin creates or understands carries ``layer.metadata[METADATA_KEY]``, a
plain dict that round-trips through one pydantic model (``Model.from_layer`` /
``model.to_metadata()``), napari-threedee style. The dict is what napari saves and copies;
the model is what the code reads, so a malformed entry fails once with a message naming
the layer, the field and the fix (:func:`validate_layer`).

Roles (``_constants.ROLE_*``): ``volume`` (an image the surfaces sample), ``marker_curve``
(a Points layer of ordered control points, world ``(z, y, x)``), ``curve_display`` (the
thick 3D spline path of one curve), ``slice_crossings`` (where curves cross the current
slice), ``surface`` (a textured Surface layer; its model holds everything needed to
rebuild the core surface without the viewer: :meth:`SurfaceMeta.to_surface`, the same
:func:`~napari_curved_sections.geometry.meshes.build_surface` a live link uses) and
``flat_view``.

Every layer a flat view draws (flattened image, distortion map, directions, lines of
distance preservation, boundary, focus, ROI and measurement shapes) carries one
:class:`FlatViewMeta`: which surface and volume layer it comes from, the flattening
settings, and the pixel grid of its flat image — flat coordinates ``(row, col)`` in world
units (mm), pixel ``(i, j)`` centre at ``origin + (i, j) * pixel_size``, drawn in the flat
canvas at ``anchor + flat``. The live pixel → 3D map (:meth:`FlatImage.to_world
<napari_curved_sections.FlatImage.to_world>`) is the controller's
(:func:`~.flat.flat_view_of`); the model alone is enough to rebuild it with
:attr:`FlatViewMeta.spec` on the surface of ``surface_layer``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from .._constants import (
    METADATA_KEY,
    METADATA_VERSION,
    ROLE_CURVE_DISPLAY,
    ROLE_FLAT_VIEW,
    ROLE_MARKER_CURVE,
    ROLE_SLICE_CROSSINGS,
    ROLE_SURFACE,
    ROLE_VOLUME,
)
from ..geometry.meshes import build_surface
from ..spec import FlattenSpec

__all__ = [
    "FLAT_KINDS",
    "CurveDisplayMeta",
    "FlatViewMeta",
    "MarkerCurveMeta",
    "SliceCrossingsMeta",
    "SurfaceMeta",
    "VolumeMeta",
    "from_layer",
    "role_of",
    "validate_layer",
]


class _Meta(BaseModel):
    """Common fields: the model version and the layer role."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    version: Literal[1] = METADATA_VERSION
    role: str

    @classmethod
    def from_layer(cls, layer) -> _Meta:
        """The model stored on ``layer``; ``ValueError`` naming what is wrong otherwise."""
        model = from_layer(layer)
        if not isinstance(model, cls):
            raise ValueError(
                f"layer {_name(layer)!r} has role {model.role!r}, expected "
                f"{cls.model_fields['role'].default!r}"
            )
        return model

    def to_metadata(self) -> dict[str, Any]:
        """The plain dict stored under ``layer.metadata[METADATA_KEY]``."""
        return self.model_dump(mode="json")

    def write(self, layer) -> None:
        """Store this model on ``layer`` (other metadata keys are kept)."""
        layer.metadata = {**layer.metadata, METADATA_KEY: self.to_metadata()}


class VolumeMeta(_Meta):
    """An image layer the surfaces sample (optional: any 3D image works)."""

    role: Literal["volume"] = ROLE_VOLUME
    source: str | None = None
    header: dict[str, Any] | None = None  # a scan's header facts (the scan readers)


class MarkerCurveMeta(_Meta):
    """A Points layer whose points, in order, are the control points of one curve.

    Attributes
    ----------
    curve : str or None
        A stable label of the curve (the sample's curve name); the layer name is the
        user-facing, editable name.
    source : {"points", "shapes"}
        How the curve was made: clicked points, or the vertices of a Shapes path.
    insert : {"nearest", "append"}
        Where a newly added point goes: between the neighbours where it lengthens the
        curve least (default) or at the end.
    """

    role: Literal["marker_curve"] = ROLE_MARKER_CURVE
    curve: str | None = None
    source: Literal["points", "shapes"] = "points"
    insert: Literal["nearest", "append"] = "nearest"


class CurveDisplayMeta(_Meta):
    """The Shapes layer drawing one curve's spline as a thick 3D path."""

    role: Literal["curve_display"] = ROLE_CURVE_DISPLAY
    curve_layer: str = Field(description="name of the marker-curve layer shown")


class SliceCrossingsMeta(_Meta):
    """The Points layer marking where every curve crosses the current slice."""

    role: Literal["slice_crossings"] = ROLE_SLICE_CROSSINGS


class SurfaceMeta(_Meta):
    """A textured Surface layer built from marker curves and a volume.

    The control points are a snapshot of the curves at the last successful build, in world
    coordinates, so the surface can be rebuilt from the metadata alone.

    Attributes
    ----------
    kind : {"ruled", "coons"}
    curve_layers : list of str
        Names of the marker-curve layers, in surface order (one for a ruled surface).
    volume_layer : str
        Name of the sampled image layer.
    control_points : list of (n_i, 3) lists
        World ``(z, y, x)`` control points of each curve, as used (before Coons
        auto-orientation).
    width, theta : float or None
        Ruled surfaces: width (world units) and ruling rotation (degrees).
    reversed : list of bool
        Coons surfaces: which curves were flipped by the automatic orientation.
    spacing : float
        Target vertex spacing (world units) of the mesh.
    order : {0, 1}
        Interpolation of the texture: nearest or trilinear.
    mesh_shape : (int, int)
        ``(nu, nv)`` of the regular parameter grid: vertex ``i * nv + j`` is at
        ``(u_i, v_j)``, so the per-vertex texture reshaped to ``mesh_shape`` is the
        ``(u, v)`` atlas.
    """

    role: Literal["surface"] = ROLE_SURFACE
    kind: Literal["ruled", "coons"]
    curve_layers: list[str] = Field(min_length=1)
    volume_layer: str
    control_points: list[list[Annotated[list[float], Field(min_length=3, max_length=3)]]]
    width: float | None = Field(default=None, gt=0)
    theta: float | None = None
    reversed: list[bool] = Field(default_factory=list)
    spacing: float = Field(gt=0)
    order: Literal[0, 1] = 1
    mesh_shape: tuple[int, int] = (0, 0)

    def to_surface(self):
        """Rebuild the core surface (``RuledSurface`` or ``CoonsSurface``) from the model."""
        pts = [np.asarray(p, dtype=float) for p in self.control_points]
        width = 40.0 if self.width is None else self.width
        surface, _ = build_surface(self.kind, pts, width=width, theta=self.theta or 0.0)
        return surface


_ANY = TypeAdapter(
    Annotated[
        VolumeMeta | MarkerCurveMeta | CurveDisplayMeta | SliceCrossingsMeta | SurfaceMeta,
        Field(discriminator="role"),
    ]
)
_ROLES = (
    ROLE_VOLUME,
    ROLE_MARKER_CURVE,
    ROLE_CURVE_DISPLAY,
    ROLE_SLICE_CROSSINGS,
    ROLE_SURFACE,
    ROLE_FLAT_VIEW,
)


#: what a flat-view layer shows
FLAT_KINDS = (
    "image",
    "channel",
    "distortion",
    "folded",
    "directions",
    "lines",
    "boundary",
    "focus",
    "roi",
    "measure",
    "pick",
    "overlays",
)


class FlatViewMeta(_Meta):
    """Link of a flat-view layer to its surface, volume and pixel → 3D map.

    Attributes
    ----------
    kind : str
        One of :data:`FLAT_KINDS`.
    view_id : str
        Id of the live flat view (``flat_view_of`` finds it).
    surface_layer, volume_layer : str
        Names of the textured Surface layer and of the sampled Image layer.
    spec : FlattenSpec
        Everything that defines the render (method, focus, plane, ROI, steps, pixel size,
        slab), the same model a session document stores.
    focus : (float, float)
        The focus ``(u, v)`` the render used (``spec.focus``, or the default it resolved
        to: the ROI's centroid or the centre of the domain).
    pixel_size : float
        Flat image pixel (world units).
    origin : (float, float)
        Flat ``(row, col)`` of the centre of pixel ``(0, 0)``.
    anchor : (float, float)
        Offset of the flat frame in the flat canvas (canvas = anchor + flat).
    shape : (int, int)
        Flat image ``(H, W)``.
    distortion_mean, distortion_max : float
        Whole-surface area-weighted mean and maximum D of the render.
    n_flipped : int
        Folded-over (flipped) triangles.
    preview : bool
        True while the layers show a coarse drag frame.
    channels : list of str
        Names of the extra channel layers sampled with the volume.
    rotate : {0, 90, 180, 270}
        Display rotation of the flat view, degrees counter-clockwise on screen.
    flip : bool
        Display mirrored left-right (after the rotation).
    """

    role: Literal["flat_view"] = ROLE_FLAT_VIEW
    kind: Literal[FLAT_KINDS]
    view_id: str
    surface_layer: str
    volume_layer: str
    spec: FlattenSpec = Field(default_factory=FlattenSpec)
    focus: tuple[float, float] | None = None
    pixel_size: float = Field(gt=0)
    origin: tuple[float, float] = (0.0, 0.0)
    anchor: tuple[float, float] = (0.0, 0.0)
    shape: tuple[int, int] = (0, 0)
    distortion_mean: float = 1.0
    distortion_max: float = 1.0
    n_flipped: int = Field(default=0, ge=0)
    preview: bool = False
    channels: list[str] = Field(default_factory=list)
    rotate: Literal[0, 90, 180, 270] = 0
    flip: bool = False

    @classmethod
    def from_layer(cls, layer) -> FlatViewMeta:
        """The model stored on ``layer``; ``ValueError`` naming the layer otherwise."""
        name = getattr(layer, "name", "<metadata>")
        meta = layer if isinstance(layer, dict) else getattr(layer, "metadata", None)
        entry = meta.get(METADATA_KEY) if isinstance(meta, dict) else None
        if not isinstance(entry, dict) or entry.get("role") != ROLE_FLAT_VIEW:
            raise ValueError(
                f"layer {name!r} is not a flat-view layer (no {METADATA_KEY!r} metadata "
                f"with role {ROLE_FLAT_VIEW!r}); draw on the flat view of a surface"
            )
        from pydantic import ValidationError

        try:
            return cls.model_validate(entry)
        except ValidationError as exc:
            problems = "; ".join(
                f"{'.'.join(str(p) for p in e['loc']) or 'entry'}: {e['msg']}"
                for e in exc.errors()
            )
            raise ValueError(f"layer {name!r}: invalid flat_view metadata ({problems})") from None


_FLAT = TypeAdapter(FlatViewMeta)


def _adapter(role: str):
    """The model that validates ``role``."""
    if role == ROLE_FLAT_VIEW:
        return _FLAT
    return _ANY


def _name(layer) -> str:
    return getattr(layer, "name", "<metadata>")


def role_of(layer) -> str | None:
    """The role stored on ``layer`` without validating the rest (None when absent)."""
    entry = getattr(layer, "metadata", {}).get(METADATA_KEY)
    return entry.get("role") if isinstance(entry, dict) else None


def from_layer(layer):
    """Parse ``layer.metadata[METADATA_KEY]`` into its model.

    Parameters
    ----------
    layer : napari.layers.Layer or dict
        A layer, or a metadata dict (the whole ``layer.metadata``).

    Returns
    -------
    VolumeMeta, MarkerCurveMeta, CurveDisplayMeta, SliceCrossingsMeta, SurfaceMeta or
    FlatViewMeta

    Raises
    ------
    ValueError
        No entry, an unknown role, a newer version, or invalid fields — the message names
        the layer and each bad field.
    """
    meta = layer if isinstance(layer, dict) else getattr(layer, "metadata", None)
    name = _name(layer)
    if not isinstance(meta, dict) or METADATA_KEY not in meta:
        raise ValueError(
            f"layer {name!r} has no {METADATA_KEY!r} metadata; it was not made by "
            "napari-curved-sections (use viewer_api.add_marker_curve to make a curve layer)"
        )
    entry = meta[METADATA_KEY]
    if not isinstance(entry, dict):
        raise ValueError(
            f"layer {name!r}: metadata[{METADATA_KEY!r}] must be a dict, got "
            f"{type(entry).__name__}"
        )
    version = entry.get("version", METADATA_VERSION)
    if not isinstance(version, int) or version > METADATA_VERSION:
        raise ValueError(
            f"layer {name!r}: metadata version {version!r} is not supported (this release "
            f"reads version <= {METADATA_VERSION}); upgrade napari-curved-sections"
        )
    if entry.get("role") not in _ROLES:
        raise ValueError(
            f"layer {name!r}: unknown metadata role {entry.get('role')!r}; expected one of "
            f"{list(_ROLES)}"
        )
    try:
        return _adapter(entry["role"]).validate_python(entry)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in err['loc'][1:]) or 'entry'}: {err['msg']}"
            for err in exc.errors()
        )
        role = entry["role"]
        raise ValueError(f"layer {name!r}: invalid {role} metadata ({problems})") from None


def validate_layer(layer, role: str | None = None, *, layer_type: str | None = None):
    """Check a layer's type and metadata; return its model.

    Parameters
    ----------
    layer : napari.layers.Layer
    role : str, optional
        Required role (one of ``_constants.ROLE_*``).
    layer_type : str, optional
        Required napari layer class name, e.g. ``"Points"``.

    Raises
    ------
    ValueError
        With a message naming the layer and the mismatch.
    """
    if layer_type is not None and type(layer).__name__ != layer_type:
        raise ValueError(
            f"layer {_name(layer)!r} is a {type(layer).__name__} layer; a {layer_type} layer "
            "is needed"
        )
    model = from_layer(layer)
    if role is not None and model.role != role:
        raise ValueError(f"layer {_name(layer)!r} has role {model.role!r}, expected {role!r}")
    return model
