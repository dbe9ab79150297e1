"""Small helpers shared by the plugin modules."""

from __future__ import annotations

import sys

from .. import units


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


def find_layer(viewer, layer):
    """``layer`` (a layer or its name) checked to be in ``viewer``.

    Raises
    ------
    ValueError
        No layer of that name, no layer given, or a layer of another viewer.
    """
    layer = unwrap(layer)
    if isinstance(layer, str):
        # maybe a sample's layer still to come: add it now (only if a sample was opened:
        # looked up, not imported, as samples.py imports this module)
        samples = sys.modules.get(f"{__package__}.samples")
        if layer not in viewer.layers and samples is not None and samples.sample_pending(viewer):
            samples.wait_for_sample(viewer)
        try:
            return viewer.layers[layer]
        except KeyError:
            raise ValueError(f"no layer named {layer!r}") from None
    if layer is None:
        raise ValueError("no layer given")
    if layer not in viewer.layers:
        raise ValueError(f"layer {layer.name!r} is not in this viewer")
    return layer


def short_unit(layer, default: str = "mm") -> str:
    """The symbol of a layer's last axis unit (``"mm"``, ``"µm"``; napari says
    ``"millimeter"``), ``default`` when it has none (:func:`..units.short_unit`)."""
    try:
        unit = layer.units[-1]
    except (AttributeError, IndexError, TypeError):
        return default
    return units.short_unit(unit, default=default)


def text_overlay(viewer):
    """The viewer's text overlay (``viewer.canvas.overlays.text`` from napari 0.9 on; the
    deprecated ``viewer.text_overlay`` before)."""
    overlays = getattr(getattr(viewer, "canvas", None), "overlays", None)
    text = getattr(overlays, "text", None)
    return text if text is not None else viewer.text_overlay


def camera_of(viewer):
    """The viewer's camera (``viewer.scene.camera`` from napari 0.9 on; ``viewer.camera``
    before)."""
    scene = getattr(viewer, "scene", None)
    return scene.camera if scene is not None else viewer.camera


def window_open(viewer) -> bool:
    """False once ``viewer``'s window was closed (napari drops its Qt window then): work
    that finishes later (a worker's result, a staged step) must not dock into it."""
    return getattr(unwrap(viewer).window, "_qt_window", None) is not None


def window_shown(viewer) -> bool:
    """True while ``viewer``'s window is open and visible (a hidden viewer runs no event
    loop that staged work could wait for)."""
    try:
        return bool(unwrap(viewer).window._qt_window.isVisible())
    except (AttributeError, RuntimeError):  # no window, or its Qt object is gone
        return False
