"""Field types shared by the validated models (:class:`~.spec.FlattenSpec`, the document).

Types are strict: a JSON integer is accepted where a float is expected, but booleans are
never numbers and strings are never parsed; every number is finite and bounded
(``|x| <= MAX_ABS``). Vectors accept lists, tuples and 1-D numpy arrays (console callers
pass those) and are stored as lists of Python floats, so a JSON round trip is bit-exact.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, StringConstraints

#: Bound on every coordinate, length and step (world units): far beyond any scanner.
MAX_ABS = 1e9
MAX_NAME = 128
#: Most vertices of a region-of-interest polygon.
MAX_ROI_POINTS = 10_000


def _as_list(value):
    """Tuples and numpy arrays as lists of Python scalars (strictness stays per element)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, tuple):
        value = list(value)
    if isinstance(value, list):
        return [
            x.item() if isinstance(x, np.floating | np.integer) else _as_list(x) for x in value
        ]
    return value


Name = Annotated[
    str,
    StringConstraints(
        strict=True, min_length=1, max_length=MAX_NAME, pattern=r"^[^\x00-\x1f\x7f]+$"
    ),
]
Coord = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-MAX_ABS, le=MAX_ABS)]
Positive = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0, le=MAX_ABS)]
NonNegative = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0, le=MAX_ABS)]
Degrees = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-360.0, le=360.0)]
Vec3 = Annotated[list[Coord], BeforeValidator(_as_list), Field(min_length=3, max_length=3)]
Pair = Annotated[list[Coord], BeforeValidator(_as_list), Field(min_length=2, max_length=2)]
Steps = Annotated[list[Positive], BeforeValidator(_as_list), Field(min_length=2, max_length=2)]
Polygon = Annotated[
    list[Pair], BeforeValidator(_as_list), Field(min_length=3, max_length=MAX_ROI_POINTS)
]
Order = Annotated[int, Field(strict=True, ge=0, le=1)]  # 0 nearest, 1 linear; no bool
Color = Annotated[
    str, StringConstraints(strict=True, pattern=r"^#[0-9a-fA-F]{6}([0-9a-fA-F]{2})?$")
]


class StrictModel(BaseModel):
    """Base of the validated models: unknown keys refused, strict types, no NaN."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)
