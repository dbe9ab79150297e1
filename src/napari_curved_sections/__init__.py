"""Curved cross-sections and distance-preserving flattening of 3D volumes.

The top-level namespace is the console API. It is pure numpy/scipy/numba/dask: importing it
never imports napari, Qt or magicgui (all of that lives in :mod:`.plugin`, loaded by napari
through the manifest; :mod:`.napari_api` is the console facade over it).

Data flow, one subpackage per stage::

    geometry  (marker curves, ruled / Coons / parametric surfaces)
      -> flatten   (flat meshes: ruled unroll, parallel / radial planes, distortion;
                    FlattenSpec + flatten(): one definition, one dispatcher)
      -> sampling  (rasterize the flat mesh, read only the volume chunks it touches)
      -> measure   (lengths and areas drawn on a flat view, in 3D units)
      -> io        (the *.curved.json document, flat-view and mesh exports)

The names here are the everyday ones; everything else stays importable from its
subpackage (e.g. ``napari_curved_sections.flatten.coarse_steps``); the vessel tools are
``napari_curved_sections.vessel`` (``vessel.straighten``, ``vessel.cross_section``, ...).
"""

# first: picks a writable numba cache directory before any kernel module is imported
from ._numba_cache import interrupted_command

try:
    from . import (
        flatten,  # the subpackage is callable: flatten(surface, spec)
        vessel,
    )
    from .flatten import (
        Distortion,
        FlatMesh,
        OptimalPlane,
        SurfaceSamples,
        default_focus,
        distortion,
        flatten_bennis,
        flatten_parallel,
        flatten_radial,
        flatten_roi,
        flatten_ruled,
        optimal_plane,
        roi_to_uv,
    )
    from .flatview import FlatResult, FlatView, texture_from_spec
    from .geometry import (
        CoonsSurface,
        HeightFieldSurface,
        MarkerCurve,
        MeshSurface,
        ParametricSurface,
        RuledSurface,
        Surface,
        height_field_from_image,
        height_field_from_labels,
    )
    from .io import (
        Document,
        DocumentError,
        export_flat_view,
        load_document,
        save_document,
        write_obj,
        write_ply,
    )
    from .measure import MeasurementError, distance_from_focus, enclosed_area, polyline_length
    from .sampling import FlatImage, extract_texture, sample, surface_texture, texture_from_atlas
    from .spec import FlattenSpec
except KeyboardInterrupt:
    interrupted_command()  # Ctrl-C while the command line tool is still importing
    raise

__version__ = "0.1.0"
__all__ = [
    "CoonsSurface",
    "Distortion",
    "Document",
    "DocumentError",
    "FlatImage",
    "FlatMesh",
    "FlatResult",
    "FlatView",
    "FlattenSpec",
    "HeightFieldSurface",
    "MarkerCurve",
    "MeasurementError",
    "MeshSurface",
    "OptimalPlane",
    "ParametricSurface",
    "RuledSurface",
    "Surface",
    "SurfaceSamples",
    "default_focus",
    "distance_from_focus",
    "distortion",
    "enclosed_area",
    "export_flat_view",
    "extract_texture",
    "flatten",
    "flatten_bennis",
    "flatten_parallel",
    "flatten_radial",
    "flatten_roi",
    "flatten_ruled",
    "height_field_from_image",
    "height_field_from_labels",
    "load_document",
    "optimal_plane",
    "polyline_length",
    "roi_to_uv",
    "sample",
    "save_document",
    "surface_texture",
    "texture_from_atlas",
    "texture_from_spec",
    "vessel",
    "write_obj",
    "write_ply",
]
