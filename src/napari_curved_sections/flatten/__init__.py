"""Flattening: unroll a surface into one flat mesh, and measure how much it distorts."""

from .bennis import flatten_bennis
from .curve import flatten_curve
from .distortion import Distortion, distortion, points_in_polygon
from .flatmesh import FlatMesh
from .optimal import OptimalPlane, optimal_plane, polygon_centroid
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
    "distortion",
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
