"""Kept for imports of ``napari_curved_sections.io.dicom``: the module is :mod:`.volumes.dicom`."""

from .volumes.dicom import DicomSeries, list_dicom_series, open_dicom, series_geometry

__all__ = ["DicomSeries", "list_dicom_series", "open_dicom", "series_geometry"]
