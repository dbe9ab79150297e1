"""Marker curves and the surfaces built on them (no GUI imports).

Convention: every point is ``(..., 3)`` in napari world order ``(z, y, x)``, physical units.
"""

from .coons import CoonsSurface
from .curves import MarkerCurve, Polyline
from .grids import grid_faces
from .height_field import HeightFieldSurface, height_field_from_image, height_field_from_labels
from .mesh_surface import MeshSurface
from .parametric import ParametricSurface
from .ruled import DegenerateDirectrixWarning, RuledSurface
from .surface import Curvature, Surface, curvature_from_derivatives

__all__ = [
    "CoonsSurface",
    "Curvature",
    "DegenerateDirectrixWarning",
    "HeightFieldSurface",
    "MarkerCurve",
    "MeshSurface",
    "ParametricSurface",
    "Polyline",
    "RuledSurface",
    "Surface",
    "curvature_from_derivatives",
    "grid_faces",
    "height_field_from_image",
    "height_field_from_labels",
]
