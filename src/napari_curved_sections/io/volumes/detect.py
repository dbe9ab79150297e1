"""What kind of volume a path holds — the one place that sniffs files and folders.

Used by :func:`~.dispatch.open_volume` and by the napari reader hook, so both agree on
what a path is. Every file looked at is opened non-blocking and checked with ``fstat`` on
the open descriptor: a FIFO, socket or device is never read (it would block or never end).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["NIFTI_SUFFIXES", "has_dicom", "is_dicom_file", "is_zarr", "volume_kind"]

NIFTI_SUFFIXES = (".nii", ".nii.gz")
TIFF_SUFFIXES = (".tif", ".tiff")
DICOM_SUFFIXES = (".dcm", ".dicom")
#: zarr v2 / v3 metadata files that make a directory a zarr array or group
ZARR_MARKERS = ("zarr.json", ".zarray", ".zgroup", ".zattrs")
#: files looked at when sniffing a folder for DICOM
SNIFF_FILES = 64


def is_zarr(path) -> bool:
    """True when ``path`` is a directory holding zarr (v2 or v3) metadata."""
    p = Path(os.fspath(path))
    return p.is_dir() and any((p / m).exists() for m in ZARR_MARKERS)


def read_head(path, n: int) -> bytes:
    """The first ``n`` bytes of a regular file, or ``b""`` for anything else or on error.

    Opened with ``O_NONBLOCK`` and checked with ``fstat``: a FIFO (or a symlink to one)
    neither blocks nor is read.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(os.fspath(path), flags)
    except OSError:
        return b""
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return b""
        return os.read(fd, n)
    except OSError:
        return b""
    finally:
        os.close(fd)


def is_dicom_file(path) -> bool:
    """True for a regular file with the DICOM preamble (``DICM`` at byte 128)."""
    return read_head(path, 132)[128:132] == b"DICM"


def has_dicom(folder, limit: int = SNIFF_FILES) -> bool:
    """True when one of the first ``limit`` files of ``folder`` (recursively) is DICOM."""
    p = Path(os.fspath(folder))
    if not p.is_dir() or is_zarr(p):
        return False
    seen = 0
    for dirpath, _, names in os.walk(p):
        for n in sorted(names):
            seen += 1
            if seen > limit:
                return False
            if is_dicom_file(os.path.join(dirpath, n)):
                return True
    return False


def volume_kind(path, *, sniff: bool = False) -> str | None:
    """The format of ``path``: ``"sample"``, ``"nifti"``, ``"dicom"`` (a file or a folder),
    ``"zarr"`` (zarr or OME-Zarr), ``"tiff"``, ``"npy"``, or None when unknown.

    Parameters
    ----------
    path : str or os.PathLike
    sniff : bool
        Look into a folder that is not zarr and call it DICOM only when one of its first
        files is (the reader hook: a folder of anything else is not ours). Without it such a
        folder is ``"dicom"`` and opening it says what is missing.
    """
    spec = os.fspath(path)
    if spec.startswith("sample:"):
        return "sample"
    p = Path(spec)
    name = p.name.lower()
    if p.is_dir():
        if is_zarr(p):
            return "zarr"
        return "dicom" if not sniff or has_dicom(p) else None
    if name.endswith(NIFTI_SUFFIXES):
        return "nifti"
    if name.endswith(TIFF_SUFFIXES):
        return "tiff"
    if name.endswith(".npy"):
        return "npy"
    if name.endswith(DICOM_SUFFIXES) or is_dicom_file(p):
        return "dicom"
    return None
