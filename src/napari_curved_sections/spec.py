"""What defines a flat view: :class:`FlattenSpec`, the one validated model.

The same object is the flat view's settings (:class:`~.flatview.FlatView`), the
``flatten`` entry of a surface in a ``*.curved.json`` document, the JSON stored in a flat
layer's metadata, and what the flatten widget and the batch CLI fill in (their controls
and flags carry the field names). :func:`napari_curved_sections.flatten` runs it.

Names, one per concept:

- ``focus``: surface parameters ``(u, v)`` of the point where distortion is least.
- ``normal`` and ``phi``: the parallel planes' normal ``N_p`` and its rotation ``φ``.
- ``reference``: the radial planes' θ = 0 direction ``V_a`` (only there).
- ``steps``: the parameter steps ``(du, dv)`` of the flat mesh (its density).
- ``roi``: a region of interest in surface parameters; the plane is optimal for it and
  the focus is its area centroid.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import ConfigDict, Field, ValidationError, model_validator

from ._schema import (
    Coord,
    Degrees,
    NonNegative,
    Order,
    Pair,
    Polygon,
    Positive,
    Steps,
    StrictModel,
    Vec3,
)

__all__ = ["APPLIES", "METHODS", "FlattenSpec"]

METHODS = ("parallel", "radial", "ruled", "bennis")

#: which optional fields apply to which method (``None`` elsewhere)
APPLIES = {
    "focus": ("parallel", "radial", "bennis"),
    "roi": ("parallel", "radial", "bennis"),
    "normal": ("parallel",),
    "objective": ("parallel",),
    "phi": ("parallel",),
    "reference": ("radial",),
    "dtheta": ("radial",),
}

Dtheta = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0, le=45.0)]


class FlattenSpec(StrictModel):
    """How a surface is flattened and its flat image sampled (immutable, validated).

    Attributes
    ----------
    method : {"parallel", "radial", "ruled", "bennis"}
        ``"ruled"`` (exact unroll) needs a ruled surface.
    pixel_size : float
        Flat-image pixel size, world units, > 0.
    focus : [u, v], optional
        Surface parameters of the focus (parallel, radial, bennis); default the ROI's
        centroid, else the centre of the parameter domain
        (:func:`~.flatten.default_focus`).
    normal : [z, y, x], optional
        Plane normal ``N_p`` (parallel); default the optimal plane (methods §4.5).
    objective : {"distortion", "curvedness"}, optional
        How the optimal plane is chosen when ``normal`` is not given (parallel):
        ``"distortion"`` (default) the plane with the least measured mean ``D``,
        ``"curvedness"`` the thesis's heuristic (see :func:`~.flatten.optimal_plane`).
    phi : float, optional
        Plane rotation, degrees (parallel; default 0): without ``normal``,
        ``N_p(φ) = cos φ·u_1 + sin φ·u_2`` of the optimal plane; with ``normal``, that
        normal turned by ``φ`` about the surface normal at the focus.
    reference : float or [z, y, x], optional
        Radial θ = 0 direction ``V_a``: an angle in degrees from the default, or a vector.
    dtheta : float, optional
        Radial angular step, degrees, in ``(0, 45]`` (default 0.5, full quality).
    steps : [du, dv], optional
        Parameter steps of the flat mesh (``ruled``: ``du`` is the step in ``t``);
        default about 20,000 triangles.
    order : {0, 1}
        Texture interpolation: 0 nearest, 1 trilinear.
    thickness : float
        Slab thickness along the surface normal, world units (0 = the surface only).
    slab : {"mean", "max", "min"}
        How slab samples combine; per channel for colour and multichannel volumes (a
        colour MIP takes the brightest R, G and B independently, see
        :mod:`~napari_curved_sections.sampling.colour`).
    offset : float
        Shift of the sampled surface along its normal, world units.
    roi : list of [u, v], optional
        Closed polygon (3 or more vertices) in surface parameters: the plane is optimal
        for the region and the focus is its centroid (parallel, radial, bennis).

    Examples
    --------
    >>> spec = FlattenSpec(method="radial", pixel_size=0.5, dtheta=1.0)
    >>> spec.replace(reference=30.0).reference
    30.0
    >>> FlattenSpec.model_validate_json(spec.model_dump_json()) == spec
    True
    """

    model_config = ConfigDict(frozen=True)

    method: Literal["parallel", "radial", "ruled", "bennis"] = "parallel"
    pixel_size: Positive = 1.0
    focus: Pair | None = None
    normal: Vec3 | None = None
    objective: Literal["distortion", "curvedness"] | None = None
    phi: Degrees | None = None
    reference: Degrees | Vec3 | None = None
    dtheta: Dtheta | None = None
    steps: Steps | None = None
    order: Order = 1
    thickness: NonNegative = 0.0
    slab: Literal["mean", "max", "min"] = "mean"
    offset: Coord = 0.0
    roi: Polygon | None = None

    @model_validator(mode="after")
    def _consistent(self):
        for name, methods in APPLIES.items():
            if getattr(self, name) is not None and self.method not in methods:
                raise ValueError(
                    f"{name} applies to method {' or '.join(map(repr, methods))} only, not "
                    f"{self.method!r}; remove it"
                )
        for name in ("normal", "reference"):
            vec = getattr(self, name)
            if isinstance(vec, list) and not np.linalg.norm(vec) > 0:
                raise ValueError(f"{name} must be a non-zero vector")
        return self

    # ---- values with their defaults ------------------------------------------------------
    @property
    def phi_value(self) -> float:
        """``phi`` in degrees, 0 when unset."""
        return 0.0 if self.phi is None else float(self.phi)

    @property
    def objective_value(self) -> str:
        """``objective``, ``"distortion"`` when unset."""
        return self.objective or "distortion"

    @property
    def dtheta_value(self) -> float:
        """``dtheta`` in degrees, 0.5 (full quality) when unset."""
        return 0.5 if self.dtheta is None else float(self.dtheta)

    # ---- changing ------------------------------------------------------------------------
    def replace(self, **changes) -> FlattenSpec:
        """A validated copy with ``changes`` (``ValueError`` naming a bad field).

        Changing ``method`` drops the fields that do not apply to the new method (e.g.
        ``phi`` when going from parallel to radial planes) unless they are given again.
        """
        data = self.model_dump()
        if "method" in changes:
            for name, methods in APPLIES.items():
                if changes["method"] not in methods and name not in changes:
                    data[name] = None
        data.update(changes)
        return type(self).validated(data)

    @classmethod
    def validated(cls, data) -> FlattenSpec:
        """``data`` (a FlattenSpec, a mapping or JSON text) as a FlattenSpec.

        Raises
        ------
        ValueError
            One line naming each bad field (``pixel_size: ...``).
        """
        if isinstance(data, cls):
            return data
        try:
            if isinstance(data, str | bytes):
                return cls.model_validate_json(data)
            return cls.model_validate(data)
        except ValidationError as exc:
            problems = "; ".join(
                f"{'.'.join(str(p) for p in e['loc']) or 'spec'}: "
                f"{e['msg'].removeprefix('Value error, ')}"
                for e in exc.errors(include_url=False)
            )
            raise ValueError(f"invalid flattening: {problems}") from None
