"""Which volume a session was made on: record it, find it again, compare its geometry.

A :class:`~.document.VolumeSpec` holds the volume's source (a path relative to the
document's folder when the volume lies below it, else absolute; or a ``sample:`` name),
its data index → world ``(z, y, x)`` affine, shape, dtype and units. Sessions written by
the napari plugin carry one per volume they used (:class:`~.document.VolumeEntry`); the
CLI uses its affine for files without geometry, and the napari reader opens a recorded
volume when the viewer lacks it and warns when the open volume's geometry differs
(:func:`geometry_differences` names each difference).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .document import Document, VolumeSpec

__all__ = [
    "geometry_differences",
    "outside_document",
    "resolve_source",
    "spatial_shape",
    "volume_spec",
    "with_document_path",
]

#: world-length tolerance of geometry comparisons, in units of the smallest voxel
_TOL = 1e-4


def volume_spec(source, affine, shape, dtype, units=None, *, document=None) -> VolumeSpec:
    """A :class:`VolumeSpec` of a volume.

    Parameters
    ----------
    source : str or os.PathLike
        File / folder path, or ``sample:NAME``.
    affine : array-like (4, 4)
        Data index → world ``(z, y, x)``.
    shape : sequence of int
    dtype : numpy dtype-like
    units : str, optional
    document : str or os.PathLike, optional
        Where the document will be written: a path below its folder is stored relative.
    """
    src = os.fspath(source)
    if not src.startswith("sample:"):
        src = _relative(Path(src).resolve(), document)
    return VolumeSpec(
        source=src,
        affine=[[float(v) for v in row] for row in np.asarray(affine, dtype=np.float64)],
        shape=[int(n) for n in shape],
        dtype=np.dtype(dtype).name,
        units=units or None,
    )


def _relative(path: Path, document) -> str:
    if document is not None:
        folder = Path(os.fspath(document)).resolve().parent
        try:
            return path.relative_to(folder).as_posix()
        except ValueError:
            pass
    return path.as_posix()


def with_document_path(doc: Document, document) -> Document:
    """``doc`` with its volume sources relative to ``document``'s folder when below it."""
    entries = []
    for entry in doc.volumes:
        spec = entry.recorded
        if spec is not None and not spec.source.startswith("sample:"):
            src = Path(spec.source)
            if src.is_absolute():
                moved = spec.model_copy(update={"source": _relative(src, document)})
                entry = entry.model_copy(update={"recorded": moved})
        entries.append(entry)
    return doc.model_copy(update={"volumes": entries})


def resolve_source(spec: VolumeSpec, document=None) -> str:
    """The recorded source as an openable path (relative ones against ``document``'s folder)."""
    if spec.source.startswith("sample:"):
        return spec.source
    src = Path(spec.source)
    if not src.is_absolute() and document is not None:
        src = Path(os.fspath(document)).resolve().parent / src
    return str(src)


def outside_document(spec: VolumeSpec, document=None) -> str | None:
    """Why a session's recorded volume must not be opened unasked, or None when it may.

    A document names its volume; opening it reads whatever the path points at (a huge
    folder, a device, someone else's data). Only a sample or a path inside the document's
    own folder (symbolic links resolved) is opened on its own; ``../x`` or an absolute path
    elsewhere needs the user's word: the napari plugin leaves it to them (they open it),
    the CLI takes the volume from its command line only.

    Returns
    -------
    str or None
        One line naming the path and where it points, for a notification.
    """
    if spec.source.startswith("sample:"):
        return None
    src = resolve_source(spec, document)
    if document is None:
        return (
            f"the session's volume {spec.source!r} is not opened: the session has no folder "
            "to confine it to; open the volume yourself, then the session"
        )
    folder = os.path.realpath(Path(os.fspath(document)).parent)
    real = os.path.realpath(src)
    if real == folder or os.path.commonpath([real, folder]) != folder:
        return (
            f"the session's volume {spec.source!r} lies outside the session's folder ({real}); "
            "it is not opened unasked: open it yourself if you trust it, then the session"
        )
    return None


def spatial_shape(shape) -> tuple:
    """The ``(Z, Y, X)`` of a volume's shape: ``(Z, Y, X)``, ``(Z, Y, X, C<=4)``, a time
    series ``(T, Z, Y, X)`` (a 4D layer: frame axis first) or ``(T, Z, Y, X, C)``."""
    shape = tuple(int(n) for n in shape)
    if (len(shape) == 4 and shape[-1] > 4) or len(shape) >= 5:
        return shape[1:4]
    return shape[:3]


def geometry_differences(spec: VolumeSpec, *, affine, shape, dtype=None, units=None) -> list:
    """What differs between a recorded volume and an open one, one phrase per difference.

    Compares the spatial shape (:func:`spatial_shape`: a session of a 4D series records
    the frame axis, a frame of it is the same volume), the voxel size, the origin (world
    position of voxel 0), the direction of the voxel axes (angle), the dtype and the
    units. Empty when they agree (to 1e-4 voxel for lengths).
    """
    out = []
    rec = np.asarray(spec.affine, dtype=np.float64)
    now = np.asarray(affine, dtype=np.float64)
    if spatial_shape(spec.shape) != spatial_shape(shape):
        out.append(f"shape {spatial_shape(shape)} (recorded {spatial_shape(spec.shape)})")
    v_rec = np.linalg.norm(rec[:3, :3], axis=0)
    v_now = np.linalg.norm(now[:3, :3], axis=0)
    tol = _TOL * float(min(v_rec.min(), v_now.min()))
    if np.abs(v_rec - v_now).max() > tol:
        out.append(f"voxel size {_fmt(v_now)} (recorded {_fmt(v_rec)})")
    if np.abs(rec[:3, 3] - now[:3, 3]).max() > tol:
        out.append(f"origin {_fmt(now[:3, 3])} (recorded {_fmt(rec[:3, 3])})")
    cos = np.sum((rec[:3, :3] / v_rec) * (now[:3, :3] / v_now), axis=0)
    angle = float(np.degrees(np.arccos(np.clip(cos, -1, 1))).max())
    if angle > 1e-3:
        out.append(f"voxel axes turned by up to {angle:.3g} degrees")
    if dtype is not None and np.dtype(dtype).name != spec.dtype:
        out.append(f"dtype {np.dtype(dtype).name} (recorded {spec.dtype})")
    if units is not None and spec.units is not None and units != spec.units:
        out.append(f"units {units!r} (recorded {spec.units!r})")
    return out


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"
