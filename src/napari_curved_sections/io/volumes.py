"""Open a volume for batch processing and the napari readers, lazily, with its geometry.

``open_volume(path)`` accepts

* NIfTI ``.nii`` / ``.nii.gz`` (:mod:`.nifti`: nibabel, lazy, sform/qform, 4D frames);
* a DICOM series folder (:mod:`.dicom`: pydicom, sorted along the slice normal, LPS → RAS);
* a zarr array or OME-Zarr group (``.zarr`` directory, read with
  :func:`dask.array.from_zarr`; OME-NGFF 0.4 and 0.5 ``multiscales`` give the pyramid
  levels, the ``scale``, the ``translation`` and the axis units of level 0);
* a TIFF (read through ``tifffile.imread(aszarr=True)``: chunk-wise, never loaded whole;
  ImageJ ``spacing`` and the resolution tags give the scale);
* a ``.npy`` file (memory-mapped, no pickles) or a built-in sample ``sample:phantom_small``
  / ``sample:phantom_large`` / ``sample:phantom_colour`` (the small phantom in RGB).

World coordinates are millimetres (or the file's unit) in napari's ``(z, y, x)`` order,
equal to RAS+ reversed, ``world = (S, A, R)`` (see :mod:`.geometry`). The returned
:class:`OpenedVolume` carries the full data index → world ``affine`` (oblique scans keep
their direction matrix) and :meth:`OpenedVolume.layer_kwargs` is what a napari layer of it
needs. Nothing here imports napari; nibabel and pydicom are imported only when such a file
is opened.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..units import short_unit
from .geometry import check_affine, world_affine_summary

__all__ = ["SAMPLES", "OpenedVolume", "open_volume"]

SAMPLES = ("sample:phantom_small", "sample:phantom_large", "sample:phantom_colour")
_NIFTI = (".nii", ".nii.gz")


@dataclass
class OpenedVolume:
    """A lazily opened volume and its world geometry.

    Attributes
    ----------
    levels : list of dask.array.Array
        ``(Z, Y, X)`` or ``(Z, Y, X, C)`` arrays, largest first (one for a plain array),
        laid out for napari (a NIfTI ``(i, j, k)`` array is transposed to ``(k, j, i)``).
    scale : ndarray, shape (3,)
        World length of one voxel step along each data axis (``z, y, x``) of level 0; with
        :attr:`translate` it is the whole geometry only when :attr:`axis_aligned`.
    translate : ndarray, shape (3,)
        World position of voxel ``(0, 0, 0)``.
    units : str or None
        World unit when the file says (``"mm"`` …).
    source : str
        What was opened, for messages.
    affine : ndarray, shape (4, 4)
        Data index → world ``(z, y, x)``: ``world = affine @ (index, 1)``. Default: the
        diagonal matrix of ``scale`` and ``translate``.
    metadata : dict
        Header facts: ``format``, ``path``, ``modality``, ``series_description``,
        ``voxel_size``, ``frame`` … (JSON-serialisable values).
    has_geometry : bool
        False when the file holds no geometry (``.npy``, plain zarr, TIFF without spacing):
        ``affine`` is then the identity and a caller may supply one.
    """

    levels: list
    scale: np.ndarray
    translate: np.ndarray
    units: str | None
    source: str
    affine: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)
    has_geometry: bool = True

    def __post_init__(self):
        if self.affine is None:
            m = np.eye(4)
            m[:3, :3] = np.diag(np.asarray(self.scale, float))
            m[:3, 3] = np.asarray(self.translate, float)
            self.affine = m
        self.affine = check_affine(self.affine, self.source)
        self.metadata.setdefault("source", self.source)
        self.metadata.update(world_affine_summary(self.affine))

    @classmethod
    def from_affine(cls, levels, affine, units, source, metadata=None) -> OpenedVolume:
        """Build from a full data index → world affine (scale = its column lengths)."""
        m = check_affine(affine, source)
        return cls(
            levels,
            np.linalg.norm(m[:3, :3], axis=0),
            m[:3, 3].copy(),
            units,
            source,
            affine=m,
            metadata=dict(metadata or {}),
        )

    @property
    def nbytes(self) -> int:
        """Virtual size of level 0, bytes."""
        return int(self.levels[0].nbytes)

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of level 0."""
        return tuple(int(n) for n in self.levels[0].shape)

    @property
    def axis_aligned(self) -> bool:
        """True when the affine is ``diag(scale)`` plus ``translate`` (no rotation, no flip)."""
        lin = self.affine[:3, :3]
        return bool(np.allclose(lin, np.diag(np.asarray(self.scale, float)), rtol=0, atol=1e-9))

    def layer_kwargs(self) -> dict:
        """``scale``, ``translate``, ``affine`` and ``units`` for a napari layer of level 0.

        Axis-aligned volumes get ``scale`` and ``translate`` only; others get the voxel
        size as ``scale`` and the direction matrix (with the origin) as ``affine``, so the
        layer's data → world map equals :attr:`affine` either way.
        """
        out = {"units": self.units or "pixel"}
        if self.axis_aligned:
            out.update(
                scale=tuple(map(float, self.scale)), translate=tuple(map(float, self.translate))
            )
            return out
        voxel = np.linalg.norm(self.affine[:3, :3], axis=0)
        direction = self.affine.copy()
        direction[:3, :3] = self.affine[:3, :3] / voxel
        out.update(scale=tuple(map(float, voxel)), translate=(0.0, 0.0, 0.0), affine=direction)
        return out


def open_volume(path, *, frame=None, series=None) -> OpenedVolume:
    """Open a volume lazily with its geometry (see the module docstring for what it can be).

    Parameters
    ----------
    path : str or os.PathLike
        A file, a folder (OME-Zarr / zarr, or DICOM files) or ``sample:NAME``.
    frame : int, optional
        Frame of a 4D NIfTI (default 0; the number of frames is in ``metadata``).
    series : str or int, optional
        DICOM series of a folder holding several: its SeriesInstanceUID, its
        SeriesDescription, or its index in :func:`~.dicom.list_dicom_series`.

    Returns
    -------
    OpenedVolume

    Raises
    ------
    ValueError
        One clear message for every bad input: a path that does not exist, an unknown
        extension, a corrupt or truncated file, a folder with no DICOM, a series with
        missing slices, several series and no ``series``, an affine with zero determinant,
        a 2D image, or an array that is not 3D (after dropping leading axes of length 1)
        or 3D + channels.
    """
    spec = os.fspath(path)
    name = Path(spec).name.lower()
    if frame is not None and not name.endswith(_NIFTI):
        raise ValueError(f"frame applies to 4D NIfTI files only, not {spec!r}; remove it")
    if spec.startswith("sample:"):
        if series is not None:
            raise ValueError(f"series applies to DICOM folders only, not {spec!r}; remove it")
        return _sample(spec)
    path = Path(spec)
    if not path.exists():
        raise ValueError(
            f"volume {spec!r} does not exist (give a NIfTI, DICOM folder, zarr / OME-Zarr, "
            f"TIFF or .npy path, or one of {', '.join(SAMPLES)})"
        )
    try:
        if name.endswith(_NIFTI) and not path.is_dir():
            from .nifti import open_nifti

            return _checked(open_nifti(path, frame=frame))
        if path.is_dir() and not _is_zarr(path):
            from .dicom import open_dicom

            return _checked(open_dicom(path, series=series))
        if series is not None:
            raise ValueError(f"series applies to DICOM folders only, not {spec!r}; remove it")
        if name.endswith((".tif", ".tiff")):
            return _checked(_tiff(path))
        if name.endswith(".npy"):
            return _checked(_npy(path))
        if path.is_dir():
            return _checked(_zarr(path))
    except ValueError:
        raise
    except (KeyError, IndexError, TypeError, AttributeError) as exc:
        if not path.is_dir():
            raise ValueError(f"cannot read volume {spec!r}: {type(exc).__name__}: {exc}") from None
        raise ValueError(
            f"volume {spec!r}: malformed OME-Zarr multiscales metadata (missing or wrong "
            f"entry {exc}); fix its zarr.json/.zattrs or give the path of the array inside"
        ) from None
    except Exception as exc:  # a corrupt or foreign file: one clear message
        raise ValueError(f"cannot read volume {spec!r}: {type(exc).__name__}: {exc}") from None
    raise ValueError(
        f"volume {spec!r}: unknown kind of file; give a NIfTI (.nii, .nii.gz), a DICOM "
        "folder, a zarr / OME-Zarr directory, a TIFF (.tif) or a .npy file"
    )


def _is_zarr(path: Path) -> bool:
    return any((path / m).exists() for m in ("zarr.json", ".zarray", ".zgroup", ".zattrs"))


def _checked(vol: OpenedVolume) -> OpenedVolume:
    """Refuse a voxel size or origin from the file that is not finite and positive: a
    negative spacing would silently flip the volume (``--scale -2`` is refused too)."""
    scale, shift = np.asarray(vol.scale, float), np.asarray(vol.translate, float)
    if scale.shape != (3,) or not (np.isfinite(scale).all() and (scale > 0).all()):
        raise ValueError(
            f"volume {vol.source!r}: its metadata gives the voxel size {scale.tolist()}, which "
            "must be 3 finite numbers > 0 (a negative one would flip the volume); fix the file"
        )
    if shift.shape != (3,) or not np.isfinite(shift).all():
        raise ValueError(
            f"volume {vol.source!r}: its metadata gives the origin {shift.tolist()}, which must "
            "be 3 finite numbers; fix the file"
        )
    return vol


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
        levels,
        np.asarray(ph.scale, float),
        np.asarray(ph.translate, float),
        "mm",
        spec,
        metadata={
            "format": "sample",
            "sample": spec.removeprefix("sample:"),
            "modality": "cryosection-like RGB" if colour else "CT",
        },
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


def _without_geometry(arr, path: Path, fmt: str) -> OpenedVolume:
    """One level, 1 voxel = 1 unit at the origin: a file that records no voxel size."""
    return OpenedVolume(
        [_spatial(arr, str(path))],
        np.ones(3),
        np.zeros(3),
        None,
        str(path),
        metadata={"format": fmt, "path": str(path)},
        has_geometry=False,
    )


def _zarr(path: Path) -> OpenedVolume:
    import dask.array as da
    import zarr

    node = zarr.open(str(path), mode="r")
    if isinstance(node, zarr.Array):
        return _without_geometry(da.from_zarr(node), path, "zarr")
    attrs = dict(node.attrs)
    ms = attrs.get("ome", {}).get("multiscales") or attrs.get("multiscales")
    if not ms:
        arrays = [k for k, _ in node.arrays()]
        if len(arrays) == 1:
            return _without_geometry(da.from_zarr(node[arrays[0]]), path, "zarr")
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
        short_unit(unit),
        str(path),
        metadata={"format": "ome-zarr", "path": str(path), "ngff_version": _ngff(attrs, m)},
    )


def _ngff(attrs: dict, multiscale: dict):
    return attrs.get("ome", {}).get("version") or multiscale.get("version")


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
    units = None if ij.get("unit") in ("", "pixel") else short_unit(ij.get("unit"))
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
        [_spatial(arr, str(path))],
        scale,
        np.zeros(3),
        units,
        str(path),
        metadata={"format": "tiff", "path": str(path)},
        has_geometry=units is not None or "spacing" in ij,
    )


def _npy(path: Path) -> OpenedVolume:
    import dask.array as da

    arr = np.load(str(path), mmap_mode="r", allow_pickle=False)
    return _without_geometry(da.from_array(arr, chunks="auto"), path, "npy")
