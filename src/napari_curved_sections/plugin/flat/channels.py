"""Multichannel flat views: the other channel layers of a volume, sampled and drawn with it.

napari opens a multichannel image as one Image layer per channel (``channel_axis``), each
with its colormap, contrast limits and additive blending. A surface is built on one of
them (its 3D texture is that channel); its flat view can carry the others: the channels
are stacked into one ``(Z, Y, X, C)`` volume (same shape, dtype and world transform
required), sampled once per render at the same 3D points (so the channels stay pixel
aligned, in drags, slabs, ROIs and picks alike), and each channel is drawn as its own
flat image layer (kind ``"channel"``, key ``"channel <k>"``) with its layer's look, over
the ``"image"`` layer that shows the surface's own channel.
"""

from __future__ import annotations

import numpy as np

from ...sampling.colour import check_channels, stack_channels
from ..volume import VolumeSource


def channel_source(volume_layer, channel_layers, *, stack: bool = True) -> VolumeSource | None:
    """A :class:`VolumeSource` sampling ``volume_layer`` and ``channel_layers`` stacked.

    ``stack=False`` only validates (nothing is read) and returns None.

    Raises
    ------
    ValueError
        A channel that is RGB or not 3D, listed twice, of another shape, dtype or world
        transform than ``volume_layer``, or more than 4 channels in all.
    """
    layers = [volume_layer, *channel_layers]
    if len({id(ly) for ly in layers}) != len(layers):
        raise ValueError("a channel is listed twice (or is the surface's own volume layer)")
    sources = []
    for ly in layers:
        if getattr(ly, "rgb", False):
            raise ValueError(
                f"layer {ly.name!r} is RGB; channels are single-channel 3D layers (napari's "
                "channel_axis), an RGB volume is shown in colour on its own"
            )
        sources.append(VolumeSource.from_layer(ly))
    base = sources[0]
    for src in sources[1:]:
        if not _same_transform(base.transform, src.transform):
            raise ValueError(
                f"channel {src.name!r} is placed differently in the world than "
                f"{base.name!r} (scale/translate/affine differ); channels must share the "
                "volume's voxel grid"
            )
    check_channels([s.data for s in sources], [s.name for s in sources])
    if not stack:
        return None
    stacked = stack_channels([s.array for s in sources], [s.name for s in sources])
    return VolumeSource(
        data=stacked,
        layer=volume_layer,
        transform=base.transform,
        voxel_size=base.voxel_size,
        name=base.name,
    )


def _same_transform(a: dict, b: dict) -> bool:
    for key in ("scale", "translate", "affine"):
        x, y = a.get(key), b.get(key)
        if (x is None) != (y is None):
            return False
        if x is not None and not np.allclose(x, y):
            return False
    return True


class Channels:
    """Drawing of the extra channel layers for a controller (its ``channel_layers``)."""

    def _draw_channels(self, data, img_kw, first: bool) -> None:
        """Draw ``data`` (H, W, C - 1): channel ``k`` of the stack is ``"channel <k>"``."""
        for k, ly in enumerate(self.channel_layers, start=1):
            key = f"channel {k}"
            arr = data[..., k - 1]
            if first or key not in self.layers:
                self.layers[key] = self.flat_viewer.add_image(
                    arr,
                    name=f"{self.name} {ly.name}",
                    colormap=ly.colormap,
                    contrast_limits=ly.contrast_limits,
                    gamma=ly.gamma,
                    blending="additive",
                    units=self._units(),
                    metadata=self._md("channel"),
                    **img_kw,
                )
                continue
            out = self.layers[key]
            out.data = arr
            out.scale, out.translate = img_kw["scale"], img_kw["translate"]
            out.metadata = {**out.metadata, **self._md("channel")}
