"""Docked widgets of the vessel tools that start from the image alone (no labels layer).

"Centerline between points" (an image and a Points layer with the vessel's two ends),
"Segment lumen" (a curve and the image → a Labels layer) and "Stenosis" (a curve and its
lumen, or the image → the narrowest section marked in 3D and on the curve's CPRs). The
minimal path and the segmentation run in a napari thread worker (the window stays
responsive); their layers are added when they return. Bad input becomes an error
notification; nothing on screen changes then.
"""

from typing import Optional

import napari
from magicgui import magic_factory

from .. import vessel_image as vi
from .widgets import _curve_choices, _error

__all__ = [
    "make_centerline_between_widget",
    "make_segment_lumen_widget",
    "make_stenosis_widget",
]


def _in_worker(job, done, what: str):
    """Run ``job()`` in a thread worker; ``done(result)`` on the UI thread, errors notified.

    Returns the worker (the widget call returns it: scripts and tests wait on it)."""
    from napari.qt.threading import create_worker
    from napari.utils import progress

    bar = progress(total=0, desc=what)
    worker = create_worker(job, _start_thread=False)

    def returned(result):
        try:
            done(result)
        except (TypeError, ValueError) as exc:
            _error(exc)

    worker.returned.connect(returned)
    worker.errored.connect(lambda exc: _error(exc))
    worker.finished.connect(bar.close)
    worker.start()
    return worker


@magic_factory(
    call_button="Find centerline",
    image={"tooltip": "the scan (grey, 3D) the vessel is seen in"},
    points={
        "tooltip": "a Points layer: a click at each end of the vessel; points in between "
        "are waypoints the path passes near"
    },
    radius={
        "min": 0.0,
        "max": 100.0,
        "step": 0.5,
        "tooltip": "expected lumen radius, mm (0: estimated from the image)",
    },
    spacing={
        "min": 0.0,
        "max": 1000.0,
        "step": 0.5,
        "tooltip": "control-point spacing of the new curve, mm (0: about 4 voxels)",
    },
)
def make_centerline_between_widget(
    viewer: napari.Viewer,
    image: napari.layers.Image = None,
    points: Optional[napari.layers.Points] = None,  # noqa: UP045 - magicgui resolves it
    radius: float = 0.0,
    spacing: float = 0.0,
):
    """A new marker curve along the vessel between two clicked points (no segmentation)."""
    try:
        if image is None:
            raise ValueError("pick the image (scan) the vessel is in")
        if points is None:
            raise ValueError(
                "pick a Points layer with a point at each end of the vessel (add one with "
                "the layer list's Points button and click twice)"
            )
        job = vi.centerline_job(
            viewer, image, points, radius=radius or None, spacing=spacing or None
        )
    except (TypeError, ValueError) as exc:
        _error(exc)
        return
    name = f"{image.name} centerline"
    return _in_worker(
        job, lambda curve: vi.add_centerline(viewer, curve, name=name), "finding the centerline"
    )


@magic_factory(
    call_button="Segment lumen",
    curve={
        "widget_type": "ComboBox",
        "choices": _curve_choices,
        "tooltip": "a marker curve running inside the vessel (e.g. a centerline)",
    },
    image={"tooltip": "the scan the lumen is segmented from"},
    max_radius={
        "min": 0.0,
        "max": 200.0,
        "step": 0.5,
        "tooltip": "largest distance from the curve kept, mm (0: 3 × the radius estimated)",
    },
    threshold={
        "min": -1e6,
        "max": 1e6,
        "step": 1.0,
        "tooltip": "intensity between lumen and wall (0: from the data: half way between the "
        "curve's median and a shell 2–3 radii out)",
    },
)
def make_segment_lumen_widget(
    viewer: napari.Viewer,
    curve=None,
    image: napari.layers.Image = None,
    max_radius: float = 0.0,
    threshold: float = 0.0,
):
    """A Labels layer of the lumen connected to the curve."""
    try:
        if curve is None or image is None:
            raise ValueError("pick a curve running in the vessel and the image")
        job = vi.segment_job(
            viewer, curve, image, max_radius=max_radius or None, threshold=threshold or None
        )
    except (TypeError, ValueError) as exc:
        _error(exc)
        return
    return _in_worker(
        job, lambda labels: vi.add_lumen(viewer, labels, curve, image), "segmenting the lumen"
    )


@magic_factory(
    call_button="Find stenosis",
    curve={
        "widget_type": "ComboBox",
        "choices": _curve_choices,
        "tooltip": "the vessel's marker curve (its centerline)",
    },
    lumen={"tooltip": "its lumen (label 1); none: segmented from the image on the fly"},
    image={"tooltip": "the scan, used when no lumen layer is given"},
    window={
        "min": 0.5,
        "max": 200.0,
        "step": 0.5,
        "tooltip": "length of healthy vessel each side of the narrowing for the reference "
        "diameter, mm",
    },
)
def make_stenosis_widget(
    viewer: napari.Viewer,
    curve=None,
    lumen: Optional[napari.layers.Labels] = None,  # noqa: UP045 - magicgui resolves it
    image: Optional[napari.layers.Image] = None,  # noqa: UP045
    window: float = 10.0,
):
    """The narrowest section along the curve, its diameter reduction, marked in 3D (the
    call returns the report; the panel shows :func:`.vessel_image.describe` of it)."""
    try:
        if curve is None:
            raise ValueError("pick the vessel's curve")
        result = vi.stenosis_report(viewer, curve, lumen, window=window, image_layer=image)
    except (TypeError, ValueError) as exc:
        _error(exc)
        return
    from ..feedback import notify

    notify("info", vi.describe(result))
    return result
