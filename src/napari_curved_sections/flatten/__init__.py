"""Flattening: unroll a surface into one flat mesh, and measure how much it distorts."""

from .distortion import Distortion, distortion, points_in_polygon
from .flatmesh import FlatMesh

__all__ = ["Distortion", "FlatMesh", "distortion", "points_in_polygon"]
