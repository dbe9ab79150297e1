"""The napari console API: everything the plugin's widgets do, one call each.

Import it in napari's console (``viewer`` is in scope there)::

    from napari_curved_sections import napari_api as nc
    nc.add_ruled_surface(viewer, "aorta curve", "phantom CT", width=60)

Unlike the package top level (pure geometry/flattening/sampling), this module imports
napari. Each function validates its input and raises ``ValueError`` before anything is
added to the viewer.
"""

from .plugin.flat.linked import view_of
from .plugin.persistence import open_session, save_session
from .plugin.readers import set_display_convention
from .plugin.samples import wait_for_sample
from .plugin.vessel import add_cross_sections, add_straightened_cpr, centerline_from_labels_layer
from .plugin.viewer_api import (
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
from .plugin.viewer_api_flat import (
    close_flat_views,
    flat_canvas,
    flat_view_of,
    flat_views,
    flatten_surface,
    measure_layer,
)

__all__ = [
    "add_coons_surface",
    "add_cross_sections",
    "add_marker_curve",
    "add_ruled_surface",
    "add_straightened_cpr",
    "centerline_from_labels_layer",
    "close_flat_views",
    "curve_manager",
    "export_flat",
    "flat_canvas",
    "flat_view_of",
    "flat_views",
    "flatten_surface",
    "get_link",
    "links",
    "marker_curve_from_shape",
    "marker_curve_layers",
    "measure_layer",
    "open_session",
    "save_session",
    "set_display_convention",
    "volume_layers",
    "wait_for_sample",
]


def export_flat(layer, directory, *, formats=("tiff",), meshes=("ply", "obj")) -> dict:
    """Export the flat view behind ``layer`` so a measurement can be redone outside napari.

    Writes the image, mask, distortion map and pixel → 3D coordinate map (pixel size and
    units in the TIFF tags and a JSON description; ``formats=("zarr",)`` for OME-Zarr)
    and the surface mesh (PLY with per-vertex (u, v) and flat position, OBJ).

    Parameters
    ----------
    layer : napari layer
        A flat-view layer, the Surface layer that was flattened, or a layer of a
        straightened CPR (:func:`add_straightened_cpr`; its grid mesh is the surface).
    directory : str or os.PathLike

    Returns
    -------
    dict
        Role (``"image"``, ``"coords"``, ``"ply"``…) → path written.
    """
    return view_of(layer).export(directory, formats=formats, meshes=meshes)
