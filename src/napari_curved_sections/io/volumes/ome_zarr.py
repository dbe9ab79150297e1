"""zarr arrays and OME-Zarr groups (``.zarr`` directories) opened lazily.

A plain zarr array (or a group holding exactly one) has no geometry; an OME-NGFF 0.4 / 0.5
``multiscales`` group gives the pyramid levels, the ``scale``, the ``translation`` and the
axis units of level 0 (``c`` axes before the spatial ones move last).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .opened import OpenedVolume, spatial, without_geometry

__all__ = ["open_zarr"]

#: OME-NGFF unit names → the short names of this package
_SHORT_UNITS = {
    "millimeter": "mm",
    "micrometer": "µm",
    "nanometer": "nm",
    "centimeter": "cm",
    "meter": "m",
}


def open_zarr(path: Path) -> OpenedVolume:
    """Open the zarr array or OME-Zarr group at ``path`` (see the module docstring)."""
    import dask.array as da
    import zarr

    node = zarr.open(str(path), mode="r")
    if isinstance(node, zarr.Array):
        return without_geometry(da.from_zarr(node), path, "zarr")
    attrs = dict(node.attrs)
    ms = attrs.get("ome", {}).get("multiscales") or attrs.get("multiscales")
    if not ms:
        arrays = [k for k, _ in node.arrays()]
        if len(arrays) == 1:
            return without_geometry(da.from_zarr(node[arrays[0]]), path, "zarr")
        raise ValueError(
            f"volume {str(path)!r}: a zarr group without OME multiscales metadata; give the "
            "path of the array inside it"
        )
    m = ms[0]
    axes = m.get("axes", [])
    names = [a["name"] if isinstance(a, dict) else a for a in axes]
    units = {a.get("unit") for a in axes if isinstance(a, dict) and a.get("type") == "space"}
    levels = []
    for ds in m["datasets"]:
        arr = da.from_zarr(node[ds["path"]])
        if "c" in names and names.index("c") < len(names) - 3 and arr.shape[names.index("c")] <= 4:
            arr = da.moveaxis(arr, names.index("c"), -1)
        levels.append(spatial(arr, str(path)))
    scale, shift = np.ones(3), np.zeros(3)
    for t in m["datasets"][0].get("coordinateTransformations", []) + m.get(
        "coordinateTransformations", []
    ):
        # in order: the dataset's, then the multiscale's (applied after it)
        if t.get("type") == "scale":
            s = np.asarray(t["scale"][-3:], float)
            scale, shift = scale * s, shift * s
        elif t.get("type") == "translation":
            shift = shift + np.asarray(t["translation"][-3:], float)
    unit = units.pop() if len(units) == 1 else None
    return OpenedVolume(
        levels,
        scale,
        shift,
        _SHORT_UNITS.get(unit, unit),
        str(path),
        metadata={"format": "ome-zarr", "path": str(path), "ngff_version": _ngff(attrs, m)},
    )


def _ngff(attrs: dict, multiscale: dict):
    return attrs.get("ome", {}).get("version") or multiscale.get("version")
