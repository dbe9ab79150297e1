"""Flattening: unroll a surface into one flat mesh, and measure how much it distorts."""

from .distortion import Distortion, distortion, points_in_polygon
from .flatmesh import FlatMesh
from .radial import CoarseSteps, RadialFlattener, coarse_steps, flatten_radial

__all__ = [
    "CoarseSteps",
    "Distortion",
    "FlatMesh",
    "RadialFlattener",
    "coarse_steps",
    "distortion",
    "flatten_radial",
    "points_in_polygon",
]
