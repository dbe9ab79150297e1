"""DICOM series folders and DICOM files opened lazily through pydicom (imported only when used).

What is opened
    A folder (searched recursively, bounded by :data:`MAX_FILES` and
    :data:`MAX_WALK_SECONDS`) is grouped by ``SeriesInstanceUID`` — one choice per series
    (and per stack of an enhanced object holding several). A single file opens its own
    object: an enhanced multi-frame image (Enhanced CT / MR / PET, Legacy Converted
    Enhanced), or a multi-frame object without patient geometry (ultrasound, secondary
    capture: opened in voxel units, ``has_geometry=False``).

Frames and geometry
    Every image is a list of frames. A classic single-frame file is one frame with its
    top-level ``ImagePositionPatient`` / ``ImageOrientationPatient`` / ``PixelSpacing`` /
    ``RescaleSlope``; an enhanced object's frame ``k`` takes them from its
    ``PerFrameFunctionalGroupsSequence[k]``, else from the
    ``SharedFunctionalGroupsSequence`` (``PlanePositionSequence``,
    ``PlaneOrientationSequence``, ``PixelMeasuresSequence``,
    ``PixelValueTransformationSequence``). Frames are sorted by their position along the
    slice normal ``n = row × column`` — never by ``InstanceNumber``. Several frames at one
    position are time points when a temporal key tells them apart
    (``TemporalPositionIndex`` of the frame content, ``TemporalPositionIdentifier``,
    ``TriggerTime``, ``AcquisitionNumber``): the volume is then 4D, frame axis first
    (``open_volume(path, frame="all")``; one frame otherwise). The index → LPS affine has the
    columns ``(IPP_last − IPP_0) / (n − 1)`` (the slice step, which keeps a gantry tilt as a
    shear), ``PixelSpacing[0] · column direction`` and ``PixelSpacing[1] · row direction``;
    LPS becomes RAS (x, y negated) and RAS the napari world ``(S, A, R)`` (see
    :mod:`.geometry`).

Uneven slice spacing
    A missing slice or variable spacing is opened on the finest grid that holds every true
    slice position (at most :data:`MAX_GRID_FACTOR` times as many slices); slices between
    them are interpolated linearly along the normal from their two neighbours, so sampling
    the grid trilinearly equals sampling linearly between the true positions. The metadata
    carry the exact positions and one ``notice`` saying so.

Pixels
    Decoded by pydicom's pixel handlers: native, deflated, RLE, and — with their packages —
    JPEG baseline / lossless (``pylibjpeg`` + ``pylibjpeg-libjpeg``), JPEG-LS
    (``pyjpegls``), JPEG 2000 / HTJ2K (``pylibjpeg`` + ``pylibjpeg-openjpeg``). Every file is
    read with its own pixel description (bits, sign); the volume's dtype holds them all.
    ``RescaleSlope`` / ``RescaleIntercept`` are applied per frame (to float32). Colour (RGB,
    YBR converted to RGB) becomes ``(…, 3)`` uint8. One dask graph layer holds the whole
    series, one chunk per frame.

Refused with one ``ValueError`` naming the file and the tag, before anything is read
lazily: a folder without DICOM images, several series when none is chosen (the message
lists them), a 2D image, frames of different orientation, size or pixel spacing, a frame
without a position or orientation, a ``NumberOfFrames`` that disagrees with the pixel data,
truncated pixel data, a transfer syntax without a decoder (naming the package to install),
positions that are not on one line, spacing too irregular for a grid.
"""

from __future__ import annotations

import os
import stat
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .geometry import check_affine, lps_to_ras
from .opened import OpenedVolume

__all__ = ["DicomSeries", "list_dicom_series", "open_dicom", "series_geometry"]

#: most files looked at in one folder (a guard against opening a whole disk)
MAX_FILES = 100_000
#: longest walk of one folder, seconds (a slow or huge file system)
MAX_WALK_SECONDS = 20.0
#: relative tolerance of slice spacing uniformity
SPACING_RTOL = 0.01
#: an uneven series is put on a grid of at most this many times its slice count
MAX_GRID_FACTOR = 8
#: largest header read from a deflated file while listing, and largest inflated file
MAX_INFLATED_BYTES = 256 * 2**20
_HEADER_TAGS = [
    "SOPClassUID",
    "SeriesInstanceUID",
    "SeriesDescription",
    "SeriesNumber",
    "Modality",
    "Rows",
    "NumberOfFrames",
]
#: decoders of the compressed transfer syntaxes: what to install when one is missing
_DECODERS = {
    "1.2.840.10008.1.2.4.50": "pylibjpeg pylibjpeg-libjpeg",
    "1.2.840.10008.1.2.4.51": "pylibjpeg pylibjpeg-libjpeg",
    "1.2.840.10008.1.2.4.57": "pylibjpeg pylibjpeg-libjpeg",
    "1.2.840.10008.1.2.4.70": "pylibjpeg pylibjpeg-libjpeg",
    "1.2.840.10008.1.2.4.80": "pyjpegls",
    "1.2.840.10008.1.2.4.81": "pyjpegls",
    "1.2.840.10008.1.2.4.90": "pylibjpeg pylibjpeg-openjpeg",
    "1.2.840.10008.1.2.4.91": "pylibjpeg pylibjpeg-openjpeg",
    "1.2.840.10008.1.2.4.201": "pylibjpeg pylibjpeg-openjpeg",
    "1.2.840.10008.1.2.4.202": "pylibjpeg pylibjpeg-openjpeg",
    "1.2.840.10008.1.2.4.203": "pylibjpeg pylibjpeg-openjpeg",
    "1.2.840.10008.1.2.5": "pylibjpeg pylibjpeg-rle",
}
_DEFLATED = "1.2.840.10008.1.2.1.99"


@dataclass
class DicomSeries:
    """One series of a DICOM folder (or one stack of an enhanced object).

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
    stack : str or None
        The StackID of an enhanced object holding several stacks (None otherwise).
    """

    uid: str
    description: str
    number: int | None
    modality: str
    files: list = field(default_factory=list)
    stack: str | None = None

    @property
    def label(self) -> str:
        """A short human name: the description, else the series number, else the UID."""
        if self.description:
            name = self.description
        else:
            name = f"series {self.number}" if self.number is not None else self.uid
        return name if self.stack is None else f"{name} stack {self.stack}"

    @property
    def key(self) -> str:
        """What ``series=`` takes to open exactly this one: the UID (``UID/stack`` for a
        stack)."""
        return self.uid if self.stack is None else f"{self.uid}/{self.stack}"


# ---- safe file access -------------------------------------------------------------------
def _open_regular(path):
    """A binary file object of a regular file, opened non-blocking and ``fstat``-checked."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    fd = os.open(os.fspath(path), flags)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ValueError(f"{path}: not a regular file (a FIFO, socket or device)")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


@dataclass
class _PixelData:
    """Where a file's pixel data are: value offset, length (None: encapsulated), the
    encapsulated fragments ``(offset, length)`` and the basic offset table's frame count."""

    offset: int
    length: int | None
    fragments: list = field(default_factory=list)
    table_frames: int = 0


def _read_header(path, *, specific_tags=None):
    """``(dataset without pixels, _PixelData or None)`` of one file (``None`` when
    ``specific_tags`` is given: a listing does not look at the pixels).

    Raises
    ------
    ValueError
        Not a regular file, no DICM preamble, a deflated dataset inflating to more than
        :data:`MAX_INFLATED_BYTES`, truncated pixel data.
    """
    import pydicom
    from pydicom.filereader import _read_file_meta_info, read_preamble

    with _open_regular(path) as fh:
        size = os.fstat(fh.fileno()).st_size
        try:
            read_preamble(fh, False)
            meta = _read_file_meta_info(fh)
        except Exception:
            raise ValueError(f"{path}: not a DICOM file (no DICM preamble)") from None
        tsuid = str(meta.get("TransferSyntaxUID", "") or "")
        if tsuid == _DEFLATED:
            body = _inflate(fh, path, MAX_INFLATED_BYTES)
            ds = pydicom.filereader.read_dataset(
                body,
                is_implicit_VR=False,
                is_little_endian=True,
                stop_when=lambda tag, vr, length: tag >= 0x7FE00008,
                specific_tags=specific_tags,
            )
            ds.file_meta = meta
            if specific_tags is not None:
                return ds, None
            return ds, _pixel_layout(body, len(body.getbuffer()), True, False, path)
        fh.seek(0)
        ds = pydicom.dcmread(fh, stop_before_pixels=True, specific_tags=specific_tags)
        if specific_tags is not None:
            return ds, None
        little = tsuid != "1.2.840.10008.1.2.2"
        implicit = tsuid in ("", "1.2.840.10008.1.2")
        return ds, _pixel_layout(fh, size, little, implicit, path)


def _inflate(fh, path, limit):
    """The inflated dataset of a Deflated Explicit VR Little Endian file (``fh`` just after
    its file meta group), in bounded steps: a deflate bomb stops at ``limit`` bytes."""
    import io
    import zlib

    d = zlib.decompressobj(-zlib.MAX_WBITS)
    out, total = [], 0
    while chunk := fh.read(2**20):
        while chunk:
            part = d.decompress(chunk, 2**22)
            total += len(part)
            if total > limit:
                raise ValueError(
                    f"{path}: TransferSyntaxUID (0002,0010) Deflated Explicit VR Little Endian: "
                    f"the dataset inflates to more than {limit >> 20} MiB; inflate it with a "
                    "DICOM tool (e.g. dcmconv +te) or check the file"
                )
            out.append(part)
            chunk = d.unconsumed_tail
    return io.BytesIO(b"".join(out))


def _pixel_layout(fh, size, little, implicit, path) -> _PixelData | None:
    """Read the pixel data element header at the current position and walk the
    fragments of encapsulated data (headers only): truncation is found here."""
    import struct

    end = "<" if little else ">"
    start = fh.tell()
    head = fh.read(8)
    if len(head) < 8:
        return None
    group, elem = struct.unpack(f"{end}HH", head[:4])
    if (group, elem) not in ((0x7FE0, 0x0010), (0x7FE0, 0x0008), (0x7FE0, 0x0009)):
        return None
    if implicit:
        (length,) = struct.unpack(f"{end}L", head[4:8])
    else:
        more = fh.read(4)
        if len(more) < 4:
            raise ValueError(f"{path}: truncated PixelData (7FE0,0010) element header")
        (length,) = struct.unpack(f"{end}L", more)
    offset = fh.tell()
    del start
    if length != 0xFFFFFFFF:
        if offset + length > size:
            raise ValueError(
                f"{path}: truncated PixelData (7FE0,0010): {size - offset} bytes of the "
                f"{length} it declares; the file is incomplete"
            )
        return _PixelData(offset, length)
    pix = _PixelData(offset, None)
    pos, first = offset, True
    while True:
        fh.seek(pos)
        item = fh.read(8)
        if len(item) < 8:
            raise ValueError(
                f"{path}: truncated compressed PixelData (7FE0,0010): the file ends before "
                f"the sequence delimiter (after {len(pix.fragments)} fragment(s))"
            )
        g, e, n = struct.unpack("<HHL", item)
        if (g, e) == (0xFFFE, 0xE0DD):
            break
        if (g, e) != (0xFFFE, 0xE000):
            raise ValueError(
                f"{path}: corrupt compressed PixelData (7FE0,0010): item tag "
                f"({g:04X},{e:04X}) where a fragment should be"
            )
        if pos + 8 + n > size:
            raise ValueError(
                f"{path}: truncated compressed PixelData (7FE0,0010): fragment "
                f"{len(pix.fragments)} needs {n} bytes, the file has {size - pos - 8}"
            )
        if first:
            pix.table_frames = n // 4
            first = False
        else:
            pix.fragments.append((pos + 8, n))
        pos += 8 + n
    return pix


# ---- listing ----------------------------------------------------------------------------
def _walk(root: Path):
    """Regular files under ``root``, bounded in count and time."""
    n, t0 = 0, time.monotonic()
    for dirpath, dirs, names in os.walk(root):
        dirs.sort()
        for name in sorted(names):
            n += 1
            if n > MAX_FILES:
                raise ValueError(
                    f"{root}: more than {MAX_FILES} files; give the folder of one study"
                )
            if time.monotonic() - t0 > MAX_WALK_SECONDS:
                raise ValueError(
                    f"{root}: listing took more than {MAX_WALK_SECONDS:g} s ({n} files); give "
                    "the folder of one study"
                )
            f = os.path.join(dirpath, name)
            try:
                if stat.S_ISREG(os.stat(f).st_mode):
                    yield f
            except OSError:
                continue


def _pydicom():
    try:
        import pydicom
    except ImportError:
        raise ValueError(
            "reading DICOM needs pydicom: pip install pydicom (or napari-curved-sections[scans])"
        ) from None
    return pydicom


def list_dicom_series(folder) -> list[DicomSeries]:
    """The DICOM image series in ``folder`` (recursively), by series number then UID.

    ``folder`` may also be one DICOM file: its own object. Files that are not DICOM (no
    ``DICM`` preamble, unreadable, not a regular file) and DICOM files without pixel data or
    a SeriesInstanceUID (DICOMDIR, reports) are skipped. An enhanced object with several
    stacks gives one entry per stack.

    Raises
    ------
    ValueError
        ``folder`` is neither a directory nor a file, or the walk exceeds
        :data:`MAX_FILES` files or :data:`MAX_WALK_SECONDS`.
    """
    _pydicom()
    root = Path(os.fspath(folder))
    if root.is_file():
        files = [str(root)]
    elif root.is_dir():
        files = _walk(root)
    else:
        raise ValueError(f"{root}: not a folder; give the folder holding the DICOM files")
    groups: dict[tuple, DicomSeries] = {}
    single = root.is_file()
    for f in files:
        try:
            ds, _ = _read_header(f, specific_tags=_HEADER_TAGS)
        except ValueError as exc:
            if single and "not a DICOM file" not in str(exc):
                raise  # the one file asked for: say what is wrong with it
            continue
        except Exception:  # not DICOM, or unreadable: not part of any series
            continue
        uid = _str(ds, "SeriesInstanceUID")
        if not uid or "Rows" not in ds:
            continue
        stacks = _stacks_of(f, ds)
        for stack in stacks:
            key = (uid, stack)
            if key not in groups:
                groups[key] = DicomSeries(
                    uid, _str(ds, "SeriesDescription"), _int(ds, "SeriesNumber"),
                    _str(ds, "Modality"), stack=stack,
                )  # fmt: skip
            groups[key].files.append(f)
    return sorted(
        groups.values(), key=lambda s: (s.number is None, s.number or 0, s.uid, s.stack or "")
    )


def _stacks_of(f, ds) -> list:
    """``[None]``, or the StackIDs of a multi-frame object holding several stacks."""
    if (_int(ds, "NumberOfFrames") or 1) <= 1:
        return [None]
    try:
        full, _ = _read_header(f, specific_tags=["PerFrameFunctionalGroupsSequence"])
        per = full.get("PerFrameFunctionalGroupsSequence") or []
        ids = {_str(_group_item(g, "FrameContentSequence"), "StackID") for g in per}
    except Exception:
        return [None]
    ids.discard("")
    return (
        sorted(ids, key=lambda s: (not s.isdigit(), int(s) if s.isdigit() else 0, s))
        if len(ids) > 1
        else [None]
    )


def open_dicom(folder, *, series=None, frame=None) -> OpenedVolume:
    """Open one DICOM series of ``folder`` (or the object of one DICOM file) lazily with its
    world affine.

    Parameters
    ----------
    folder : str or os.PathLike
        A folder of DICOM files, or one DICOM file.
    series : str or int, optional
        SeriesInstanceUID (``UID/stack`` for one stack), SeriesDescription (when unique) or
        index into :func:`list_dicom_series`; needed only when there are several.
    frame : int or "all", optional
        Time point of a 4D series (default 0); ``"all"`` gives the 4D volume, frame axis
        first.

    Returns
    -------
    OpenedVolume
        One level ``(slices, rows, columns)`` (``(frames, slices, rows, columns)`` with
        ``frame="all"``, ``(…, 3)`` uint8 for colour), ``units="mm"``, ``metadata`` with
        ``modality``, ``series_description``, ``series_uid``, ``series_number``,
        ``n_slices``, ``n_frames``, ``frame``, ``slice_spacing``, ``pixel_spacing``,
        ``voxel_size``, ``transfer_syntax``, ``slice_positions`` and ``notice`` (uneven
        spacing) …

    Raises
    ------
    ValueError
        See the module docstring.
    """
    found = list_dicom_series(folder)
    if not found:
        what = (
            "file is not a DICOM image" if Path(folder).is_file() else "folder has no DICOM images"
        )
        raise ValueError(
            f"{folder}: this {what} (files need the DICM preamble and pixel data); give "
            "the folder of one series or an enhanced multi-frame file"
        )
    chosen = _choose(found, series, folder)
    return _open_series(chosen, str(folder), frame)


def _choose(found, series, folder) -> DicomSeries:
    listing = "; ".join(
        f"{i}: {s.label!r} ({s.modality or '?'}, {len(s.files)} files, uid {s.key})"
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
        by_key = [s for s in found if s.key == series]
        by_uid = [s for s in found if s.uid == series]
        by_desc = [s for s in found if s.description == series]
        if by_key:
            return by_key[0]
        if len(by_uid) == 1:
            return by_uid[0]
        if len(by_desc) == 1:
            return by_desc[0]
        if series.isdigit() and int(series) < len(found):
            return found[int(series)]
        if len(by_desc) > 1 or len(by_uid) > 1:
            raise ValueError(
                f"{folder}: {max(len(by_desc), len(by_uid))} series or stacks match "
                f"{series!r}; choose by UID/stack or index: {listing}"
            )
    raise ValueError(f"{folder}: no DICOM series {series!r}; the folder holds: {listing}")


# ---- frames of one object -----------------------------------------------------------------
def _group_item(groups, seq: str):
    """The first item of ``groups[seq]``, or None."""
    try:
        value = groups.get(seq) if groups is not None else None
        return value[0] if value else None
    except Exception:
        return None


def _fg(per, shared, seq: str, tag: str):
    """``tag`` of ``seq`` in the per-frame groups item, else the shared one, else None."""
    for groups in (per, shared):
        item = _group_item(groups, seq)
        if item is not None and tag in item:
            return item.get(tag)
    return None


_PIXEL_TAGS = (
    "Rows",
    "Columns",
    "BitsAllocated",
    "BitsStored",
    "PixelRepresentation",
    "SamplesPerPixel",
    "PhotometricInterpretation",
)


def _frames_of(ds, path: str, pix: _PixelData | None) -> list[dict]:
    """One mapping per frame of an object, with the tags :func:`series_geometry` reads."""
    n = _int(ds, "NumberOfFrames") or 1
    if n < 1:
        raise ValueError(f"{path}: NumberOfFrames (0028,0008) is {n}; the header is corrupt")
    _check_frame_count(ds, path, pix, n)
    base = {t: ds.get(t) for t in _PIXEL_TAGS}
    base["_file"] = path
    base["_tsuid"] = str(getattr(getattr(ds, "file_meta", None), "TransferSyntaxUID", "") or "")
    per_seq = ds.get("PerFrameFunctionalGroupsSequence")
    shared_seq = ds.get("SharedFunctionalGroupsSequence")
    if per_seq is None and shared_seq is None:
        frames = []
        for k in range(n):
            f = dict(base)
            for t in (
                "ImagePositionPatient",
                "ImageOrientationPatient",
                "PixelSpacing",
                "RescaleSlope",
                "RescaleIntercept",
                "TemporalPositionIdentifier",
                "TriggerTime",
                "AcquisitionNumber",
            ):
                f[t] = ds.get(t)
            f["_frame"] = k if n > 1 else None
            f["_label"] = path if n == 1 else f"{path} frame {k}"
            frames.append(f)
        if n > 1 and "ImagePositionPatient" not in ds:
            for f in frames:
                f["_no_geometry"] = True
        return frames
    if per_seq is not None and len(per_seq) != n:
        raise ValueError(
            f"{path}: PerFrameFunctionalGroupsSequence (5200,9230) has {len(per_seq)} "
            f"item(s) but NumberOfFrames (0028,0008) is {n}; the header is corrupt"
        )
    shared = shared_seq[0] if shared_seq else None
    frames = []
    for k in range(n):
        per = per_seq[k] if per_seq is not None else None
        f = dict(base)
        f["_frame"] = k
        f["_label"] = f"{path} frame {k}"
        for seq, tag, name in (
            ("PlanePositionSequence", "ImagePositionPatient", "PlanePositionSequence"),
            ("PlaneOrientationSequence", "ImageOrientationPatient", "PlaneOrientationSequence"),
            ("PixelMeasuresSequence", "PixelSpacing", "PixelMeasuresSequence"),
        ):
            value = _fg(per, shared, seq, tag)
            if value is None:
                raise ValueError(
                    f"{path}: frame {k} has no {name} > {tag} in its per-frame or shared "
                    "functional groups (5200,9230 / 5200,9229); the object has no 3D geometry"
                )
            f[tag] = value
        for tag in ("RescaleSlope", "RescaleIntercept"):
            value = _fg(per, shared, "PixelValueTransformationSequence", tag)
            f[tag] = value if value is not None else ds.get(tag)
        content = _group_item(per, "FrameContentSequence")
        f["TemporalPositionIndex"] = content.get("TemporalPositionIndex") if content else None
        f["_stack"] = _str(content, "StackID") or None if content is not None else None
        trig = _fg(per, shared, "CardiacSynchronizationSequence", "NominalCardiacTriggerDelayTime")
        f["TriggerTime"] = trig
        frames.append(f)
    return frames


def _check_frame_count(ds, path, pix: _PixelData | None, n: int) -> None:
    if pix is None:
        raise ValueError(f"{path}: no PixelData (7FE0,0010) element; not an image")
    rows, cols = _int(ds, "Rows") or 0, _int(ds, "Columns") or 0
    bits, samples = _int(ds, "BitsAllocated") or 0, _int(ds, "SamplesPerPixel") or 1
    if pix.length is not None:
        frame_bytes = rows * cols * samples * bits // 8
        if bits % 8 == 0 and frame_bytes > 0:
            photometric = _str(ds, "PhotometricInterpretation")
            if photometric.startswith("YBR_FULL_422"):
                frame_bytes = frame_bytes * 2 // 3
            have = pix.length // frame_bytes
            if pix.length < n * frame_bytes or have > n:
                raise ValueError(
                    f"{path}: NumberOfFrames (0028,0008) is {n} but PixelData (7FE0,0010) "
                    f"holds {pix.length} bytes = {pix.length / frame_bytes:.4g} frame(s) of "
                    f"{rows} x {cols} x {samples} x {bits} bits; the file is inconsistent"
                )
        return
    if pix.table_frames and pix.table_frames != n:
        raise ValueError(
            f"{path}: NumberOfFrames (0028,0008) is {n} but the basic offset table of "
            f"PixelData (7FE0,0010) lists {pix.table_frames} frame(s); the file is inconsistent"
        )
    if len(pix.fragments) < n:
        raise ValueError(
            f"{path}: NumberOfFrames (0028,0008) is {n} but PixelData (7FE0,0010) holds "
            f"{len(pix.fragments)} compressed fragment(s); frames are missing"
        )


# ---- the series -----------------------------------------------------------------------------
def _open_series(s: DicomSeries, folder: str, frame=None) -> OpenedVolume:
    frames, first_ds = [], None
    for f in sorted(s.files):
        try:
            ds, pix = _read_header(f)
        except ValueError:
            raise
        except Exception as exc:
            raise ValueError(f"{f}: unreadable DICOM header ({type(exc).__name__})") from None
        first_ds = first_ds if first_ds is not None else ds
        object_frames = _frames_of(ds, f, pix)
        if s.stack is not None:
            object_frames = [fr for fr in object_frames if fr.get("_stack") == s.stack]
        frames.extend(object_frames)
    _check_decoders(frames)
    if frames and all(fr.get("_no_geometry") for fr in frames):
        return _open_without_geometry(frames, s, folder, first_ds)
    geo = series_geometry(frames, s.label)
    grid = geo["grid"]  # (T, Z) rows of frame indices or (k0, k1, w) blends
    n_t = len(grid)
    if frame is None:
        frame = 0
    if frame != "all":
        if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)):
            raise ValueError(f"frame must be an int in [0, {n_t - 1}] or 'all', got {frame!r}")
        if not 0 <= frame < n_t:
            raise ValueError(
                f"frame {frame} out of range: {s.label!r} has {n_t} frame(s); choose 0 to "
                f"{n_t - 1}"
            )
    out_dtype, colour = _output_dtype(frames, geo, s.label)
    shape = geo["shape"]
    arr = _lazy(frames, grid, shape, out_dtype, colour, geo["rescale"])
    first = grid[0][0]
    _read_frame(_ref(frames[first]), geo["rescale"][first], shape, out_dtype, colour)
    time_axis = frame == "all" and n_t > 1
    if not time_axis:
        frame = 0 if frame == "all" else int(frame)
        arr = arr[frame]
    world = check_affine(np.eye(4)[[2, 1, 0, 3]] @ lps_to_ras(geo["lps_affine"]), s.label)
    h0 = first_ds
    meta = {
        "format": "dicom",
        "path": str(Path(folder).resolve()),
        "modality": s.modality,
        "series_description": s.description,
        "series_uid": s.uid,
        "series_number": s.number,
        "stack": s.stack,
        "study_description": _str(h0, "StudyDescription"),
        "manufacturer": _str(h0, "Manufacturer"),
        "sop_class": _sop_name(h0),
        "transfer_syntax": _syntax_name(frames[0]["_tsuid"]),
        "n_slices": len(grid[0]),
        "n_frames": n_t,
        "frame": frame,
        "slice_spacing": geo["spacing"],
        "slice_positions": geo["positions"],
        "pixel_spacing": list(geo["pixel_spacing"]),
        "orientation": list(geo["orientation"]),
        "rescale": "applied" if out_dtype == np.float32 and not colour else "identity",
        "colour": "rgb" if colour else None,
    }
    if geo.get("notice"):
        meta["notice"] = geo["notice"]
    source = f"{folder} [{s.label}]"
    return OpenedVolume.from_affine([arr], world, "mm", source, meta, time_axis=time_axis)


def _open_without_geometry(frames, s, folder, ds) -> OpenedVolume:
    """A multi-frame object without patient geometry: frames in file order, voxel units."""
    from .opened import without_geometry

    if len(frames) < 2:
        raise ValueError(f"{folder}: a single 2D frame; a surface needs a 3D volume")
    _same_size(frames, s.label)
    grid = [list(range(len(frames)))]
    shape = (_int(frames[0], "Rows"), _int(frames[0], "Columns"))
    rescale = [_rescale(f, s.label) for f in frames]
    geo = {"rescale": rescale}
    out_dtype, colour = _output_dtype(frames, geo, s.label)
    arr = _lazy(frames, grid, shape, out_dtype, colour, rescale)[0]
    _read_frame(_ref(frames[0]), rescale[0], shape, out_dtype, colour)
    vol = without_geometry(arr, Path(folder), "dicom")
    vol.metadata.update(
        modality=s.modality,
        series_description=s.description,
        series_uid=s.uid,
        sop_class=_sop_name(ds),
        transfer_syntax=_syntax_name(frames[0]["_tsuid"]),
        n_slices=len(frames),
        n_frames=1,
        frame=0,
        colour="rgb" if colour else None,
        notice=(
            f"{Path(folder).name}: no patient geometry (no functional groups or "
            "ImagePositionPatient): opened in voxel units, frames in file order"
        ),
    )
    return vol


def _sop_name(ds) -> str:
    try:
        return str(ds.SOPClassUID.name)
    except Exception:
        return _str(ds, "SOPClassUID")


def _syntax_name(tsuid: str) -> str:
    try:
        from pydicom.uid import UID

        return UID(tsuid).name if tsuid else "Implicit VR Little Endian"
    except Exception:
        return tsuid


def _check_decoders(frames) -> None:
    """One line naming a transfer syntax without an installed decoder and its package."""
    from pydicom.pixels import get_decoder
    from pydicom.uid import UID

    for tsuid in sorted({f["_tsuid"] for f in frames if f["_tsuid"]}):
        uid = UID(tsuid)
        if not uid.is_compressed or tsuid == _DEFLATED:
            continue
        try:
            ok = get_decoder(uid).is_available
        except Exception:
            ok = False
        if not ok:
            file = next(f["_file"] for f in frames if f["_tsuid"] == tsuid)
            pkg = _DECODERS.get(tsuid)
            hint = f"pip install {pkg}" if pkg else "no Python decoder is known for it"
            raise ValueError(
                f"{file}: TransferSyntaxUID (0002,0010) {uid.name} ({tsuid}) has no decoder "
                f"installed; {hint} (or napari-curved-sections[scans])"
            )


def _output_dtype(frames, geo, label):
    """The dtype holding every frame (its own bits and sign), float32 when rescaled or
    interpolated; uint8 for colour."""
    colours = {(_int(f, "SamplesPerPixel") or 1) for f in frames}
    if len(colours) > 1:
        bad = next(f for f in frames if (_int(f, "SamplesPerPixel") or 1) != 1)
        raise ValueError(
            f"DICOM series {label!r}: {bad['_label']} is colour (SamplesPerPixel (0028,0002) "
            f"{_int(bad, 'SamplesPerPixel')}) in a greyscale series; split the series"
        )
    colour = colours.pop() != 1
    if colour:
        if (_int(frames[0], "SamplesPerPixel") or 1) != 3:
            raise ValueError(
                f"DICOM series {label!r}: SamplesPerPixel (0028,0002) "
                f"{_int(frames[0], 'SamplesPerPixel')}; colour must be 3 samples"
            )
        return np.dtype(np.uint8), True
    dtypes = {_pixel_dtype(f, f["_label"]) for f in frames}
    raw = np.result_type(*dtypes)
    if raw.kind == "u" and any(d.kind == "i" for d in dtypes):
        raw = np.result_type(raw, np.int8)
    scaled = any(r != (1.0, 0.0) for r in geo["rescale"])
    blended = any(isinstance(k, tuple) for row in geo.get("grid", []) for k in row)
    if scaled or blended:
        return np.dtype(np.float32), False
    return np.dtype(raw), False


def series_geometry(headers, label: str = "series") -> dict:
    """Sort frames along the slice normal and derive their LPS affine.

    Parameters
    ----------
    headers : list of pydicom.Dataset (or mappings with the same keywords)
        One per frame (a single-frame image is one frame), any order.
    label : str
        Name for messages.

    Returns
    -------
    dict
        ``order`` (indices sorting ``headers`` along the normal, the first time point),
        ``grid`` (per time point, per grid slice: a header index, or ``(k0, k1, w)``: the
        slice interpolated between headers ``k0`` and ``k1`` with weight ``w`` on ``k1``),
        ``lps_affine`` (4, 4) index ``(slice, row, column)`` → LPS mm, ``spacing``,
        ``positions`` (the true positions along the normal, mm), ``notice`` (uneven
        spacing, else None), ``pixel_spacing``, ``orientation``, ``shape`` (rows,
        columns), ``dtype``, ``rescale`` (per header, ``(slope, intercept)``).

    Raises
    ------
    ValueError
        Missing or malformed geometry tags, mixed orientation / size / spacing, fewer than
        two slices, several images at one position without a temporal key, positions not on
        a line, or spacing too irregular for a grid.
    """
    if len(headers) < 2:
        where = headers[0].get("_label", "") if headers and hasattr(headers[0], "get") else ""
        raise ValueError(
            f"DICOM series {label!r} has {len(headers)} image(s): a 2D image; a surface "
            "needs a 3D series of at least 2 slices"
            + (f" (open the folder of its series, not {where})" if where else "")
        )
    first = headers[0]
    iop = _vector(first, "ImageOrientationPatient", 6, label)
    ps = _vector(first, "PixelSpacing", 2, label)
    shape = _same_size(headers, label)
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
            where = _where(h)
            raise ValueError(
                f"DICOM series {label!r}: {where}images have different "
                "ImageOrientationPatient (0020,0037) (a localizer or several stacks in one "
                "series); split the series"
            )
        if not np.allclose(_vector(h, "PixelSpacing", 2, label), ps, rtol=1e-4):
            raise ValueError(
                f"DICOM series {label!r}: {_where(h)}images differ in pixel spacing; split "
                "the series"
            )
        ipp[k] = _vector(h, "ImagePositionPatient", 3, label)
        rescale.append(_rescale(h, label))
    dist = ipp @ normal
    scale = max(float(ps.min()), 1e-6)
    times = _time_points(headers, dist, scale, label)
    order = np.argsort(dist[times[0]], kind="stable")
    first_t = [times[0][i] for i in order]
    d0 = dist[first_t]
    for t in times[1:]:
        dt = np.sort(dist[t])
        if len(dt) != len(d0) or np.abs(dt - d0).max() > 1e-3 * scale + 1e-4:
            raise ValueError(
                f"DICOM series {label!r}: its time points have different slice positions; "
                "split the series"
            )
    steps = np.diff(d0)
    grid_z, spacing, notice = _grid(d0, steps, label)
    p = ipp[first_t]
    span = d0[-1] - d0[0]
    direction = (p[-1] - p[0]) / span  # world displacement per mm along the normal
    along = p[0] + (d0 - d0[0])[:, None] * direction
    if np.abs(along - p).max() > 0.01 * spacing + 1e-3:
        raise ValueError(
            f"DICOM series {label!r}: ImagePositionPatient (0020,0032) of its images do not "
            "lie on one line; split the series"
        )
    grid = []
    for t in times:
        srt = [t[i] for i in np.argsort(dist[t], kind="stable")]
        grid.append(
            [srt[g] if isinstance(g, int) else (srt[g[0]], srt[g[1]], g[2]) for g in grid_z]
        )
    m = np.eye(4)
    m[:3, 0] = direction * spacing
    m[:3, 1] = ps[0] * col
    m[:3, 2] = ps[1] * row
    m[:3, 3] = p[0]
    return {
        "order": [int(i) for i in first_t],
        "grid": grid,
        "lps_affine": m,
        "spacing": spacing,
        "positions": [float(x) for x in d0],
        "notice": notice,
        "pixel_spacing": (float(ps[0]), float(ps[1])),
        "orientation": iop.tolist(),
        "shape": shape,
        "dtype": _pixel_dtype(first, label),
        "rescale": rescale,
    }


def _where(h) -> str:
    label = h.get("_label") if hasattr(h, "get") else None
    return f"{label}: " if label else ""


def _same_size(headers, label) -> tuple[int, int]:
    first = headers[0]
    shape = (_int(first, "Rows"), _int(first, "Columns"))
    if not all(isinstance(n, int) and n >= 2 for n in shape):
        raise ValueError(f"DICOM series {label!r}: Rows / Columns {shape} are not an image size")
    for h in headers:
        if (_int(h, "Rows"), _int(h, "Columns")) != shape:
            raise ValueError(
                f"DICOM series {label!r}: {_where(h)}images differ in size (Rows / Columns "
                f"{(_int(h, 'Rows'), _int(h, 'Columns'))} vs {shape}); split the series"
            )
    return shape


_TIME_KEYS = (
    "TemporalPositionIndex",
    "TemporalPositionIdentifier",
    "TriggerTime",
    "AcquisitionNumber",
)


def _time_points(headers, dist, scale, label) -> list[list[int]]:
    """Header indices per time point (one list when every position is unique)."""
    srt = np.argsort(dist, kind="stable")
    ranks = np.empty(len(dist), dtype=np.int64)
    ranks[srt] = np.concatenate([[0], np.cumsum(np.diff(dist[srt]) > 1e-3 * scale)])
    counts = np.bincount(ranks)
    if counts.max() == 1:
        return [list(range(len(headers)))]
    for key in _TIME_KEYS:
        values = [h.get(key) if hasattr(h, "get") else None for h in headers]
        if any(v is None or v == "" for v in values):
            continue
        try:
            values = [float(v) for v in values]
        except (TypeError, ValueError):
            continue
        levels = sorted(set(values))
        groups = [[i for i, v in enumerate(values) if v == lv] for lv in levels]
        if len(groups) < 2 or len({len(g) for g in groups}) != 1:
            continue
        if all(len(set(ranks[g].tolist())) == len(g) for g in groups):
            return groups
    k = int(np.flatnonzero(counts > 1)[0])
    pos = float(dist[ranks == k][0])
    raise ValueError(
        f"DICOM series {label!r}: several images at position {pos:.3f} mm along the slice "
        "normal and no temporal key (TemporalPositionIndex, TriggerTime, …) separates them "
        "(echoes or duplicates); split the series"
    )


def _grid(d, steps, label):
    """Grid slices through the true positions ``d``: ``(slices, spacing, notice)``; a slice
    is a position index, or ``(k0, k1, w)`` interpolated between positions."""
    smallest = float(steps.min())
    if smallest < 1e-4:
        raise ValueError(
            f"DICOM series {label!r}: several images at one position; split the series"
        )
    median = float(np.median(steps))
    if (np.abs(steps - median) <= SPACING_RTOL * median + 1e-4).all():
        return list(range(len(d))), median, None
    span = float(d[-1] - d[0])
    spacing = None
    for div in range(1, 2 * MAX_GRID_FACTOR + 1):
        g = smallest / div
        n = round(span / g)
        if n + 1 > MAX_GRID_FACTOR * len(d):
            break
        g = span / n
        k = (d - d[0]) / g
        if (np.abs(k - np.round(k)) * g <= SPACING_RTOL * g + 1e-3).all():
            spacing = g
            break
    if spacing is None:
        raise ValueError(
            f"DICOM series {label!r}: slice spacing too irregular for a grid holding every "
            f"slice (steps {smallest:.4g} to {float(steps.max()):.4g} mm); resample the "
            "series to uniform spacing"
        )
    n = round(span / spacing) + 1
    at = np.round((d - d[0]) / spacing).astype(int)
    slices = []
    for j in range(n):
        k1 = int(np.searchsorted(at, j))
        if k1 < len(at) and at[k1] == j:
            slices.append(k1)
        else:
            k0 = k1 - 1
            w = (j - at[k0]) / (at[k1] - at[k0])
            slices.append((k0, k1, float(w)))
    missing = n - len(d)
    ratio = steps / spacing
    why = (
        f"{missing} missing slice(s)"
        if (np.abs(ratio - np.round(ratio)) < 0.05).all() and abs(median - spacing) < 1e-3
        else f"uneven slice spacing ({smallest:.4g} to {float(steps.max()):.4g} mm)"
    )
    notice = (
        f"DICOM series {label!r}: {why}; opened on a {spacing:.4g} mm grid through its "
        f"{len(d)} exact slice positions, the {missing} slice(s) between them interpolated "
        "linearly"
    )
    return slices, float(spacing), notice


def _pixel_dtype(h, label) -> np.dtype:
    bits = _int(h, "BitsAllocated")
    signed = _int(h, "PixelRepresentation") == 1
    if bits not in (8, 16, 32):
        raise ValueError(
            f"DICOM series {label!r}: BitsAllocated (0028,0100) {bits!r} is not 8, 16 or 32"
        )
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
            f"DICOM series {label!r}: {_where(h)}an image has no {tag}; the series has no 3D "
            "geometry (secondary capture / screenshot?)"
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


# ---- pixels -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Ref:
    """Where one frame is: its file, its index in a multi-frame file (None: the only
    one), its BitsStored (colour wider than 8 bits is shifted to 8)."""

    file: str
    index: int | None
    bits_stored: int | None


def _ref(frame: dict) -> _Ref:
    return _Ref(frame["_file"], frame["_frame"], _int(frame, "BitsStored"))


def _read_frame(ref: _Ref, rescale, shape, dtype, colour) -> np.ndarray:
    """One frame decoded with its own file's pixel description, rescaled, as ``dtype``."""
    from pydicom.pixels import pixel_array

    f, index = ref.file, ref.index
    try:
        with _open_regular(f) as fh:
            px = pixel_array(fh, index=index)
    except ValueError as exc:
        if "not a regular file" in str(exc):
            raise
        px, err = None, exc
    except Exception as exc:
        px, err = None, exc
    if px is None:
        where = f"{f}" if index is None else f"{f} frame {index}"
        raise ValueError(
            f"{where}: cannot decode PixelData (7FE0,0010) ({type(err).__name__}: "
            f"{' '.join(str(err).split())[:160]}); the file is damaged or truncated"
        ) from None
    want = (*shape, 3) if colour else tuple(shape)
    if px.shape != want:
        raise ValueError(
            f"{f}: pixel data of shape {px.shape}, the header (Rows, Columns) says {want}"
        )
    if colour:
        if px.dtype.itemsize > 1:
            stored = ref.bits_stored or 8 * px.dtype.itemsize
            px = np.right_shift(px, max(0, stored - 8))
        return np.clip(px, 0, 255).astype(np.uint8)
    slope, inter = rescale
    if (slope, inter) == (1.0, 0.0):
        return np.asarray(px, dtype=dtype)
    return (px.astype(np.float64) * slope + inter).astype(dtype)


def _blend(a, b, w, dtype):
    out = (1.0 - w) * a.astype(np.float64) + w * b.astype(np.float64)
    if np.dtype(dtype).kind in "ui":
        out = np.round(out)
    return out.astype(dtype)


def _lazy(frames, grid, shape, dtype, colour, rescale):
    """``(T, Z, rows, columns[, 3])`` dask array in one graph layer, one chunk per frame."""
    import dask.array as da
    from dask.base import tokenize
    from dask.highlevelgraph import HighLevelGraph

    n_t, n_z = len(grid), len(grid[0])
    stamp = []
    for f in {fr["_file"] for fr in frames}:
        try:
            st = os.stat(f)
            stamp.append((f, st.st_mtime_ns, st.st_size))
        except OSError:
            stamp.append((f, 0, 0))
    name = "dicom-" + tokenize(sorted(stamp), grid, str(dtype), colour, rescale)
    tail = (0, 0, 0) if colour else (0, 0)
    refs = [_ref(fr) for fr in frames]
    dsk = {}
    for t in range(n_t):
        for z in range(n_z):
            g = grid[t][z]
            if isinstance(g, tuple):
                k0, k1, w = g
                a = (_read_frame, refs[k0], rescale[k0], shape, dtype, colour)
                b = (_read_frame, refs[k1], rescale[k1], shape, dtype, colour)
                task = (_blend, a, b, w, dtype)
            else:
                task = (_read_frame, refs[g], rescale[g], shape, dtype, colour)
            dsk[(name, t, z, *tail)] = (np.expand_dims, task, (0, 1))
    chunks = ((1,) * n_t, (1,) * n_z, (shape[0],), (shape[1],)) + (((3,),) if colour else ())
    graph = HighLevelGraph.from_collections(name, dsk, dependencies=())
    meta = np.empty((0,) * len(chunks), dtype=dtype)
    return da.Array(graph, name, chunks, meta=meta)
