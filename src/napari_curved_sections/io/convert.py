"""Conversions between live geometry objects and a :class:`~.document.Document`.

``document_from_objects`` records :class:`MarkerCurve`, :class:`RuledSurface` and
:class:`CoonsSurface` objects (world units, ``(z, y, x)``); ``Document.build_surfaces``
turns a document back into objects. ``document_for_phantom`` is the sample session on the
small built-in phantom.
"""

from __future__ import annotations

import numpy as np

from ..geometry import CoonsSurface, MarkerCurve, RuledSurface
from .document import Document, DocumentError, FlattenSpec

__all__ = ["document_for_phantom", "document_from_objects"]


def document_from_objects(
    curves: dict,
    surfaces: dict | None = None,
    *,
    flatten: dict | None = None,
    colors: dict | None = None,
    steps: dict | None = None,
    units: str = "mm",
) -> Document:
    """Record curves and surfaces as a validated document.

    Parameters
    ----------
    curves : dict of str to MarkerCurve or array_like (n, 3)
        Named marker curves, world units ``(z, y, x)``.
    surfaces : dict of str to RuledSurface or CoonsSurface, optional
        Named surfaces. Each surface's curves are matched to ``curves`` by identity or by
        equal control points (either direction: a Coons surface stores auto-reversed
        copies); a curve not found is added as ``"<surface>/curve<k>"``.
    flatten : dict of str to FlattenSpec or dict, optional
        Flattening definition per surface name.
    colors : dict of str to str, optional
        ``"#rrggbb[aa]"`` per curve name.
    steps : dict of str to (float, float), optional
        Display mesh steps ``(du, dv)`` per surface name.
    units : str
        World unit.

    Returns
    -------
    Document

    Raises
    ------
    DocumentError
        If a value is invalid (the message names the field) or a surface is of a type
        a document cannot hold (e.g. a ParametricSurface, which wraps code).
    """
    surfaces = dict(surfaces or {})
    flatten = dict(flatten or {})
    colors = dict(colors or {})
    steps = dict(steps or {})
    unknown = (set(flatten) | set(steps)) - set(surfaces)
    if unknown:
        raise DocumentError(f"flatten/steps name unknown surfaces: {sorted(unknown)}")
    named: dict[str, MarkerCurve] = {}
    for name, c in curves.items():
        try:
            named[name] = c if isinstance(c, MarkerCurve) else MarkerCurve(c)
        except ValueError as exc:
            raise DocumentError(f"curves[{name!r}]: {exc}") from None

    def name_of(curve: MarkerCurve, surface: str, k: int) -> str:
        for n, c in named.items():
            if c is curve:
                return n
        for n, c in named.items():
            if c.points.shape == curve.points.shape and (
                np.array_equal(c.points, curve.points)
                or np.array_equal(c.points[::-1], curve.points)
            ):
                return n
        n = f"{surface}/curve{k}"
        named[n] = curve
        return n

    specs = []
    for name, s in surfaces.items():
        common = {
            "name": name,
            "steps": _floats(steps.get(name)),
            "flatten": _flatten_spec(flatten.get(name)),
        }
        if isinstance(s, RuledSurface):
            specs.append(
                {
                    **common,
                    "type": "ruled",
                    "curves": [name_of(s.curve, name, 0)],
                    "width": float(s.width),
                    "theta": float(s.theta),
                }
            )
        elif isinstance(s, CoonsSurface):
            refs = [name_of(c, name, k) for k, c in enumerate(s.curves)]
            specs.append({**common, "type": "coons", "curves": refs})
        else:
            raise DocumentError(
                f"surfaces[{name!r}]: a {type(s).__name__} cannot be saved in a document "
                "(only ruled and Coons surfaces; a parametric surface wraps code)"
            )
    data = {
        "format": "napari-curved-sections",
        "version": 1,
        "units": units,
        "curves": [
            {
                "name": n,
                "points": c.points.astype(np.float64).tolist(),
                **({"color": colors[n]} if n in colors else {}),
            }
            for n, c in named.items()
        ],
        "surfaces": [{k: v for k, v in s.items() if v is not None} for s in specs],
    }
    return Document.from_data(data, source="document")


def document_for_phantom(*, pixel_size: float = 0.5) -> Document:
    """The sample session on ``make_phantom("small")`` (and ``"large"``: same world).

    Curves ``aorta`` and ``coons_1`` … ``coons_4`` from the phantom; surfaces
    ``aorta_cpr`` (ruled, 40 mm wide along the aorta arch, exact ``ruled`` unroll) and
    ``chest_wall`` (Coons through the four rib curves, parallel-planes flattening with the
    optimal plane, focus at the centre of the domain).

    Parameters
    ----------
    pixel_size : float
        Flat-image pixel size of both flattening definitions, mm.

    Returns
    -------
    Document
    """
    from ..sample_data.phantom import example_curves

    curves = example_curves()
    names = ["aorta", "coons_1", "coons_2", "coons_3", "coons_4"]
    data = {
        "format": "napari-curved-sections",
        "version": 1,
        "units": "mm",
        "curves": [
            {"name": n, "points": np.asarray(curves[n], dtype=np.float64).tolist()} for n in names
        ],
        "surfaces": [
            {
                "name": "aorta_cpr",
                "type": "ruled",
                "curves": ["aorta"],
                "width": 40.0,
                "theta": 0.0,
                "flatten": {"method": "ruled", "pixel_size": float(pixel_size)},
            },
            {
                "name": "chest_wall",
                "type": "coons",
                "curves": names[1:],
                "flatten": {
                    "method": "parallel",
                    "focus": [0.5, 1.5],
                    "pixel_size": float(pixel_size),
                },
            },
        ],
    }
    return Document.from_data(data, source="document_for_phantom")


def _floats(value):
    return None if value is None else [float(x) for x in value]


def _flatten_spec(value):
    if value is None:
        return None
    if isinstance(value, FlattenSpec):
        return value.model_dump(exclude_none=True)
    return dict(value)
