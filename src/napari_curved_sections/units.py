"""Length units: one table of names, symbols and sizes.

World coordinates carry one length unit (a document's ``units``, a layer's ``units``, a
file's metadata). It is written under several names — napari and OME-NGFF spell it out
(``"micrometer"``), files and people abbreviate it (``"um"``, ``"µm"``, ``"micron"``). Here
every spelling maps to one short symbol (:func:`short_unit`: ``"µm"``, ``"mm"`` …, what
the user sees), to the OME-NGFF name (:func:`ome_unit`) and to a size (:func:`unit_cm`, the
TIFF resolution unit).
"""

from __future__ import annotations

#: Short symbol → (OME-NGFF name, length in centimetres).
UNITS = {
    "nm": ("nanometer", 1e-7),
    "µm": ("micrometer", 1e-4),
    "mm": ("millimeter", 0.1),
    "cm": ("centimeter", 1.0),
    "m": ("meter", 100.0),
}
#: Other spellings of the same units.
ALIASES = {
    "nanometer": "nm",
    "um": "µm",
    "μm": "µm",  # GREEK SMALL LETTER MU
    "\\u00B5m": "µm",  # an escaped micro sign, as some ImageJ TIFFs store it
    "micron": "µm",
    "micrometer": "µm",
    "millimeter": "mm",
    "centimeter": "cm",
    "meter": "m",
    "pixel": "px",
}


def short_unit(unit, default: str | None = None) -> str | None:
    """The short symbol of a unit name (``"micrometer"`` → ``"µm"``); unknown names as given.

    Parameters
    ----------
    unit : str, pint unit or None
        A unit name in any spelling of :data:`ALIASES`, or a pint unit (napari's
        ``layer.units`` entries).
    default : str, optional
        Returned for None or an empty name.

    Examples
    --------
    >>> short_unit("micrometer"), short_unit("um"), short_unit("mm"), short_unit("furlong")
    ('µm', 'µm', 'mm', 'furlong')
    """
    if unit is None:
        return default
    text = f"{unit:~}" if hasattr(unit, "dimensionality") else str(unit)
    if not text:
        return default
    return ALIASES.get(text, text)


def ome_unit(unit) -> str:
    """The OME-NGFF name of a unit (``"µm"`` → ``"micrometer"``); unknown names as given."""
    short = short_unit(unit)
    return UNITS[short][0] if short in UNITS else short


def unit_cm(unit) -> float | None:
    """Length of one ``unit`` in centimetres, or None when it is not a known length."""
    short = short_unit(unit)
    return UNITS[short][1] if short in UNITS else None
