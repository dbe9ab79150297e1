"""The napari console API: everything the plugin's widgets do, one call each.

Import it in napari's console (``viewer`` is in scope there)::

    from napari_curved_sections import napari_api as nc
    nc.add_ruled_surface(viewer, "aorta curve", "phantom CT", width=60)

Unlike the package top level (pure geometry/flattening/sampling), this module imports
napari. Each function validates its input and raises ``ValueError`` before anything is
added to the viewer.
"""

from ._plugin.persistence import open_session, save_session
from ._plugin.viewer_api import (
    add_coons_surface,
    add_marker_curve,
    add_ruled_surface,
    curve_manager,
    get_link,
    links,
    marker_curve_from_shape,
    marker_curve_layers,
    volume_layers,
)
from ._plugin.viewer_api_flat import close_flat_views, flat_canvas, flat_views, flatten_surface

__all__ = [
    "add_coons_surface",
    "add_marker_curve",
    "add_ruled_surface",
    "close_flat_views",
    "curve_manager",
    "flat_canvas",
    "flat_views",
    "flatten_surface",
    "get_link",
    "links",
    "marker_curve_from_shape",
    "marker_curve_layers",
    "open_session",
    "save_session",
    "volume_layers",
]
