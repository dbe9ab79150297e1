"""Measurements on flat views, in 3D units: polyline lengths, enclosed areas, radii."""

from .measurements import (
    AreaMeasurement,
    LengthMeasurement,
    MeasurementError,
    distance_from_focus,
    enclosed_area,
    polyline_length,
)

__all__ = [
    "AreaMeasurement",
    "LengthMeasurement",
    "MeasurementError",
    "distance_from_focus",
    "enclosed_area",
    "polyline_length",
]
