"""A napari image layer seen as a volume to sample in world coordinates.

:class:`VolumeSource` holds the array (level 0 of a pyramid), the layer's data → world
transform in the form :func:`napari_curved_sections.sample` takes (``scale``,
``translate``, ``affine``; rotate/shear folded into ``affine``), the smallest voxel
spacing in world units, and samples world points ``(..., 3)`` ``(z, y, x)`` through the
core. A lazy (dask) volume that fits :data:`IN_MEMORY_VOLUME_BYTES` is
read into memory once per layer and data object (the viewer's
:class:`~.state.ViewerState` holds the copy), so interactive rebuilds do not regenerate or
re-read chunks; a larger one is sampled chunk by chunk by the core.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from .._warmup import stages_for, volume_key
from ..sampling import sample
from ..sampling.colour import check_rgb
from .warmup import NAPARI_SHAPES

__all__ = ["ArrayCache", "VolumeSource", "follow_frames", "layer_frame"]

#: dask volumes up to this many bytes are read into memory once per layer
IN_MEMORY_VOLUME_BYTES = 512 * 2**20


class ArrayCache:
    """The in-memory copy of one layer's lazy (dask) volume, computed once per data object.

    Thread-safe: renders read it from worker threads.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._hit: tuple | None = None  # (data, array)
        self._frame: tuple | None = None  # (data, frame, data[frame])

    def frame_of(self, data, frame: int):
        """``data[frame]`` of a time series, the same object while the data and the frame
        stay (so :meth:`get` keeps its in-memory copy while the time slider stays)."""
        with self._lock:
            hit = self._frame
            if hit is not None and hit[0] is data and hit[1] == frame:
                return hit[2]
        out = data[frame]
        with self._lock:
            self._frame = (data, frame, out)
        return out

    def get(self, data, compute):
        """``compute(data)`` the first time ``data`` is asked for, the stored copy after."""
        with self._lock:
            hit = self._hit
            if hit is not None and hit[0] is data:
                return hit[1]
        arr = compute(data)
        with self._lock:
            self._hit = (data, arr)
        return arr


@dataclass(frozen=True)
class VolumeSource:
    """Sampling view of a 3D image layer.

    Attributes
    ----------
    data : array-like, shape (Z, Y, X) or (Z, Y, X, C)
        Level-0 data (numpy, dask or zarr) as the layer holds it; :attr:`array` is what
        is sampled (the in-memory copy of a small lazy volume).
    transform : dict
        ``scale``, ``translate``, ``affine`` keyword arguments for ``sample``.
    voxel_size : float
        Smallest voxel spacing in world units.
    name : str
        The layer name (for messages).
    frame : int or None
        For a time-series layer (4D, first axis labelled ``t``), the frame sampled: the one
        the viewer's time slider shows (:func:`layer_frame`); None for a 3D volume.
    """

    data: object = field(repr=False)
    layer: object = field(repr=False, compare=False)
    transform: dict = field(repr=False)
    voxel_size: float
    name: str
    cache: ArrayCache = field(default_factory=ArrayCache, repr=False, compare=False)
    frame: int | None = None

    @classmethod
    def from_layer(cls, layer, *, cache: ArrayCache | None = None) -> VolumeSource:
        """Validate ``layer`` (a 3D Image layer, or a time series of them) and build its
        sampling view (of the frame the time slider shows).

        ``cache`` holds the in-memory copy of a small lazy volume; pass the viewer's
        (:meth:`ViewerState.volume_source <.state.ViewerState.volume_source>` does) to
        share it between every user of the layer; default: this source's own.

        Raises
        ------
        ValueError
            Not an Image layer, or not 3 spatial dimensions (a 2D image, a 4D array whose
            first axis is not labelled ``t``, a multichannel array with the channel axis as a
            4th dimension), or an RGB layer without exactly 3 colour channels.
        """
        if type(layer).__name__ != "Image":
            raise ValueError(
                f"layer {layer.name!r} is a {type(layer).__name__} layer; surfaces sample an "
                "Image layer holding a 3D volume"
            )
        data = layer.data[0] if layer.multiscale else layer.data
        spatial = data.ndim - (1 if layer.rgb else 0)
        cache = ArrayCache() if cache is None else cache
        frame = layer_frame(layer)
        if frame is not None:  # a time series: the frame the time slider shows
            data, spatial = cache.frame_of(data, frame), spatial - 1
        if layer.rgb and spatial == 3:
            check_rgb(data.shape, f"layer {layer.name!r}")
        if spatial == 4 and min(data.shape) <= 4:
            raise ValueError(
                f"layer {layer.name!r} has 4 dimensions (shape {tuple(data.shape)}); if one "
                "axis is channels, open the image with channel_axis=<that axis> (one layer "
                "per channel) and flatten with channels=[...] to see them all, or pass "
                "rgb=True for a (z, y, x, 3) colour volume; a time series needs its first "
                "axis labelled t (axis_labels=('t', 'z', 'y', 'x'))"
            )
        if spatial != 3:
            raise ValueError(
                f"layer {layer.name!r} has {spatial} spatial dimension(s) (shape "
                f"{tuple(data.shape)}); a surface needs a 3D volume (z, y, x)"
            )
        transform, linear = _world_transform(layer)
        voxel = float(np.min(np.linalg.norm(linear, axis=0)))
        return cls(
            data=data,
            layer=layer,
            transform=transform,
            voxel_size=voxel,
            name=layer.name,
            cache=cache,
            frame=frame,
        )

    @property
    def channels(self) -> int | None:
        """Number of channels sampled (3 for RGB), None for a scalar volume."""
        return int(self.data.shape[-1]) if len(self.data.shape) == 4 else None

    @property
    def chunked(self) -> bool:
        """True when sampling reads chunks (zarr, or dask too big to hold in memory)."""
        return not _held_in_memory(self.data)

    def warm_stages(
        self, job: str, *, method: str = "parallel", channels: int | None = None
    ) -> list[str]:
        """The first-use warm-up stages a ``job`` (``"build"``, ``"flatten"``,
        ``"vessel"``) on this volume needs: its dtype, channels (``channels`` when it is
        sampled stacked with others), chunked or not, the flattening ``method``; a flat
        view also needs napari's Shapes kernels."""
        key = volume_key(self.data.dtype, channels or self.channels)
        stages = stages_for(job, key, chunked=self.chunked, method=method)
        return [*stages, NAPARI_SHAPES] if job == "flatten" else stages

    @property
    def array(self):
        """The array sampled: ``data``, or its cached in-memory copy when small and lazy.

        The first access of a small lazy volume computes it (call it off the UI thread).
        """
        if isinstance(self.data, np.ndarray) or not _held_in_memory(self.data):
            return self.data
        return self.cache.get(self.data, lambda d: np.asarray(d.compute()))

    def sample(self, points, *, order: int = 1, fill_value=0.0):
        """Values and inside-mask at world points, via the core ``sample``."""
        return sample(self.array, points, order=order, fill_value=fill_value, **self.transform)


def layer_frame(layer) -> int | None:
    """The frame a time-series Image layer shows (its first axis labelled ``t`` or
    ``time``, 3 spatial axes after it), None for any other layer."""
    data = layer.data[0] if getattr(layer, "multiscale", False) else layer.data
    labels = tuple(getattr(layer, "axis_labels", ()) or ())
    spatial = data.ndim - (1 if getattr(layer, "rgb", False) else 0)
    if spatial != 4 or not labels or str(labels[0]).lower() not in ("t", "time"):
        return None
    try:
        point = float(layer._data_slice.point[0])
    except (AttributeError, IndexError, TypeError, ValueError):
        point = 0.0
    if not np.isfinite(point):
        point = 0.0
    return int(np.clip(round(point), 0, data.shape[0] - 1))


def follow_frames(viewer, layer, callback):
    """Call ``callback()`` whenever the time slider shows another frame of ``layer``.

    Nothing is connected for a layer that is not a time series (:func:`layer_frame` None).
    Returns the function that disconnects it (call it when the view closes).
    """
    if layer_frame(layer) is None:
        return lambda: None
    state = {"frame": layer_frame(layer)}

    def on_step(event=None):
        frame = layer_frame(layer)
        if frame is not None and frame != state["frame"]:
            state["frame"] = frame
            callback()

    dims = viewer.dims.events.current_step
    dims.connect(on_step)
    return lambda: dims.disconnect(on_step)


def _world_transform(layer) -> tuple[dict, np.ndarray]:
    """``sample`` keyword arguments equal to the layer's data → world map, and its linear part."""
    d2p = layer._transforms["data2physical"]
    affine = np.asarray(layer.affine.affine_matrix, dtype=float)[-4:, -4:]
    scale = np.asarray(layer.scale, dtype=float)[-3:]
    plain = np.allclose(np.asarray(d2p.linear_matrix)[-3:, -3:], np.diag(scale))
    if plain:
        kwargs = {
            "scale": scale,
            "translate": np.asarray(layer.translate, dtype=float)[-3:],
            "affine": None if np.allclose(affine, np.eye(4)) else affine,
        }
        linear = affine[:3, :3] @ np.diag(scale)
    else:
        full = affine @ np.asarray(d2p.affine_matrix, dtype=float)[-4:, -4:]
        kwargs = {"scale": None, "translate": None, "affine": full}
        linear = full[:3, :3]
    return kwargs, linear


def _held_in_memory(data) -> bool:
    """True when ``data`` is sampled in memory: numpy, or a dask array small enough to
    compute once (other arrays, e.g. zarr, are read by chunks)."""
    if isinstance(data, np.ndarray):
        return True
    return hasattr(data, "compute") and data.nbytes <= IN_MEMORY_VOLUME_BYTES
