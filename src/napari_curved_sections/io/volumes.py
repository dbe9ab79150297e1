"""Open a volume for batch processing, lazily, with its world transform.

``open_volume(spec)`` accepts a zarr array or OME-Zarr group (``.zarr`` directory, read
with :func:`dask.array.from_zarr`; OME-NGFF 0.4 and 0.5 ``multiscales`` give the pyramid
levels, the ``scale`` and the ``translation`` of level 0), a TIFF (read through
``tifffile.imread(aszarr=True)``: chunk-wise, never loaded whole; ImageJ ``spacing`` and
the resolution tags give the scale), a ``.npy`` file (memory-mapped, no pickles) or a
built-in sample ``sample:phantom_small`` / ``sample:phantom_large`` /
``sample:phantom_colour`` (the small phantom in RGB). World axes are napari ``(z, y, x)``;
the returned transform is what a napari layer of it would have.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["SAMPLES", "OpenedVolume", "open_volume"]

SAMPLES = ("sample:phantom_small", "sample:phantom_large", "sample:phantom_colour")


@dataclass
class OpenedVolume:
    """A lazily opened volume and its world transform.

    Attributes
    ----------
    levels : list of dask.array.Array
        ``(Z, Y, X)`` or ``(Z, Y, X, C)`` arrays, largest first (one for a plain array).
    scale : ndarray, shape (3,)
        World units per voxel of level 0, ``(z, y, x)``.
    translate : ndarray, shape (3,)
        World position of voxel ``(0, 0, 0)``.
    units : str or None
        World unit when the file says (``"mm"`` …).
    source : str
        What was opened, for messages.
    """

    levels: list
    scale: np.ndarray
    translate: np.ndarray
    units: str | None
    source: str

    @property
    def nbytes(self) -> int:
        """Virtual size of level 0, bytes."""
        return int(self.levels[0].nbytes)


def open_volume(spec: str) -> OpenedVolume:
    """Open ``spec`` lazily (see the module docstring for what it can be).

    Parameters
    ----------
    spec : str or os.PathLike
        Path or ``sample:NAME``.

    Raises
    ------
    ValueError
        Unknown sample, a path that does not exist or is not a readable volume, or an
        array that is not 3D (after dropping leading axes of length 1) or 3D + channels.
    """
    spec = os.fspath(spec)
    if spec.startswith("sample:"):
        return _sample(spec)
    path = Path(spec)
    if not path.exists():
        raise ValueError(
            f"volume {spec!r} does not exist (give a zarr, TIFF or .npy path, or one of "
            f"{', '.join(SAMPLES)})"
        )
    suffix = path.name.lower()
    try:
        if suffix.endswith((".tif", ".tiff")):
            return _tiff(path)
        if suffix.endswith(".npy"):
            return _npy(path)
        if path.is_dir():
            return _zarr(path)
    except ValueError:
        raise
    except Exception as exc:  # a corrupt or foreign file: one clear message
        raise ValueError(f"cannot read volume {spec!r}: {type(exc).__name__}: {exc}") from None
    raise ValueError(f"volume {spec!r}: not a zarr directory, TIFF (.tif) or .npy file")


def _sample(spec: str) -> OpenedVolume:
    from ..sample_data import make_phantom

    if spec not in SAMPLES:
        raise ValueError(f"unknown sample {spec!r}; choose one of {', '.join(SAMPLES)}")
    colour = spec == "sample:phantom_colour"
    ph = make_phantom("small" if colour else spec.split("_")[-1])
    if colour:
        from ..sample_data.colour import colour_levels

        levels = colour_levels(ph)
    else:
        levels = list(ph.levels)
    return OpenedVolume(
        levels, np.asarray(ph.scale, float), np.asarray(ph.translate, float), "mm", spec
    )


def _spatial(arr, source: str):
    """Drop leading length-1 axes; accept (Z, Y, X) or (Z, Y, X, C <= 4)."""
    while arr.ndim > 3 and arr.shape[0] == 1:
        arr = arr[0]
    if arr.ndim == 3 or (arr.ndim == 4 and arr.shape[-1] <= 4):
        return arr
    if arr.ndim == 4 and min(arr.shape[:3]) <= 4:
        axis = int(np.argmin(arr.shape[:3]))
        raise ValueError(
            f"volume {source!r} has shape {tuple(arr.shape)}: axis {axis} looks like channels "
            "but channels must be the last axis; save it as (Z, Y, X, C), e.g. "
            f"np.moveaxis(volume, {axis}, -1)"
        )
    raise ValueError(
        f"volume {source!r} has shape {tuple(arr.shape)}; need (Z, Y, X) or (Z, Y, X, C<=4)"
    )


def _zarr(path: Path) -> OpenedVolume:
    import dask.array as da
    import zarr

    node = zarr.open(str(path), mode="r")
    if isinstance(node, zarr.Array):
        return OpenedVolume(
            [_spatial(da.from_zarr(node), str(path))], np.ones(3), np.zeros(3), None, str(path)
        )
    attrs = dict(node.attrs)
    ms = attrs.get("ome", {}).get("multiscales") or attrs.get("multiscales")
    if not ms:
        arrays = [k for k, _ in node.arrays()]
        if len(arrays) == 1:
            return OpenedVolume(
                [_spatial(da.from_zarr(node[arrays[0]]), str(path))],
                np.ones(3),
                np.zeros(3),
                None,
                str(path),
            )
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
        levels.append(_spatial(arr, str(path)))
    scale, shift = np.ones(3), np.zeros(3)
    for t in m["datasets"][0].get("coordinateTransformations", []) + m.get(
        "coordinateTransformations", []
    ):
        if t.get("type") == "scale":
            scale = scale * np.asarray(t["scale"][-3:], float)
        elif t.get("type") == "translation":
            shift = shift + np.asarray(t["translation"][-3:], float)
    unit = units.pop() if len(units) == 1 else None
    short = {
        "millimeter": "mm",
        "micrometer": "um",
        "nanometer": "nm",
        "centimeter": "cm",
        "meter": "m",
    }
    return OpenedVolume(levels, scale, shift, short.get(unit, unit), str(path))


def _tiff(path: Path) -> OpenedVolume:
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
    units = {"": None, "pixel": None, "micron": "um", "µm": "um", "\\u00B5m": "um"}.get(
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
    return OpenedVolume([_spatial(arr, str(path))], scale, np.zeros(3), units, str(path))


def _npy(path: Path) -> OpenedVolume:
    import dask.array as da

    arr = np.load(str(path), mmap_mode="r", allow_pickle=False)
    return OpenedVolume(
        [_spatial(da.from_array(arr, chunks="auto"), str(path))],
        np.ones(3),
        np.zeros(3),
        None,
        str(path),
    )
