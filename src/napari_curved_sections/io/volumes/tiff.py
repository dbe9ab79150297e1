"""TIFF volumes read through ``tifffile.imread(aszarr=True)``: chunk-wise, never loaded whole.

ImageJ ``spacing`` and the resolution tags give the scale; without them the file has no
geometry (``has_geometry=False``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .opened import OpenedVolume, spatial

__all__ = ["open_tiff"]


def open_tiff(path: Path) -> OpenedVolume:
    """Open the TIFF at ``path`` lazily (see the module docstring)."""
    import dask.array as da
    import tifffile
    import zarr

    with tifffile.TiffFile(str(path)) as tif:
        ij = tif.imagej_metadata or {}
        page = tif.pages[0]
        tags = page.tags
        res = tags.get("YResolution"), tags.get("XResolution")
        unit_tag = tags.get("ResolutionUnit")
        unit_tag = int(unit_tag.value) if unit_tag is not None else 1
    units = {"": None, "pixel": None, "micron": "µm", "um": "µm", "\\u00B5m": "µm"}.get(
        ij.get("unit"), ij.get("unit")
    )
    yx = []
    for r in res:
        if r is None:
            yx.append(1.0)
            continue
        num, den = r.value
        per = den / num if num else 1.0
        if unit_tag == 3:  # CENTIMETER -> mm
            per, units = per * 10.0, "mm"
        elif unit_tag == 2:  # INCH -> mm
            per, units = per * 25.4, "mm"
        yx.append(per)
    scale = np.array([float(ij.get("spacing", 1.0)), *yx])
    store = tifffile.imread(str(path), aszarr=True)
    arr = da.from_zarr(zarr.open(store, mode="r"))
    return OpenedVolume(
        [spatial(arr, str(path))],
        scale,
        np.zeros(3),
        units,
        str(path),
        metadata={"format": "tiff", "path": str(path)},
        has_geometry=units is not None or "spacing" in ij,
    )
