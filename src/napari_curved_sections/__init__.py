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

The names are loaded on first use (PEP 562): ``import napari_curved_sections`` is quick and
imports no numerical stack, so napari's plugin discovery and the command line start at
once, and a Ctrl-C during a command's imports reaches the command's own handler.
"""

from __future__ import annotations

import importlib

# first: picks a writable numba cache directory before any kernel module is imported
from . import _numba_cache  # noqa: F401

#: public name -> the subpackage that defines it
_WHERE = {
    # subpackages: ``flatten`` is callable, ``flatten(surface, spec)``
    "flatten": None,
    "vessel": None,
    # .flatten
    "Distortion": "flatten",
    "FlatMesh": "flatten",
    "OptimalPlane": "flatten",
    "SurfaceSamples": "flatten",
    "default_focus": "flatten",
    "distortion": "flatten",
    "flatten_bennis": "flatten",
    "flatten_parallel": "flatten",
    "flatten_radial": "flatten",
    "flatten_roi": "flatten",
    "flatten_ruled": "flatten",
    "optimal_plane": "flatten",
    "roi_to_uv": "flatten",
    # .flatview
    "FlatResult": "flatview",
    "FlatView": "flatview",
    "texture_from_spec": "flatview",
    # .geometry
    "CoonsSurface": "geometry",
    "HeightFieldSurface": "geometry",
    "MarkerCurve": "geometry",
    "MeshSurface": "geometry",
    "ParametricSurface": "geometry",
    "RuledSurface": "geometry",
    "Surface": "geometry",
    "height_field_from_image": "geometry",
    "height_field_from_labels": "geometry",
    # .io
    "Document": "io",
    "DocumentError": "io",
    "export_flat_view": "io",
    "load_document": "io",
    "save_document": "io",
    "write_obj": "io",
    "write_ply": "io",
    # .measure
    "MeasurementError": "measure",
    "distance_from_focus": "measure",
    "enclosed_area": "measure",
    "polyline_length": "measure",
    # .sampling
    "FlatImage": "sampling",
    "extract_texture": "sampling",
    "sample": "sampling",
    "surface_texture": "sampling",
    "texture_from_atlas": "sampling",
    # .spec
    "FlattenSpec": "spec",
}


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    where = _WHERE[name]
    if where is None:
        value = importlib.import_module(f".{name}", __name__)
    else:
        value = getattr(importlib.import_module(f".{where}", __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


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
