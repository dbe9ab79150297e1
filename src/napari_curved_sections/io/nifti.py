"""Kept for imports of ``napari_curved_sections.io.nifti``: the module is :mod:`.volumes.nifti`."""

from .volumes.nifti import check_gzip, open_nifti

__all__ = ["check_gzip", "open_nifti"]
