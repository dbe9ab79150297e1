"""Layer metadata of the flat-view layers: one validated model, :class:`FlatViewMeta`.

Every layer a flat view draws (flattened image, distortion map, directions, lines of
distance preservation, boundary, focus, ROI and measurement shapes) carries
``layer.metadata[METADATA_KEY]`` = ``FlatViewMeta(...).to_metadata()``: which surface and
volume layer it comes from, the flattening settings, and the pixel grid of its flat image
— flat coordinates ``(row, col)`` in world units (mm), pixel ``(i, j)`` centre at
``origin + (i, j) * pixel_size``, drawn in the flat canvas at ``anchor + flat``. The live
pixel → 3D map (:meth:`FlatImage.to_world <napari_curved_sections.FlatImage.to_world>`)
is the controller's (:func:`~.flat.flat_view_of`); the model alone is enough to rebuild it
with :attr:`FlatViewMeta.spec` on the surface of ``surface_layer``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from .._constants import METADATA_KEY, ROLE_FLAT_VIEW
from ..spec import FlattenSpec
from .metadata import _Meta

__all__ = ["FLAT_KINDS", "FlatViewMeta"]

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
