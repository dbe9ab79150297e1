"""DICOM series folders opened lazily through pydicom (imported only when used).

A folder (searched recursively) is grouped by ``SeriesInstanceUID``. A series' images are
sorted by their position along the slice normal ``n = row × column`` of
``ImageOrientationPatient`` — never by ``InstanceNumber``, which scanners and anonymisers
renumber freely — and stacked ``(slice, row, column)``, one dask chunk per file. The
index → LPS affine has the columns ``(IPP_last − IPP_0) / (n − 1)`` (the slice step, which
keeps a gantry tilt as a shear), ``PixelSpacing[0] · column direction`` and
``PixelSpacing[1] · row direction``; LPS becomes RAS (x, y negated) and RAS the napari world
``(S, A, R)`` (see :mod:`.geometry`). Oblique orientations keep their full direction
matrix. ``RescaleSlope`` / ``RescaleIntercept`` are applied per image (to float32).

Refused with a clear ``ValueError``: a folder without DICOM images, several series when
none is chosen (the message lists them), a single image (2D), images of one series with
different orientation, size or pixel spacing, several images at one position, and
non-uniform slice spacing — a gap that is a multiple of the spacing is reported as missing
slices.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .geometry import check_affine, lps_to_ras
from .opened import OpenedVolume

__all__ = ["DicomSeries", "list_dicom_series", "open_dicom"]

#: most files looked at in one folder (a guard against opening a whole disk)
MAX_FILES = 100_000
#: relative tolerance of slice spacing uniformity
SPACING_RTOL = 0.01
_HEADER_TAGS = [
    "SeriesInstanceUID",
    "SeriesDescription",
    "SeriesNumber",
    "Modality",
    "ImagePositionPatient",
    "ImageOrientationPatient",
    "PixelSpacing",
    "Rows",
    "Columns",
    "BitsAllocated",
    "PixelRepresentation",
    "SamplesPerPixel",
    "NumberOfFrames",
    "RescaleSlope",
    "RescaleIntercept",
    "InstanceNumber",
    "StudyDescription",
    "Manufacturer",
    "SliceThickness",
]


@dataclass
class DicomSeries:
    """One series of a DICOM folder.

    Attributes
    ----------
    uid : str
        SeriesInstanceUID.
    description : str
        SeriesDescription ("" when absent).
    number : int or None
        SeriesNumber.
    modality : str
    files : list of str
        Its image files (unsorted).
    """

    uid: str
    description: str
    number: int | None
    modality: str
    files: list = field(default_factory=list)

    @property
    def label(self) -> str:
        """A short human name: the description, else the series number, else the UID."""
        if self.description:
            return self.description
        return f"series {self.number}" if self.number is not None else self.uid


def list_dicom_series(folder) -> list[DicomSeries]:
    """The DICOM image series in ``folder`` (recursively), by series number then UID.

    Files that are not DICOM (no ``DICM`` preamble, unreadable) and DICOM files without
    pixel data or a SeriesInstanceUID (DICOMDIR, reports) are skipped.

    Raises
    ------
    ValueError
        ``folder`` is not a directory or holds more than :data:`MAX_FILES` files.
    """
    try:
        import pydicom
    except ImportError:
        raise ValueError(
            "reading DICOM needs pydicom: pip install pydicom (or napari-curved-sections[scans])"
        ) from None

    root = Path(os.fspath(folder))
    if not root.is_dir():
        raise ValueError(f"{root}: not a folder; give the folder holding the DICOM files")
    groups: dict[str, DicomSeries] = {}
    n = 0
    for dirpath, _, names in os.walk(root):
        for name in sorted(names):
            n += 1
            if n > MAX_FILES:
                raise ValueError(
                    f"{root}: more than {MAX_FILES} files; give the folder of one study"
                )
            f = os.path.join(dirpath, name)
            try:
                ds = pydicom.dcmread(f, stop_before_pixels=True, specific_tags=_HEADER_TAGS)
            except Exception:  # not DICOM, or unreadable: not part of any series
                continue
            uid = _str(ds, "SeriesInstanceUID")
            if not uid or "Rows" not in ds:
                continue
            if uid not in groups:
                groups[uid] = DicomSeries(
                    uid, _str(ds, "SeriesDescription"), _int(ds, "SeriesNumber"),
                    _str(ds, "Modality"),
                )  # fmt: skip
            groups[uid].files.append(f)
    return sorted(groups.values(), key=lambda s: (s.number is None, s.number or 0, s.uid))


def open_dicom(folder, *, series=None) -> OpenedVolume:
    """Open one DICOM series of ``folder`` lazily with its world affine.

    Parameters
    ----------
    folder : str or os.PathLike
    series : str or int, optional
        SeriesInstanceUID, SeriesDescription (when unique) or index into
        :func:`list_dicom_series`; needed only when the folder holds several series.

    Returns
    -------
    OpenedVolume
        One level ``(slices, rows, columns)``, ``units="mm"``, ``metadata`` with
        ``modality``, ``series_description``, ``series_uid``, ``series_number``,
        ``n_slices``, ``slice_spacing``, ``pixel_spacing``, ``voxel_size`` …

    Raises
    ------
    ValueError
        See the module docstring.
    """
    found = list_dicom_series(folder)
    if not found:
        raise ValueError(
            f"{folder}: no DICOM images in this folder (files need the DICM preamble and "
            "pixel data); give the folder of one series"
        )
    chosen = _choose(found, series, folder)
    return _open_series(chosen, str(folder))


def _choose(found, series, folder) -> DicomSeries:
    listing = "; ".join(
        f"{i}: {s.label!r} ({s.modality or '?'}, {len(s.files)} files, uid {s.uid})"
        for i, s in enumerate(found)
    )
    if series is None:
        if len(found) == 1:
            return found[0]
        raise ValueError(
            f"{folder}: holds {len(found)} DICOM series; choose one with series=UID, "
            f"description or index (CLI: --series): {listing}"
        )
    if isinstance(series, (int, np.integer)) and not isinstance(series, bool):
        if 0 <= series < len(found):
            return found[int(series)]
    elif isinstance(series, str):
        by_uid = [s for s in found if s.uid == series]
        by_desc = [s for s in found if s.description == series]
        if by_uid:
            return by_uid[0]
        if len(by_desc) == 1:
            return by_desc[0]
        if series.isdigit() and int(series) < len(found):
            return found[int(series)]
        if len(by_desc) > 1:
            raise ValueError(
                f"{folder}: {len(by_desc)} series are described {series!r}; choose by UID "
                f"or index: {listing}"
            )
    raise ValueError(f"{folder}: no DICOM series {series!r}; the folder holds: {listing}")


def _open_series(s: DicomSeries, folder: str) -> OpenedVolume:
    import pydicom

    headers = []
    for f in s.files:
        try:
            headers.append(pydicom.dcmread(f, stop_before_pixels=True))
        except Exception as exc:
            raise ValueError(f"{f}: unreadable DICOM header ({type(exc).__name__})") from None
    geo = series_geometry(headers, s.label)
    order = geo["order"]
    files = [s.files[i] for i in order]
    rows, cols = geo["shape"]
    raw = geo["dtype"]
    for i, f in zip(order, files, strict=True):
        if not _compressed(headers[i]) and os.path.getsize(f) < rows * cols * raw.itemsize:
            raise ValueError(
                f"{f}: truncated DICOM file ({os.path.getsize(f)} bytes, less than its "
                f"{rows} x {cols} pixels need)"
            )
    rescale = [geo["rescale"][i] for i in order]
    scaled = any(r != (1.0, 0.0) for r in rescale)
    out = np.dtype(np.float32) if scaled else raw
    arr = _lazy(files, rescale, (rows, cols), out)
    _read_slice(files[0], rescale[0], (rows, cols), out)  # decode once: codecs, pixel data
    world = check_affine(np.eye(4)[[2, 1, 0, 3]] @ lps_to_ras(geo["lps_affine"]), s.label)
    h0 = headers[order[0]]
    meta = {
        "format": "dicom",
        "path": str(Path(folder).resolve()),
        "modality": s.modality,
        "series_description": s.description,
        "series_uid": s.uid,
        "series_number": s.number,
        "study_description": _str(h0, "StudyDescription"),
        "manufacturer": _str(h0, "Manufacturer"),
        "n_slices": len(files),
        "slice_spacing": geo["spacing"],
        "pixel_spacing": list(geo["pixel_spacing"]),
        "orientation": list(geo["orientation"]),
        "rescale": "applied" if scaled else "identity",
    }
    source = f"{folder} [{s.label}]"
    return OpenedVolume.from_affine([arr], world, "mm", source, meta)


def series_geometry(headers, label: str = "series") -> dict:
    """Sort a series' headers along the slice normal and derive its LPS affine.

    Parameters
    ----------
    headers : list of pydicom.Dataset (or mappings with the same keywords)
        One per image, any order.
    label : str
        Name for messages.

    Returns
    -------
    dict
        ``order`` (indices sorting ``headers`` along the normal), ``lps_affine`` (4, 4)
        index ``(slice, row, column)`` → LPS mm, ``spacing``, ``pixel_spacing``,
        ``orientation``, ``shape`` (rows, columns), ``dtype``, ``rescale`` (per header,
        ``(slope, intercept)``).

    Raises
    ------
    ValueError
        Missing or malformed geometry tags, mixed orientation / size / spacing, fewer than
        two images, several images at one position, non-uniform spacing or missing slices.
    """
    if len(headers) < 2:
        raise ValueError(
            f"DICOM series {label!r} has {len(headers)} image(s): a 2D image; a surface "
            "needs a 3D series of at least 2 slices"
        )
    first = headers[0]
    frames = _int(first, "NumberOfFrames")
    if frames is not None and frames > 1:
        raise ValueError(f"DICOM series {label!r}: multi-frame images are not supported")
    if (_int(first, "SamplesPerPixel") or 1) != 1:
        raise ValueError(f"DICOM series {label!r}: colour images are not supported")
    iop = _vector(first, "ImageOrientationPatient", 6, label)
    ps = _vector(first, "PixelSpacing", 2, label)
    shape = (_int(first, "Rows"), _int(first, "Columns"))
    if not all(isinstance(n, int) and n >= 2 for n in shape):
        raise ValueError(f"DICOM series {label!r}: Rows / Columns {shape} are not an image size")
    if not (ps > 0).all():
        raise ValueError(f"DICOM series {label!r}: PixelSpacing {ps.tolist()} must be > 0")
    row, col = iop[:3], iop[3:]
    if (
        abs(np.linalg.norm(row) - 1) > 1e-3
        or abs(np.linalg.norm(col) - 1) > 1e-3
        or abs(row @ col) > 1e-3
    ):
        raise ValueError(
            f"DICOM series {label!r}: ImageOrientationPatient {iop.tolist()} is not two "
            "orthogonal unit vectors; the header is corrupt"
        )
    normal = np.cross(row, col)
    ipp = np.empty((len(headers), 3))
    rescale = []
    for k, h in enumerate(headers):
        if not np.allclose(_vector(h, "ImageOrientationPatient", 6, label), iop, atol=1e-4):
            raise ValueError(
                f"DICOM series {label!r}: images have different ImageOrientationPatient "
                "(a localizer or several stacks in one series); split the series"
            )
        if (_int(h, "Rows"), _int(h, "Columns")) != shape or not np.allclose(
            _vector(h, "PixelSpacing", 2, label), ps, rtol=1e-4
        ):
            raise ValueError(
                f"DICOM series {label!r}: images differ in size or pixel spacing; split the series"
            )
        ipp[k] = _vector(h, "ImagePositionPatient", 3, label)
        rescale.append(_rescale(h, label))
    dist = ipp @ normal
    order = np.argsort(dist, kind="stable")
    dist, ipp = dist[order], ipp[order]
    steps = np.diff(dist)
    scale = max(float(ps.min()), 1e-6)
    if (steps < 1e-3 * scale).any():
        k = int(np.flatnonzero(steps < 1e-3 * scale)[0])
        raise ValueError(
            f"DICOM series {label!r}: several images at position {dist[k]:.3f} mm along "
            "the slice normal (echoes, phases or duplicates); split the series"
        )
    spacing = float(np.median(steps))
    bad = np.abs(steps - spacing) > SPACING_RTOL * spacing + 1e-4
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        gap = float(steps[k])
        ratio = gap / spacing
        why = (
            f"{round(ratio) - 1} missing slice(s)"
            if abs(ratio - round(ratio)) < 0.05 and round(ratio) >= 2
            else "non-uniform slice spacing"
        )
        raise ValueError(
            f"DICOM series {label!r}: {why}: a gap of {gap:.4g} mm between positions "
            f"{dist[k]:.4g} and {dist[k + 1]:.4g} mm where the spacing is {spacing:.4g} mm; "
            "resample the series to uniform spacing (or restore the missing files)"
        )
    step = (ipp[-1] - ipp[0]) / (len(ipp) - 1)
    along = ipp[0] + np.arange(len(ipp))[:, None] * step
    if np.abs(along - ipp).max() > 0.01 * spacing + 1e-3:
        raise ValueError(
            f"DICOM series {label!r}: image positions do not lie on one line; split the series"
        )
    m = np.eye(4)
    m[:3, 0] = step
    m[:3, 1] = ps[0] * col
    m[:3, 2] = ps[1] * row
    m[:3, 3] = ipp[0]
    return {
        "order": order.tolist(),
        "lps_affine": m,
        "spacing": spacing,
        "pixel_spacing": (float(ps[0]), float(ps[1])),
        "orientation": iop.tolist(),
        "shape": shape,
        "dtype": _pixel_dtype(first, label),
        "rescale": rescale,
    }


def _pixel_dtype(h, label) -> np.dtype:
    bits = _int(h, "BitsAllocated")
    signed = _int(h, "PixelRepresentation") == 1
    if bits not in (8, 16, 32):
        raise ValueError(f"DICOM series {label!r}: BitsAllocated {bits!r} is not 8, 16 or 32")
    return np.dtype(f"{'i' if signed else 'u'}{bits // 8}")


def _rescale(h, label) -> tuple[float, float]:
    out = []
    for tag, default in (("RescaleSlope", 1.0), ("RescaleIntercept", 0.0)):
        try:
            value = h.get(tag, None) if hasattr(h, "get") else None
            v = default if value is None or value == "" else float(value)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"DICOM series {label!r}: {tag} {value!r} is not a number") from None
        if not np.isfinite(v) or (tag == "RescaleSlope" and v == 0):
            raise ValueError(f"DICOM series {label!r}: {tag} {v!r} is not usable")
        out.append(v)
    return out[0], out[1]


def _vector(h, tag, n, label) -> np.ndarray:
    try:
        value = h.get(tag, None) if hasattr(h, "get") else None
        v = np.asarray([float(x) for x in value], dtype=np.float64) if value is not None else None
    except (TypeError, ValueError, OverflowError):
        v = np.zeros(0)
    if v is None:
        raise ValueError(
            f"DICOM series {label!r}: an image has no {tag}; the series has no 3D geometry "
            "(secondary capture / screenshot?)"
        )
    if v.shape != (n,) or not np.isfinite(v).all() or np.abs(v).max(initial=0) > 1e7:
        raise ValueError(
            f"DICOM series {label!r}: {tag} must be {n} finite numbers, got {_clip(value)}"
        )
    return v


def _int(h, tag):
    try:
        value = h.get(tag, None) if hasattr(h, "get") else None
        return None if value is None or value == "" else int(value)
    except (TypeError, ValueError, OverflowError):
        return None


def _str(h, tag) -> str:
    try:
        value = h.get(tag, None) if hasattr(h, "get") else None
    except Exception:
        return ""
    return "" if value is None else str(value).strip()[:256]


def _clip(value, limit: int = 80) -> str:
    try:
        text = repr(value)
    except Exception:
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _compressed(h) -> bool:
    try:
        return bool(h.file_meta.TransferSyntaxUID.is_compressed)
    except Exception:  # no file meta: assume the implicit little endian default
        return False


def _read_slice(f, rescale, shape, dtype) -> np.ndarray:
    import pydicom

    try:
        px = pydicom.dcmread(f).pixel_array
    except Exception as exc:
        raise ValueError(
            f"{f}: cannot decode the pixel data ({type(exc).__name__}: "
            f"{' '.join(str(exc).split())[:160]}); a compressed transfer syntax may need "
            "pylibjpeg or gdcm"
        ) from None
    if px.shape != tuple(shape):
        raise ValueError(f"{f}: pixel data of shape {px.shape}, the header says {shape}")
    slope, inter = rescale
    if (slope, inter) == (1.0, 0.0):
        return np.asarray(px, dtype=dtype)
    return (px.astype(np.float64) * slope + inter).astype(dtype)


def _lazy(files, rescale, shape, dtype):
    """``(slices, rows, columns)`` dask array, one chunk (one file read) per slice."""
    import dask.array as da
    from dask import delayed

    read = delayed(_read_slice, pure=True)
    return da.stack(
        [
            da.from_delayed(read(f, r, shape, dtype), shape=shape, dtype=dtype)
            for f, r in zip(files, rescale, strict=True)
        ]
    )
