"""The opened-volume type every format module returns: lazy levels and their world geometry.

World coordinates are millimetres (or the file's unit) in napari's ``(z, y, x)`` order,
equal to RAS+ reversed, ``world = (S, A, R)`` (see :mod:`.geometry`). An
:class:`OpenedVolume` carries the full data index → world ``affine`` (oblique scans keep
their direction matrix) and :meth:`OpenedVolume.layer_kwargs` is what a napari layer of it
needs. The helpers below are shared by the format modules: :func:`checked` (voxel size and
origin usable), :func:`spatial` (the accepted array layouts) and :func:`without_geometry`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .geometry import check_affine, world_affine_summary

__all__ = ["OpenedVolume", "checked", "spatial", "without_geometry"]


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
    time_axis : bool
        True when the levels have a leading frame axis: a 4D series opened whole
        (``open_volume(path, frame="all")``), ``(T, Z, Y, X[, C])``; :meth:`frame` gives one
        3D frame. ``scale``, ``translate`` and ``affine`` are the spatial geometry of every
        frame.
    missing_chunks : MissingChunks or None
        zarr volumes: the chunk files read so far that were absent (read as the fill
        value; :class:`~.ome_zarr.MissingChunks`). None for other formats.
    """

    levels: list
    scale: np.ndarray
    translate: np.ndarray
    units: str | None
    source: str
    affine: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)
    has_geometry: bool = True
    time_axis: bool = False
    missing_chunks: object = None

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
    def from_affine(
        cls, levels, affine, units, source, metadata=None, *, time_axis=False
    ) -> OpenedVolume:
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
            time_axis=time_axis,
        )

    @property
    def n_frames(self) -> int:
        """Number of frames of the levels (1 without :attr:`time_axis`)."""
        return int(self.levels[0].shape[0]) if self.time_axis else 1

    def frame(self, k: int) -> OpenedVolume:
        """Frame ``k`` of a 4D volume as a 3D volume of the same geometry (lazy)."""
        if not self.time_axis:
            if k != 0:
                raise ValueError(f"volume {self.source!r} has one frame; frame {k} does not exist")
            return self
        if (
            isinstance(k, bool)
            or not isinstance(k, (int, np.integer))
            or not (0 <= k < self.n_frames)
        ):
            raise ValueError(
                f"frame {k!r} out of range: {self.source!r} has {self.n_frames} frames; "
                f"choose 0 to {self.n_frames - 1}"
            )
        meta = {key: v for key, v in self.metadata.items() if key not in ("source",)}
        meta["frame"] = int(k)
        return OpenedVolume(
            [lv[int(k)] for lv in self.levels],
            self.scale,
            self.translate,
            self.units,
            self.source,
            affine=self.affine.copy(),
            metadata=meta,
            has_geometry=self.has_geometry,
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

        With :attr:`time_axis` the frame axis comes first with scale 1 (one step of the time
        slider per frame) and the spatial map is unchanged.
        """
        out = {"units": self.units or "pixel"}
        if self.axis_aligned:
            out.update(
                scale=tuple(map(float, self.scale)), translate=tuple(map(float, self.translate))
            )
        else:
            voxel = np.linalg.norm(self.affine[:3, :3], axis=0)
            direction = self.affine.copy()
            direction[:3, :3] = self.affine[:3, :3] / voxel
            out.update(scale=tuple(map(float, voxel)), translate=(0.0, 0.0, 0.0), affine=direction)
        if self.time_axis:
            out["scale"] = (1.0, *out["scale"])
            out["translate"] = (0.0, *out["translate"])
            if "affine" in out:
                m = np.eye(5)
                m[1:, 1:] = out["affine"]
                out["affine"] = m
            out["units"] = ("pixel", *(out["units"],) * 3)
        return out


def checked(vol: OpenedVolume) -> OpenedVolume:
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


def spatial(arr, source: str):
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


def without_geometry(arr, path: Path, fmt: str) -> OpenedVolume:
    """One level, 1 voxel = 1 unit at the origin: a file that records no voxel size."""
    return OpenedVolume(
        [spatial(arr, str(path))],
        np.ones(3),
        np.zeros(3),
        None,
        str(path),
        metadata={"format": fmt, "path": str(path)},
        has_geometry=False,
    )
