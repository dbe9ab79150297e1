"""Flattening: unroll a surface into one flat mesh, and measure how much it distorts."""

from .curve import flatten_curve
from .distortion import Distortion, distortion, points_in_polygon
from .flatmesh import FlatMesh
from .optimal import OptimalPlane, optimal_plane, polygon_centroid
from .parallel import flatten_parallel
from .radial import CoarseSteps, RadialFlattener, coarse_steps, flatten_radial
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
    "flatten_curve",
    "flatten_parallel",
    "flatten_radial",
    "flatten_ruled",
    "optimal_plane",
    "points_in_polygon",
    "polygon_centroid",
]
