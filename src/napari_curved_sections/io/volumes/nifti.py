"""NIfTI-1/2 volumes (``.nii``, ``.nii.gz``) opened lazily through nibabel.

The file's ``(i, j, k)`` array becomes a dask array laid out ``(k, j, i)`` for napari (a
lazy transpose, no copy) and nibabel's RAS affine (sform when its code is set, else qform)
becomes the ``(z, y, x)`` world affine by reversing its first three rows and columns (see
:mod:`.geometry`): ``world[::-1] == nibabel.affines.apply_affine(img.affine, (i, j, k))``.

Chunks read only what a surface touches: an uncompressed ``.nii`` is memory-mapped and
cut in 64³ blocks; a ``.nii.gz`` cannot be memory-mapped and gzip cannot seek backwards
cheaply, so it is cut in slabs of whole ``k`` planes (contiguous in the file, ~2 MiB each)
read through one open file handle. Big-endian data are returned in native byte order and
the header's scaling slope/intercept are applied (to float32, or float64 for 32-bit and
wider integers). A 4D file is one 3D frame at a time (``frame``, default 0).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .geometry import check_affine, ras_to_world_affine
from .opened import OpenedVolume

__all__ = ["check_gzip", "open_nifti"]

_BLOCK = 64
_SLAB_BYTES = 2 * 2**20
_UNITS = {"mm": "mm", "micron": "µm", "meter": "m", "unknown": "mm"}


def open_nifti(path, *, frame=None) -> OpenedVolume:
    """Open a ``.nii`` / ``.nii.gz`` file lazily with its world affine.

    Parameters
    ----------
    path : str or os.PathLike
    frame : int, optional
        Frame of a 4D file (default 0); ``metadata["n_frames"]`` says how many there are.

    Returns
    -------
    OpenedVolume
        One level ``(K, J, I)``; ``units`` from the header (``"mm"`` when it says
        "unknown", as NIfTI readers conventionally assume); ``metadata`` with the header
        facts (``format``, ``path``, ``dtype_on_disk``, ``endianness``, ``affine_source``,
        ``slope``, ``intercept``, ``description``, ``frame``, ``n_frames``, ``voxel_size``).

    Raises
    ------
    ValueError
        Not a readable NIfTI (corrupt, truncated, wrong magic), a 2D image, more than 4
        dimensions, a frame out of range, a non-numeric data type, or a zero-determinant
        affine.
    """
    try:
        import nibabel as nib
    except ImportError:
        raise ValueError(
            "reading NIfTI needs nibabel: pip install nibabel (or napari-curved-sections[scans])"
        ) from None

    path = Path(os.fspath(path))
    src = str(path)
    gz = path.name.lower().endswith(".gz")
    try:
        img = nib.load(src, mmap=not gz, keep_file_open=True if gz else None)
        if not isinstance(img, (nib.Nifti1Image, nib.Nifti2Image)):
            raise ValueError(f"{type(img).__name__}, not NIfTI")
        header = img.header
        shape = tuple(int(n) for n in img.shape)
        raw = np.dtype(header.get_data_dtype())
        proxy = img.dataobj
        slope, inter = float(proxy.slope), float(proxy.inter)
        ras = np.asarray(img.affine, dtype=np.float64)
        sform, qform = int(header["sform_code"]), int(header["qform_code"])
        xyz_unit = header.get_xyzt_units()[0]
        descrip = _text(header["descrip"])
        offset = int(proxy.offset)
    except ValueError as exc:
        raise ValueError(f"{src}: not a readable NIfTI file ({exc})") from None
    except Exception as exc:  # nibabel raises many kinds on a corrupt header
        raise ValueError(
            f"{src}: not a readable NIfTI file ({type(exc).__name__}: {_short(exc)})"
        ) from None
    if raw.kind not in "biuf" or raw.fields is not None:
        raise ValueError(
            f"{src}: data type {raw} is not a real scalar type (RGB / complex NIfTI are not "
            "supported); convert it to one scalar channel"
        )
    spatial, n_frames, frame = _dims(shape, frame, src)
    _check_size(path, gz, offset, int(np.prod(shape)) * raw.itemsize)
    affine = check_affine(ras_to_world_affine(ras), src)
    scaled = not (slope == 1.0 and inter == 0.0)
    out = np.result_type(raw.newbyteorder("="), np.float32) if scaled else raw.newbyteorder("=")
    frame_proxy = _Frame(proxy, spatial, frame if len(shape) > 3 else None, out, src)
    arr = _lazy(frame_proxy, spatial, raw.itemsize, gz, path)
    units = _UNITS.get(xyz_unit, "mm")
    meta = {
        "format": "nifti",
        "path": str(path.resolve()),
        "dtype_on_disk": raw.str,
        "endianness": "big" if raw.byteorder == ">" else "little",
        "affine_source": "sform" if sform > 0 else ("qform" if qform > 0 else "none"),
        "ras_affine": ras.tolist(),
        "slope": slope,
        "intercept": inter,
        "description": descrip,
        "frame": frame,
        "n_frames": n_frames,
        "units_in_header": xyz_unit,
    }
    return OpenedVolume.from_affine([arr], affine, units, src, meta)


def check_gzip(path, *, max_bytes=64 * 2**20) -> None:
    """Decompress a ``.gz`` file once (constant memory) to find truncation or corruption.

    A lazily opened ``.nii.gz`` otherwise reports a damaged stream only when a read reaches
    it. Files larger than ``max_bytes`` (compressed) are not checked.

    Raises
    ------
    ValueError
        The stream is truncated or corrupt.
    """
    import zlib

    path = Path(os.fspath(path))
    if path.stat().st_size > max_bytes:
        return
    d = zlib.decompressobj(16 + zlib.MAX_WBITS)
    try:
        with open(path, "rb") as fh:
            while not d.eof and (data := fh.read(2**20)):
                while data and not d.eof:
                    d.decompress(data, 2**22)  # bounded output: a zip bomb stays small
                    data = d.unconsumed_tail
    except zlib.error as exc:
        raise ValueError(f"{path}: corrupt gzip stream ({exc}); the file is damaged") from None
    if not d.eof:
        raise ValueError(f"{path}: truncated .nii.gz (the gzip stream ends early)")


def _dims(shape, frame, src):
    """``(spatial (I, J, K), n_frames, frame)`` of a NIfTI shape, validated."""
    extra = shape[3:]
    while extra and extra[-1] == 1:
        extra = extra[:-1]
    if len(shape) < 3 or min(shape[:3]) < 2:
        raise ValueError(
            f"{src}: a 2D image (shape {shape}); a surface needs a 3D volume with at least 2 "
            "voxels along every axis"
        )
    if len(extra) > 1:
        raise ValueError(
            f"{src}: {len(shape)}D data of shape {shape}; only 3D volumes and 4D series of "
            "3D frames are supported"
        )
    n_frames = extra[0] if extra else 1
    if frame is None:
        frame = 0
    if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)):
        raise ValueError(f"frame must be an int in [0, {n_frames - 1}], got {frame!r}")
    if not 0 <= frame < n_frames:
        raise ValueError(
            f"frame {frame} out of range: {src} has {n_frames} frame(s); choose 0 to "
            f"{n_frames - 1}"
        )
    return shape[:3], int(n_frames), int(frame)


def _check_size(path: Path, gz: bool, offset: int, nbytes: int) -> None:
    """Refuse an uncompressed file shorter than its header says (truncated)."""
    if gz:
        return  # the length is known only after decompression; reads report truncation
    size = path.stat().st_size
    if size < offset + nbytes:
        raise ValueError(
            f"{path}: truncated NIfTI file: {size} bytes, the header needs {offset + nbytes} "
            f"({offset} header + {nbytes} data); the file is incomplete"
        )


class _Frame:
    """One 3D frame of a nibabel array proxy as an array-like dask can slice."""

    ndim = 3

    def __init__(self, proxy, shape, frame, dtype, source):
        self.proxy, self.shape, self.frame, self.dtype = proxy, tuple(shape), frame, dtype
        self.source = source

    def __getitem__(self, index):
        key = tuple(index) if isinstance(index, tuple) else (index,)
        if self.frame is not None:
            key = (*key, *(slice(None),) * (3 - len(key)), self.frame)
        try:
            block = self.proxy[key]
        except Exception as exc:
            raise ValueError(
                f"{self.source}: cannot read the data (truncated or corrupt file?): "
                f"{type(exc).__name__}: {_short(exc)}"
            ) from None
        return np.asarray(block, dtype=self.dtype)


def _lazy(frame: _Frame, spatial, itemsize: int, gz: bool, path: Path):
    """``(K, J, I)`` dask array of a frame (transposed lazily from ``(I, J, K)``)."""
    import dask.array as da
    from dask.base import tokenize

    ni, nj, nk = spatial
    if gz:
        planes = max(1, min(nk, _SLAB_BYTES // max(1, ni * nj * itemsize)))
        chunks = (ni, nj, planes)
    else:
        chunks = (min(ni, _BLOCK), min(nj, _BLOCK), min(nk, _BLOCK))
    st = path.stat()
    name = "nifti-" + tokenize(str(path.resolve()), st.st_mtime_ns, st.st_size, frame.frame)
    arr = da.from_array(
        frame, chunks=chunks, name=name, asarray=False, meta=np.empty((0, 0, 0), frame.dtype)
    )
    return arr.transpose(2, 1, 0)


def _text(value) -> str:
    raw = value.tobytes() if hasattr(value, "tobytes") else bytes(value)
    return raw.split(b"\0", 1)[0].decode("latin-1").strip()


def _short(exc: BaseException, limit: int = 160) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."
