"""Add-mode clicks of a marker curve in 3D: the point goes where the view ray meets the
volume's plane (napari's ``depiction="plane"``, as the demo shows the CT), as
napari-threedee does; never at an arbitrary depth along the ray.

In 2D the click is napari's own. In 3D with no volume drawn as a plane the click adds
nothing and a notification says how to get a plane.
"""

from __future__ import annotations

import weakref

import numpy as np

__all__ = ["install_plane_add", "plane_layer", "ray_plane_point"]

_NO_PLANE = (
    "no point added: in 3D a click needs a plane to land on — set the volume's depiction "
    "to 'plane' (layer controls) or switch to 2D and click on the slice"
)


def plane_layer(viewer):
    """The visible 3D Image layer drawn as a plane (the topmost), or None."""
    for ly in reversed(list(viewer.layers)):
        if type(ly).__name__ != "Image" or not ly.visible or ly.ndim < 3:
            continue
        if getattr(ly, "depiction", "volume") == "plane":
            return ly
    return None


def ray_plane_point(layer, position, view_direction) -> np.ndarray | None:
    """World point where the ray ``position + t * view_direction`` meets ``layer``'s plane.

    Returns None when the ray is parallel to the plane.
    """
    start = np.asarray(layer.world_to_data(np.asarray(position, float)), float)[-3:]
    ray = np.asarray(layer._world_to_data_ray(np.asarray(view_direction, float)), float)[-3:]
    normal = np.asarray(layer.plane.normal, float)
    centre = np.asarray(layer.plane.position, float)
    denom = float(ray @ normal)
    if abs(denom) < 1e-12 * max(np.linalg.norm(ray) * np.linalg.norm(normal), 1e-300):
        return None
    hit = start + ((centre - start) @ normal / denom) * ray
    full = np.asarray(layer.world_to_data(np.asarray(position, float)), float).copy()
    full[-3:] = hit
    return np.asarray(layer.data_to_world(full), float)[-3:]


def _plane_add(layer, event):
    """Add mode of a marker curve: napari's in 2D, on the volume's plane in 3D."""
    from napari.layers.points._points_mouse_bindings import add

    ref = getattr(layer, "_ncs_viewer", None)
    viewer = None if ref is None else ref()
    if viewer is None or viewer.dims.ndisplay != 3:
        yield from add(layer, event)
        return
    start_pos = np.asarray(event.pos, float)
    position, direction = np.asarray(event.position, float), event.view_direction
    yield
    while event.type == "mouse_move":
        yield
    if np.linalg.norm(np.asarray(event.pos, float) - start_pos) >= 5:
        return  # a drag turns the camera
    add_on_plane(viewer, layer, position, direction)


def add_on_plane(viewer, layer, position, view_direction) -> np.ndarray | None:
    """Add a point to ``layer`` where the view ray meets the volume's plane.

    Returns the world point, or None (nothing added, a notification says why).
    """
    from .feedback import notify

    plane = plane_layer(viewer)
    if plane is None or view_direction is None:
        notify("info", _NO_PLANE)
        return None
    world = ray_plane_point(plane, position, view_direction)
    if world is None:
        notify("info", "no point added: the view ray runs along the plane; turn the camera")
        return None
    full = np.asarray(viewer.dims.point, float).copy()
    full[-3:] = world
    layer.add(np.asarray(layer.world_to_data(full), float))
    return world


def install_plane_add(viewer, layer) -> None:
    """Make ``layer``'s add mode land on the volume's plane in 3D."""
    from napari.layers.points._points_constants import Mode

    layer._ncs_viewer = weakref.ref(viewer)
    modes = dict(type(layer)._drag_modes)
    old = modes[Mode.ADD]
    modes[Mode.ADD] = _plane_add
    layer._drag_modes = modes
    callbacks = layer.mouse_drag_callbacks
    if old in callbacks:
        callbacks[callbacks.index(old)] = _plane_add
