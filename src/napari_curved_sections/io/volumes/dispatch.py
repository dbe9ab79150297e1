"""``open_volume``: the one entry point that opens any supported volume, for the batch CLI,
the console API and the napari readers alike.

:func:`~.detect.volume_kind` says what a path is; the format module opens it; every
result passes :func:`~.opened.checked`. Errors from a corrupt or foreign file become one
``ValueError`` naming the path.
"""

from __future__ import annotations

import os
from pathlib import Path

from .detect import volume_kind
from .dicom import list_dicom_series, open_dicom
from .nifti import check_gzip, open_nifti
from .npy import open_npy
from .ome_zarr import open_zarr
from .opened import OpenedVolume, checked
from .sample import SAMPLES, open_sample
from .tiff import open_tiff

__all__ = ["open_volume", "open_volumes"]


def open_volume(path, *, frame=None, series=None) -> OpenedVolume:
    """Open a volume lazily with its geometry (see the module docstring for what it can be).

    Parameters
    ----------
    path : str or os.PathLike
        A file (a DICOM file opens its own object, e.g. an enhanced multi-frame image), a
        folder (OME-Zarr / zarr, or DICOM files) or ``sample:NAME``.
    frame : int or "all", optional
        Frame of a 4D NIfTI or DICOM time series (default 0; the number of frames is
        ``metadata["n_frames"]``); ``"all"`` opens the whole series as one 4D volume, frame
        axis first (:attr:`OpenedVolume.time_axis`, :meth:`OpenedVolume.frame`).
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
    kind = volume_kind(spec)
    if frame is not None and kind not in ("nifti", "dicom"):
        raise ValueError(
            f"frame applies to 4D NIfTI and DICOM series only, not {spec!r}; remove it"
        )
    if series is not None and kind != "dicom":
        raise ValueError(f"series applies to DICOM folders only, not {spec!r}; remove it")
    if kind == "sample":
        return open_sample(spec)
    path = Path(spec)
    if not path.exists():
        raise ValueError(
            f"volume {spec!r} does not exist (give a NIfTI, DICOM folder, zarr / OME-Zarr, "
            f"TIFF or .npy path, or one of {', '.join(SAMPLES)})"
        )
    if kind is None:
        raise ValueError(
            f"volume {spec!r}: unknown kind of file; give a NIfTI (.nii, .nii.gz), a DICOM "
            "folder or file, a zarr / OME-Zarr directory, a TIFF (.tif) or a .npy file"
        )
    try:
        return checked(_open(kind, path, frame=frame, series=series))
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


def open_volumes(path, *, frame=None) -> list:
    """Every volume of ``path``: one per DICOM series (and stack) of a folder, else the one.

    What a viewer opens when a file or folder is dropped: a ``.nii.gz`` is decompressed once
    (constant memory) so that a damaged stream is reported now, not at the first draw; a
    series that cannot be opened is reported without stopping the others.

    Parameters
    ----------
    path : str or os.PathLike
    frame : int or "all", optional
        As in :func:`open_volume` (``"all"``: 4D series whole).

    Returns
    -------
    list of (OpenedVolume or None, str or None)
        A volume and None, or None and the one-line problem of that series.

    Raises
    ------
    ValueError
        The file (or the folder as a whole) cannot be read.
    """
    p = Path(os.fspath(path))
    kind = volume_kind(p)
    if kind not in ("nifti", "dicom"):
        frame = None  # other formats have no frames: a session's zarr / TIFF / .npy volume
    if kind != "dicom" or not p.is_dir():
        vol = open_volume(p, frame=frame)  # a .nii.gz too large is refused before the check
        if p.name.lower().endswith(".gz") and kind == "nifti":
            check_gzip(p, max_output=vol.metadata.get("data_end"))
        return [(vol, None)]
    found = list_dicom_series(p)
    if len(found) <= 1:
        return [(open_volume(p, frame=frame), None)]
    out = []
    for s in found:
        try:
            out.append((open_volume(p, series=s.key, frame=frame), None))
        except ValueError as exc:
            out.append((None, f"DICOM series {s.label!r} not opened: {exc}"))
    return out


def _open(kind: str, path: Path, *, frame, series) -> OpenedVolume:
    if kind == "nifti":
        return open_nifti(path, frame=frame)
    if kind == "dicom":
        return open_dicom(path, series=series, frame=frame)
    if kind == "zarr":
        return open_zarr(path)
    if kind == "tiff":
        return open_tiff(path)
    return open_npy(path)
