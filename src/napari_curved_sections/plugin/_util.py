"""Small helpers shared by the plugin modules."""

from __future__ import annotations


def unwrap(obj):
    """The object behind napari's public proxy (``viewer.layers`` items, the viewer)."""
    return getattr(obj, "__wrapped__", obj)


def in_pan_zoom(viewer) -> bool:
    """True unless the selected layer is in a drawing/editing mode (a click is then its)."""
    active = viewer.layers.selection.active
    return active is None or getattr(active, "mode", "pan_zoom") == "pan_zoom"


def still_click(event):
    """Body of a mouse-drag callback: yield until the button is released, then return
    True when the mouse did not move meanwhile (a click, not a pan or turn).

    Use as ``if (yield from still_click(event)): ...`` after reading the press position.
    """
    yield
    moved = False
    while event.type == "mouse_move":
        moved = True
        yield
    return not moved
