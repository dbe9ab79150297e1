"""Kept for imports of ``napari_curved_sections.io.geometry``: the module is
:mod:`.volumes.geometry`."""

from .volumes.geometry import check_affine, lps_to_ras, ras_to_world_affine, world_affine_summary

__all__ = ["check_affine", "lps_to_ras", "ras_to_world_affine", "world_affine_summary"]
