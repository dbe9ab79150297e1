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
wider integers). A 4D file is one 3D frame at a time (``frame``, default 0) or, with
``frame="all"``, one 4D array ``(T, K, J, I)``, frame axis first, each chunk within one
frame. RGB24 voxels become ``(…, 3)`` uint8.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ...units import short_unit
from .geometry import check_affine, ras_to_world_affine
from .opened import OpenedVolume

__all__ = ["check_gzip", "open_nifti"]

_BLOCK = 64
#: largest NIfTI header with its extensions read (vox_offset)
MAX_HEADER_BYTES = 64 * 2**20
_SLAB_BYTES = 2 * 2**20
# nibabel's xyz unit names; "unknown" is the NIfTI default, millimetres by convention
_UNITS = {"mm": "mm", "micron": short_unit("micron"), "meter": "m", "unknown": "mm"}


def open_nifti(path, *, frame=None) -> OpenedVolume:
    """Open a ``.nii`` / ``.nii.gz`` file lazily with its world affine.

    Parameters
    ----------
    path : str or os.PathLike
    frame : int or "all", optional
        Frame of a 4D file (default 0); ``metadata["n_frames"]`` says how many there are;
        ``"all"`` opens every frame as one 4D volume (:attr:`OpenedVolume.time_axis`).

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
    _check_header_size(path, gz)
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
    rgb = raw.names is not None and raw.names[:3] == ("R", "G", "B")
    if rgb and not all(raw.fields[c][0] == np.uint8 for c in "RGB"):
        rgb = False
    if not rgb and (raw.kind not in "biuf" or raw.fields is not None):
        raise ValueError(
            f"{src}: data type {raw} is neither a real scalar type nor RGB24 (complex NIfTI "
            "are not supported); convert it to one scalar channel"
        )
    spatial, n_frames, frame = _dims(shape, frame, src)
    _check_size(path, gz, offset, int(np.prod(shape)) * raw.itemsize)
    frame_bytes = int(np.prod(spatial)) * raw.itemsize
    if frame == "all":
        span = (0, frame_bytes * n_frames)
    else:
        span = (frame_bytes * frame, frame_bytes * (frame + 1))
    if gz:
        _check_gz_read(path, offset, span)
    affine = check_affine(ras_to_world_affine(ras), src)
    scaled = not (slope == 1.0 and inter == 0.0) and not rgb
    if rgb:
        out = np.dtype(np.uint8)
    elif scaled:
        out = np.result_type(raw.newbyteorder("="), np.float32)
    else:
        out = raw.newbyteorder("=")
    which = frame if len(shape) > 3 else None
    if frame == "all" and n_frames == 1:
        which = 0 if len(shape) > 3 else None
    frame_proxy = _Frame(proxy, spatial, which, out, src, n_frames=n_frames, rgb=rgb)
    if gz:
        frame_proxy.whole = _GzipData(path, offset + span[0], span[1] - span[0], raw,
                                      frame_proxy.shape[: 4 if which == "all" else 3])  # fmt: skip
        frame_proxy.scaling = (slope, inter) if scaled else None
    arr = _lazy(frame_proxy, raw.itemsize, gz, path)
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
        "data_end": int(offset + span[1]),
    }
    if rgb:
        meta["colour"] = "rgb"
    return OpenedVolume.from_affine(
        [arr], affine, units, src, meta, time_axis=frame_proxy.frame == "all"
    )


#: Most bytes deflate can inflate one compressed byte to (1032:1 for a run of one byte),
#: with some slack for the gzip members' headers.
MAX_DEFLATE_RATIO = 1040


def _check_gz_read(path: Path, offset: int, span: tuple) -> None:
    """Refuse a ``.nii.gz`` whose data cannot be read within the memory budget or that
    cannot hold what its header declares, before anything is decompressed.

    gzip cannot seek: the data (the frame asked for) are decompressed once, in one pass,
    and held (:class:`_GzipData`), so they must fit the memory budget; a file declaring
    more than :data:`MAX_DEFLATE_RATIO` times its compressed size is truncated or lying
    (one pass through a multi-member stream of zeros would take minutes to say so)."""
    from ..._budget import default_budget, format_bytes

    need = span[1] - span[0]
    limit = default_budget()
    if need > limit:
        raise ValueError(
            f"{path}: its data take {format_bytes(need)}, more than the memory budget of "
            f"{format_bytes(limit)}; a .nii.gz is decompressed whole (gzip cannot seek): "
            "gunzip it to .nii (memory-mapped, read in pieces) or raise the memory budget "
            "(memory_budget= / --memory-budget)"
        )
    size = path.stat().st_size
    if offset + span[1] > MAX_DEFLATE_RATIO * size:
        raise ValueError(
            f"{path}: truncated .nii.gz: the header declares {format_bytes(span[1])} of "
            f"data, but {format_bytes(size)} of gzip can hold at most "
            f"{format_bytes(MAX_DEFLATE_RATIO * size)}; the file is incomplete or its header "
            "is wrong"
        )


class _GzipData:
    """The data of a ``.nii.gz`` (one frame, or all), decompressed once on first use — one
    pass through the stream, members included — and held: chunks are then slices of it
    (a lazily read gzip restarts from its first byte at every backward seek)."""

    def __init__(self, path: Path, start: int, nbytes: int, dtype: np.dtype, shape: tuple):
        import threading

        self.path, self.start, self.nbytes = path, int(start), int(nbytes)
        self.dtype, self.shape = dtype, tuple(int(n) for n in shape)
        self._array = None
        self._lock = threading.Lock()

    def array(self) -> np.ndarray:
        """The data, ``(I, J, K[, T])`` in the file's dtype (read on the first call)."""
        with self._lock:
            if self._array is None:
                self._array = self._read()
            return self._array

    def _read(self) -> np.ndarray:
        import gzip
        import zlib

        buf = np.empty(self.nbytes, np.uint8)
        try:
            with gzip.open(self.path, "rb") as fh:
                fh.seek(self.start)  # forward: decompressed and dropped, constant memory
                got, view = 0, memoryview(buf)
                while got < self.nbytes:
                    n = fh.readinto(view[got : got + (1 << 24)])
                    if not n:
                        break
                    got += n
                if got == self.nbytes:  # near the stream's end: reach it (gzip checks CRC)
                    for _ in range(256):  # at most 16 MiB past the data
                        if not fh.read(1 << 16):
                            break
        except (OSError, EOFError, zlib.error) as exc:
            raise ValueError(
                f"{self.path}: cannot read the data (corrupt .nii.gz): {_short(exc)}"
            ) from None
        if got < self.nbytes:
            raise ValueError(
                f"{self.path}: truncated .nii.gz: the data end after {got} of {self.nbytes} "
                "bytes; the file is incomplete"
            )
        return buf.view(self.dtype).reshape(self.shape, order="F")


def _check_header_size(path: Path, gz: bool) -> None:
    """Refuse a header (with its extensions) larger than :data:`MAX_HEADER_BYTES` before
    nibabel reads it into memory: ``vox_offset`` says where the data start."""
    import gzip
    import struct

    try:
        if gz:
            with gzip.open(path, "rb") as fh:
                head = fh.read(544)
        else:
            with open(path, "rb") as fh:
                head = fh.read(544)
    except (OSError, EOFError):
        return  # nibabel says what is wrong with the file
    if len(head) < 348:
        return
    for end in "<>":
        (sizeof_hdr,) = struct.unpack(f"{end}i", head[:4])
        if sizeof_hdr == 348:
            offset = struct.unpack(f"{end}f", head[108:112])[0]
            break
        if sizeof_hdr == 540 and len(head) >= 176:
            offset = struct.unpack(f"{end}q", head[168:176])[0]
            break
    else:
        return
    if np.isfinite(offset) and offset > MAX_HEADER_BYTES:
        raise ValueError(
            f"{path}: the NIfTI header says its data start at byte {offset:.0f} (vox_offset): "
            f"{offset / 2**20:.0f} MiB of header extensions, more than {MAX_HEADER_BYTES >> 20} "
            "MiB; the file is damaged or not an image (strip the extensions)"
        )


def check_gzip(path, *, max_bytes=64 * 2**20, max_output=None) -> None:
    """Decompress a ``.gz`` file once (constant memory) to find truncation or corruption.

    A lazily opened ``.nii.gz`` otherwise reports a damaged stream only when a read reaches
    it. Files larger than ``max_bytes`` (compressed) are not checked; with ``max_output``
    the check stops after that many decompressed bytes (the end of the data read).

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
    out = 0
    try:
        with open(path, "rb") as fh:
            while not d.eof and (data := fh.read(2**20)):
                while data and not d.eof:
                    out += len(d.decompress(data, 2**22))  # bounded: a zip bomb stays small
                    data = d.unconsumed_tail
                    if max_output is not None and out > max_output + 2**20:
                        return  # past the data's end (their trailer, CRC included, checked)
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
    if frame == "all":
        return shape[:3], int(n_frames), "all"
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
    """A nibabel array proxy as an array-like dask can slice: one 3D frame ``(I, J, K)``
    (``frame`` an int, or None for a 3D file) or every frame ``(I, J, K, T)``
    (``frame="all"``); RGB24 voxels become a trailing axis of 3 uint8 channels."""

    def __init__(self, proxy, shape, frame, dtype, source, *, n_frames=1, rgb=False):
        self.proxy, self.frame, self.dtype, self.source = proxy, frame, dtype, source
        self.rgb = rgb
        self.whole, self.scaling = None, None  # a .nii.gz: its _GzipData, (slope, inter)
        grid = tuple(shape) + ((int(n_frames),) if frame == "all" else ())
        self.shape = grid + ((3,) if rgb else ())
        self.ndim = len(self.shape)

    def __getitem__(self, index):
        key = tuple(index) if isinstance(index, tuple) else (index,)
        key = (*key, *(slice(None),) * (self.ndim - len(key)))
        channels = key[-1] if self.rgb else None
        key = key[:-1] if self.rgb else key
        if self.whole is not None:  # .nii.gz: held after one pass
            block = self.whole.array()[key]
            if self.scaling is not None:
                from nibabel.volumeutils import apply_read_scaling

                block = apply_read_scaling(block, *self.scaling)
            if self.rgb:
                block = np.stack([block["R"], block["G"], block["B"]], axis=-1)[..., channels]
            return np.asarray(block, dtype=self.dtype)
        if self.frame not in (None, "all"):
            key = (*key, self.frame)
        try:
            block = self.proxy[key]
        except Exception as exc:
            raise ValueError(
                f"{self.source}: cannot read the data (truncated or corrupt file?): "
                f"{type(exc).__name__}: {_short(exc)}"
            ) from None
        if self.rgb:
            block = np.stack([block["R"], block["G"], block["B"]], axis=-1)[..., channels]
        return np.asarray(block, dtype=self.dtype)


def _lazy(frame: _Frame, itemsize: int, gz: bool, path: Path):
    """``(K, J, I)`` dask array of a frame (transposed lazily from ``(I, J, K)``), or
    ``(T, K, J, I)`` of every frame; RGB keeps its channel axis last."""
    import dask.array as da
    from dask.base import tokenize

    ni, nj, nk = frame.shape[:3]
    if gz:
        planes = max(1, min(nk, _SLAB_BYTES // max(1, ni * nj * itemsize)))
        chunks = (ni, nj, planes)
    else:
        chunks = (min(ni, _BLOCK), min(nj, _BLOCK), min(nk, _BLOCK))
    if frame.frame == "all":
        chunks = (*chunks, 1)
    if frame.rgb:
        chunks = (*chunks, 3)
    st = path.stat()
    name = "nifti-" + tokenize(str(path.resolve()), st.st_mtime_ns, st.st_size, frame.frame)
    arr = da.from_array(
        frame,
        chunks=chunks,
        name=name,
        asarray=False,
        meta=np.empty((0,) * frame.ndim, frame.dtype),
    )
    order = (3, 2, 1, 0) if frame.frame == "all" else (2, 1, 0)
    return arr.transpose(*order, *((len(order),) if frame.rgb else ()))


def _text(value) -> str:
    raw = value.tobytes() if hasattr(value, "tobytes") else bytes(value)
    return raw.split(b"\0", 1)[0].decode("latin-1").strip()


def _short(exc: BaseException, limit: int = 160) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."
