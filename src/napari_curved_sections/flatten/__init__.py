"""Flattening: unroll a surface into one flat mesh, and measure how much it distorts.

The package is itself callable: ``napari_curved_sections.flatten(surface, spec)`` is
:func:`.dispatch.flatten`, the one dispatcher over the per-method functions, while
``napari_curved_sections.flatten.parallel`` and friends stay importable by path (a
function of that name at the top level would shadow the subpackage).
"""

import sys
import types

from ..geometry.polygons import points_in_polygon, polygon_centroid
from .bennis import flatten_bennis
from .curve import flatten_curve
from .dispatch import flatten
from .distortion import Distortion, distortion
from .flatmesh import FlatMesh
from .focus import default_focus
from .optimal import OptimalPlane, optimal_plane
from .parallel import flatten_parallel
from .radial import CoarseSteps, RadialFlattener, coarse_steps, flatten_radial
from .roi import flatten_roi, roi_face_mask, roi_to_uv
from .ruled import flatten_ruled
from .samples import SurfaceSamples

__all__ = [
    "CoarseSteps",
    "Distortion",
    "FlatMesh",
    "OptimalPlane",
    "RadialFlattener",
    "SurfaceSamples",
    "coarse_steps",
    "default_focus",
    "distortion",
    "flatten",
    "flatten_bennis",
    "flatten_curve",
    "flatten_parallel",
    "flatten_radial",
    "flatten_roi",
    "flatten_ruled",
    "optimal_plane",
    "points_in_polygon",
    "polygon_centroid",
    "roi_face_mask",
    "roi_to_uv",
]


class _CallablePackage(types.ModuleType):
    def __call__(self, surface, spec, **kwargs):
        return flatten(surface, spec, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
