"""Vessel tools (no GUI imports): frames along a curve, straightened CPR, cross-sections,
lumen profiles, centerlines from segmentations or between two clicked points, lumen
segmentation from the image and stenosis grading.

Curves are :class:`~napari_curved_sections.geometry.MarkerCurve` in napari world ``(z, y,
x)`` (mm, ``(S, A, R)``); positions along them are arc lengths ``s`` in ``[0, length]``.
Every image is a :class:`~napari_curved_sections.sampling.FlatImage` with its pixel → 3D
map, read through the chunked sampling path (only the chunks touched are read).
"""

from ..geometry.frames import rotation_minimizing_frames
from .between import centerline_between
from .centerline import centerline_from_labels
from .cross_section import CrossSection, cross_section
from .export import export_straightened_volume
from .lumen import lumen_profile
from .segment import segment_lumen
from .stenosis import stenosis
from .straighten import (
    FoldedSectionWarning,
    StraightenedImage,
    StraightenedVolume,
    straighten,
    straighten_volume,
)

__all__ = [
    "CrossSection",
    "FoldedSectionWarning",
    "StraightenedImage",
    "StraightenedVolume",
    "centerline_between",
    "centerline_from_labels",
    "cross_section",
    "export_straightened_volume",
    "lumen_profile",
    "rotation_minimizing_frames",
    "segment_lumen",
    "stenosis",
    "straighten",
    "straighten_volume",
]
