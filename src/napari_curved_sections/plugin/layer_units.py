"""Every layer of a viewer in the scene's unit: napari's default (pixel) is replaced.

napari gives a new layer the unit "pixel" unless told otherwise; beside the plugin's layers
in mm (or µm) it then prints "Inconsistent units across layers" at every repaint, and a
plain Points layer a user adds measures in pixels. The viewer's state (made the first time
the plugin meets a viewer: a reader, a sample, the panel, a console call) follows the
viewer's layer list and gives each new pixel-unit layer the unit all the others share.
"""

from __future__ import annotations

import weakref

__all__ = ["adopt_scene_units", "follow_scene_units"]

_FOLLOWED: weakref.WeakSet = weakref.WeakSet()  # the viewers followed already


def adopt_scene_units(viewer, layer) -> bool:
    """Give ``layer`` the scene's unit when it has napari's default (pixel) on every axis
    and every other layer shares one unit; returns whether it changed."""
    units = getattr(layer, "units", None)
    if units is None or any(str(u) != "pixel" for u in units):
        return False
    scene = {
        str(u)
        for other in viewer.layers
        if other is not layer
        for u in (getattr(other, "units", None) or ())
    }
    if len(scene) != 1 or scene == {"pixel"}:
        return False
    layer.units = (scene.pop(),) * len(units)
    return True


def follow_scene_units(viewer) -> None:
    """From now on, each layer inserted into ``viewer`` takes the scene's unit
    (:func:`adopt_scene_units`); the layers already there are adjusted once (a second
    call does nothing)."""
    if viewer in _FOLLOWED:
        return
    _FOLLOWED.add(viewer)
    for layer in list(viewer.layers):
        adopt_scene_units(viewer, layer)
    viewer.layers.events.inserted.connect(lambda event: adopt_scene_units(viewer, event.value))
