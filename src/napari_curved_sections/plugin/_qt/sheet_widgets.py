"""The Surfaces tab's forms of the surfaces from labels, images and meshes (methods §10.1–10.2).

Each reads its values and calls one console function of :mod:`..sheets` (re-exported
here); a ``ValueError`` is one error notification and nothing is added.
"""

import napari
import numpy as np
from magicgui import magic_factory

from ..sheets import (
    SHEET_KEY,
    Axis,
    Method,
    SheetLink,
    Side,
    add_surface_from_image,
    add_surface_from_labels,
    add_surface_from_mesh,
    label_value,
    mesh_from_layer,
    rebuild_sheet,
)

__all__ = [
    "SHEET_KEY",
    "Axis",
    "Method",
    "SheetLink",
    "Side",
    "add_surface_from_image",
    "add_surface_from_labels",
    "add_surface_from_mesh",
    "label_value",
    "make_image_surface_widget",
    "make_labels_surface_widget",
    "make_mesh_surface_widget",
    "mesh_from_layer",
    "rebuild_sheet",
]


# ---- widgets ----------------------------------------------------------------------------
def _error(exc: Exception) -> None:
    from ..feedback import notify

    notify("error", str(exc))


def _label_choices(widget) -> list:
    """Label names (from the layer's features) or values present, for the picked layer."""
    owner = getattr(widget, "_owner", None)
    layer = None if owner is None else owner["layer"].value
    if layer is None:
        return []
    feats = getattr(layer, "features", None)
    if feats is not None and len(feats) and "name" in feats:
        return [str(n) for n in feats["name"]]
    data = layer.data[0] if layer.multiscale else layer.data
    if isinstance(data, np.ndarray) and data.size <= 50_000_000:
        return [str(v) for v in np.unique(data) if v != 0][:256]
    return [str(v) for v in range(1, 33)]


def _labels_init(widget) -> None:
    widget["label"]._owner = widget
    widget["layer"].changed.connect(lambda *_: widget["label"].reset_choices())
    widget["label"].reset_choices()


def _smoothing(value: float):
    return None if value <= 0 else float(value)


@magic_factory(
    call_button="Surface from labels",
    widget_init=_labels_init,
    label={"widget_type": "ComboBox", "choices": _label_choices},
    smoothing={"min": 0.0, "max": 1000.0, "step": 0.5},
)
def make_labels_surface_widget(
    viewer: napari.Viewer,
    layer: napari.layers.Labels = None,
    label=None,
    volume: napari.layers.Image = None,
    axis: Axis = Axis.z,
    side: Side = Side.low,
    smoothing: float = 0.0,
):
    """A textured surface from a label's boundary seen along an axis.

    Parameters
    ----------
    viewer : napari.Viewer
    layer : napari.layers.Labels
    label : str
        The label (name or value).
    volume : napari.layers.Image
        The volume to texture from.
    axis : Axis
    side : Side
    smoothing : float
        World units; 0 = one voxel along the axis.
    """
    try:
        if layer is None or volume is None or label is None:
            raise ValueError("pick a Labels layer, a label and a volume (Image) layer")
        # built in a worker; the layer is added when it is done (errors: a notification)
        return add_surface_from_labels(
            viewer,
            layer,
            label,
            volume,
            axis=axis.value,
            side=side.value,
            smoothing=_smoothing(smoothing),
            asynchronous=True,
        )
    except ValueError as exc:
        _error(exc)
        return None


@magic_factory(
    call_button="Surface from image",
    smoothing={"min": 0.0, "max": 1000.0, "step": 0.5},
)
def make_image_surface_widget(
    viewer: napari.Viewer,
    layer: napari.layers.Image = None,
    axis: Axis = Axis.z,
    method: Method = Method.max,
    smoothing: float = 0.0,
):
    """A textured surface through the brightest sheet of an image.

    Parameters
    ----------
    viewer : napari.Viewer
    layer : napari.layers.Image
    axis : Axis
    method : Method
        ``max``: the brightest voxel per column; ``mincost``: a minimum-cost surface with a
        bounded slope (small volumes).
    smoothing : float
        World units; 0 = one voxel along the axis.
    """
    try:
        if layer is None:
            raise ValueError("pick an Image layer")
        return add_surface_from_image(
            viewer, layer, axis=axis.value, method=method.value, smoothing=_smoothing(smoothing),
            asynchronous=True,
        )  # fmt: skip
    except ValueError as exc:
        _error(exc)
        return None


@magic_factory(call_button="Surface from mesh layer")
def make_mesh_surface_widget(
    viewer: napari.Viewer,
    layer: napari.layers.Surface = None,
    volume: napari.layers.Image = None,
) -> None:
    """A textured surface from a Surface layer's triangles (a disk-like patch).

    Parameters
    ----------
    viewer : napari.Viewer
    layer : napari.layers.Surface
        The mesh (e.g. from marching cubes of a label cut open, or a PLY/OBJ reader).
    volume : napari.layers.Image
        The volume to texture from.
    """
    try:
        if layer is None or volume is None:
            raise ValueError("pick a Surface (mesh) layer and a volume (Image) layer")
        add_surface_from_mesh(viewer, layer, volume)
    except ValueError as exc:
        _error(exc)
