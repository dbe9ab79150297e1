"""Export a straightened volume with its voxel → 3D map, block by block.

One OME-Zarr (zarr v3, OME-NGFF 0.5): the group ``image`` holds the straightened volume
(axes ``s, l, d`` — arc length, lateral, depth — plus ``c`` for channels), the group
``coords`` the world ``(z, y, x)`` of every voxel (axes ``c, s, l, d`` with 3 channels), both
with ``scale`` = pixel size and ``translation`` = origin, and the root attribute
``"napari-curved-sections"`` the pixel size, units, origin and the per-row frames. The dask
arrays are written chunk by chunk (row blocks along the arc): never whole in memory.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..io.export import ome_image_attrs
from ..units import ome_unit


def export_straightened_volume(path, volume, *, units: str = "mm", metadata=None):
    """Write a :class:`StraightenedVolume` (data and coords) to one OME-Zarr.

    Parameters
    ----------
    path : str or os.PathLike
        Directory to create (e.g. ``straightened.ome.zarr``); replaced if it exists.
    volume : StraightenedVolume
        From :func:`straighten_volume`.
    units : str
        World unit.
    metadata : dict, optional
        Extra JSON-serializable entries for the root attribute.

    Returns
    -------
    pathlib.Path
    """
    for _ in export_blocks(path, volume, units=units, metadata=metadata):
        pass
    return Path(path)


def export_blocks(path, volume, *, units: str = "mm", metadata=None):
    """:func:`export_straightened_volume` one row block at a time (a generator).

    The file's groups and attributes are written first; then each row block of the image
    and of the coordinates is computed and stored, and ``(done, total)`` blocks is yielded
    after it (a progress bar's steps; ``total = len(volume.data.chunks[0])``). Stopping
    early leaves a valid file whose remaining rows read as 0.
    """
    import zarr

    unit = ome_unit(units)
    root = zarr.open_group(os.fspath(path), mode="w", zarr_format=3)
    px, origin = float(volume.pixel_size), [float(o) for o in volume.origin]
    data = volume.data
    maps = {  # name -> (array with rows on axis `row`, row axis)
        "image": (data, 0) if data.ndim == 3 else (np.moveaxis(data, -1, 0), 1),
        "coords": (np.moveaxis(volume.coords, -1, 0), 1),
    }
    stores = {}
    for name, (arr, _) in maps.items():
        channels = arr.ndim == 4
        group = root.create_group(name)
        stores[name] = group.create_array(
            "0", shape=arr.shape, dtype=arr.dtype, chunks=arr.chunksize
        )
        group.attrs["ome"] = ome_image_attrs(
            name, ("s", "l", "d"), unit, [px] * 3, origin, channels=channels
        )
    root.attrs["napari-curved-sections"] = {
        "format": "napari-curved-sections straightened volume",
        "version": 1,
        "pixel_size": px,
        "units": units,
        "origin": origin,
        "s": np.asarray(volume.s).tolist(),
        "points": np.asarray(volume.points).tolist(),
        "normal": np.asarray(volume.normal).tolist(),
        "binormal": np.asarray(volume.binormal).tolist(),
        "conventions": (
            "voxel (r, c, k) = world points[r] + lateral[c] normal[r] + depth[k] binormal[r]; "
            "lateral = origin[1] + c pixel_size, depth = origin[2] + k pixel_size; coords "
            "holds that world (z, y, x) for every voxel"
        ),
        **(metadata or {}),
    }
    rows = np.cumsum((0, *data.chunks[0]))
    total = len(rows) - 1
    for k in range(total):
        for name, (arr, axis) in maps.items():
            index = (slice(None),) * axis + (slice(int(rows[k]), int(rows[k + 1])),)
            stores[name][index] = np.asarray(arr[index])
        yield k + 1, total
