"""npe2 ``sample_data`` contributions: the phantom as plain LayerDataTuples.

Nothing from napari is imported here; each function returns a list of
``(data, kwargs, layer_type)`` tuples that napari turns into layers.
"""

from __future__ import annotations

import numpy as np

from .colour import colour_levels
from .phantom import Phantom, make_phantom

#: metadata key and role shared with the marker-curve code
METADATA_KEY = "napari_curved_sections"
MARKER_ROLE = "marker_curve"
DISPLAY_ROLE = "curve_display"

_CURVE_COLOURS = {
    "aorta": "#ff4040",
    "coons_1": "#ffd000",
    "coons_2": "#70e000",
    "coons_3": "#00c8ff",
    "coons_4": "#b070ff",
    "jaw": "#ff8c00",
}


def phantom_layer_data(phantom: Phantom, *, multiscale: bool, curves: bool = True) -> list[tuple]:
    """LayerDataTuples of a phantom: CT image, hidden labels, per curve its Points layer
    and the Shapes layer drawing its spline.

    Parameters
    ----------
    phantom : Phantom
        The phantom to show.
    multiscale : bool
        Pass the pyramid (all levels) rather than level 0 only.
    curves : bool
        With the curves' tuples (:func:`curve_layer_data`); without, the image and labels.

    Returns
    -------
    list of tuple
        ``(data, kwargs, layer_type)`` tuples, image first.
    """
    scale = tuple(float(s) for s in phantom.scale)
    translate = tuple(float(t) for t in phantom.translate)
    image = phantom.levels if multiscale else phantom.levels[0]
    labels = phantom.labels if multiscale else phantom.labels[0]
    ids = np.array(sorted(phantom.label_names), dtype=int)
    out = [
        (
            image,
            {
                "name": "phantom CT",
                "scale": scale,
                "translate": translate,
                "colormap": "gray",
                "contrast_limits": (-400.0, 1200.0),
                "multiscale": multiscale,
                "units": "mm",
                "axis_labels": ("z", "y", "x"),
                "metadata": {METADATA_KEY: {"role": "volume", "source": "phantom"}},
            },
            "image",
        ),
        (
            labels,
            {
                "name": "phantom labels",
                "scale": scale,
                "translate": translate,
                "multiscale": multiscale,
                "visible": False,
                "opacity": 0.4,
                "units": "mm",
                "axis_labels": ("z", "y", "x"),
                "features": {
                    "index": ids,
                    "structure": np.array([phantom.label_names[i] for i in ids]),
                },
            },
            "labels",
        ),
    ]
    return out + curve_layer_data(phantom.curves) if curves else out


def curve_layer_data(curves: dict) -> list[tuple]:
    """LayerDataTuples of example curves: per curve the Shapes layer drawing its spline,
    then its Points layer (so the plugin adopts the display instead of drawing one).

    Parameters
    ----------
    curves : dict of str to ndarray, shape (n, 3)
        World ``(z, y, x)`` control points by curve name (:attr:`Phantom.curves`).

    Returns
    -------
    list of tuple
    """
    from ..geometry import MarkerCurve  # scipy: imported only when the curves are made

    out = []
    for name, pts in curves.items():
        # the spline display, so the curves show at once (the plugin adopts it later)
        spline = MarkerCurve(np.asarray(pts, dtype=float)).polyline(0.2).points
        out.append(
            (
                [spline],
                {
                    "name": f"{name} curve · spline",
                    "shape_type": "path",
                    "ndim": 3,
                    "edge_width": 2.0,
                    "edge_color": _CURVE_COLOURS.get(name, "white"),
                    "units": "mm",
                    "axis_labels": ("z", "y", "x"),
                    "metadata": {
                        METADATA_KEY: {
                            "version": 1,
                            "role": DISPLAY_ROLE,
                            "curve_layer": f"{name} curve",
                        }
                    },
                },
                "shapes",
            )
        )
        out.append(
            (
                np.asarray(pts, dtype=float),
                {
                    "name": f"{name} curve",
                    "ndim": 3,
                    "size": 3.0,
                    "face_color": _CURVE_COLOURS.get(name, "white"),
                    "border_color": "black",
                    "units": "mm",
                    "axis_labels": ("z", "y", "x"),
                    "metadata": {METADATA_KEY: {"role": MARKER_ROLE, "curve": name}},
                },
                "points",
            )
        )
    return out


def small_phantom(*, curves: bool = True) -> list[tuple]:
    """Sample data: the small phantom (160 × 256 × 256, one level), with example curves.

    Parameters
    ----------
    curves : bool
        With the example curves' layers (:func:`curve_layer_data`).

    Returns
    -------
    list of tuple
        LayerDataTuples, see :func:`phantom_layer_data`.
    """
    return phantom_layer_data(make_phantom("small"), multiscale=False, curves=curves)


def large_phantom(*, curves: bool = True) -> list[tuple]:
    """Sample data: the large phantom (11.5 GB virtual, 5-level pyramid), with example curves.

    Parameters
    ----------
    curves : bool
        With the example curves' layers (:func:`curve_layer_data`).

    Returns
    -------
    list of tuple
        LayerDataTuples, see :func:`phantom_layer_data`.
    """
    return phantom_layer_data(make_phantom("large"), multiscale=True, curves=curves)


def colour_phantom(*, curves: bool = True) -> list[tuple]:
    """Sample data: the small phantom coloured like a cryosection (uint8 RGB), with curves.

    The RGB image (``rgb=True``) replaces the CT; labels and example curves are those of
    :func:`small_phantom` (see :mod:`.colour` for the colours).

    Parameters
    ----------
    curves : bool
        With the example curves' layers (:func:`curve_layer_data`).

    Returns
    -------
    list of tuple
        LayerDataTuples, image first.
    """
    phantom = make_phantom("small")
    out = phantom_layer_data(phantom, multiscale=False, curves=curves)
    _, kwargs, _ = out[0]
    kwargs = {k: v for k, v in kwargs.items() if k != "colormap"}
    kwargs.update(
        name="phantom colour",
        rgb=True,
        contrast_limits=(0.0, 255.0),
        metadata={METADATA_KEY: {"role": "volume", "source": "colour phantom"}},
    )
    out[0] = (colour_levels(phantom)[0], kwargs, "image")
    return out
