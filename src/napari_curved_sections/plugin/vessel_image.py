"""Vessels without a segmentation, in napari: a centerline between two clicked points, the
lumen segmented from the image, and the stenosis report (core: :mod:`..vessel.between`,
:mod:`..vessel.segment`, :mod:`..vessel.stenosis`).

Examples
--------
In napari's console, with the CT ``"phantom CT"`` and a Points layer ``"ends"`` holding a
click at each end of a vessel (further points in between are waypoints)::

    from napari_curved_sections.plugin import vessel_image as vi

    curve = vi.centerline_between_layer(viewer, "phantom CT", "ends")
    lumen = vi.segment_lumen_layer(viewer, curve, "phantom CT")    # a Labels layer
    report = vi.stenosis_report(viewer, curve, lumen)              # marks the narrowest
    report["percent"], report["s"]
"""

from __future__ import annotations

import numpy as np

from ..vessel import centerline_between, lumen_profile, segment_lumen, stenosis
from ._util import find_layer as _layer
from ._util import short_unit
from ._util import unwrap as _unwrap
from .cpr_link import cpr_views
from .curves import curve_from_layer, world_points
from .state import state_of
from .viewer_api import add_marker_curve

__all__ = [
    "add_centerline",
    "add_lumen",
    "centerline_between_layer",
    "centerline_job",
    "segment_job",
    "segment_lumen_layer",
    "stenosis_report",
]

#: name suffix of the layer marking the narrowest section in 3D
NARROWEST = "narrowest"


def _scalar_source(viewer, image_layer):
    src = state_of(viewer).volume_source(image_layer)
    if src.channels is not None:
        raise ValueError(
            f"layer {src.name!r} has {src.channels} channels; the vessel tools need a grey "
            "(scalar) volume such as a CT or MR scan"
        )
    return src


def _ends(points) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    pts = world_points(points) if hasattr(points, "data") else np.asarray(points, float)
    if pts.ndim != 2 or pts.shape[-1] != 3 or len(pts) < 2:
        name = getattr(points, "name", "points")
        raise ValueError(
            f"{name!r} has {len(pts)} point(s); place at least 2 (the vessel's two ends; "
            "points in between are waypoints)"
        )
    return pts[0], pts[-1], (pts[1:-1] if len(pts) > 2 else None)


def centerline_between_layer(viewer, image_layer, points, *, radius=None, spacing=None, name=None):
    """A new (editable) marker curve along the vessel joining two points of the image.

    Parameters
    ----------
    viewer : napari.Viewer
    image_layer : napari.layers.Image or str
        The scan (scalar, 3D).
    points : napari.layers.Points, str, or array_like (n, 3)
        World points: the first and last are the vessel's ends, any others waypoints.
    radius, spacing : float, optional
        As :func:`~napari_curved_sections.vessel.centerline_between` (world units).
    name : str, optional
        Default ``"<image> centerline"``.

    Returns
    -------
    napari.layers.Points
        The marker-curve layer (select mode: drag its points to edit).
    """
    viewer = _unwrap(viewer)
    job = centerline_job(viewer, image_layer, points, radius=radius, spacing=spacing)
    return add_centerline(
        viewer, job(), name=name or f"{_layer(viewer, image_layer).name} centerline"
    )


def centerline_job(viewer, image_layer, points, *, radius=None, spacing=None):
    """The inputs read now (on the UI thread); returns the computation, safe in a worker."""
    if isinstance(points, str):
        points = _layer(viewer, points)
    start, end, waypoints = _ends(points)
    src = _scalar_source(viewer, _layer(viewer, image_layer))
    data, transform = src.data, src.transform

    def run():
        return centerline_between(
            data, start, end, waypoints=waypoints, radius=radius, spacing=spacing, **transform
        )

    return run


def add_centerline(viewer, curve, *, name):
    """The marker-curve layer of a computed centerline (select mode: drag to edit)."""
    out = add_marker_curve(viewer, curve.points, name=name)
    out.mode = "select"
    return out


def segment_lumen_layer(
    viewer, curve_layer, image_layer, *, max_radius=None, threshold=None, name=None
):
    """A Labels layer (label 1) of the lumen around a marker curve, from the image.

    Parameters
    ----------
    viewer : napari.Viewer
    curve_layer : napari.layers.Points or str
        A marker-curve layer running inside the vessel.
    image_layer : napari.layers.Image or str
    max_radius, threshold : float, optional
        As :func:`~napari_curved_sections.vessel.segment_lumen`.
    name : str, optional
        Default ``"<curve> lumen"``.

    Returns
    -------
    napari.layers.Labels
        On the image's grid (its scale, translate, affine and units).
    """
    viewer = _unwrap(viewer)
    job = segment_job(viewer, curve_layer, image_layer, max_radius=max_radius, threshold=threshold)
    return add_lumen(viewer, job(), curve_layer, image_layer, name=name)


def segment_job(viewer, curve_layer, image_layer, *, max_radius=None, threshold=None):
    """The inputs read now (on the UI thread); returns the computation, safe in a worker."""
    curve = curve_from_layer(_layer(viewer, curve_layer))
    src = _scalar_source(viewer, _layer(viewer, image_layer))
    data, transform = src.data, src.transform

    def run():
        mask = segment_lumen(curve, data, max_radius=max_radius, threshold=threshold, **transform)
        return mask.astype(np.uint8)  # numpy stays numpy; a dask mask stays lazy

    return run


def add_lumen(viewer, labels, curve_layer, image_layer, *, name=None):
    """The Labels layer (label 1) of a segmented lumen on the image's grid."""
    curve_layer = _layer(viewer, curve_layer)
    image = _layer(viewer, image_layer)
    return viewer.add_labels(
        labels,
        name=name or f"{curve_layer.name} lumen",
        scale=image.scale,
        translate=image.translate,
        affine=image.affine,
        units=image.units,
        opacity=0.5,
    )


def stenosis_report(viewer, curve_layer, lumen, *, window=10.0, step=None, image_layer=None):
    """The lumen profile along a curve and its narrowest section, marked in 3D.

    Parameters
    ----------
    viewer : napari.Viewer
    curve_layer : napari.layers.Points or str
        The vessel's marker curve.
    lumen : napari.layers.Labels or str, optional
        Its lumen (label 1, e.g. from :func:`segment_lumen_layer`); None segments the
        lumen of ``image_layer`` on the fly.
    window : float
        As :func:`~napari_curved_sections.vessel.stenosis`, world units.
    step : float, optional
        Section spacing along the curve; default one voxel.
    image_layer : napari.layers.Image or str, optional
        The scan, when ``lumen`` is None.

    Returns
    -------
    dict
        :func:`~napari_curved_sections.vessel.stenosis`'s result, plus ``point`` (world
        position of the narrowest section), ``profile`` and ``units``. A Points layer
        ``"<curve> narrowest"`` marks the point in 3D (replaced on the next report), and
        every straightened CPR of the curve shows it as its picked point.
    """
    from ..geometry.frames import frames_of

    viewer = _unwrap(viewer)
    curve_layer = _layer(viewer, curve_layer)
    curve = curve_from_layer(curve_layer)
    if lumen is None:
        if image_layer is None:
            raise ValueError("pick a lumen Labels layer, or an image to segment it from")
        image = _layer(viewer, image_layer)
        src = _scalar_source(viewer, image)
        data = segment_lumen(curve, src.data, **src.transform)
        transform, unit_layer = src.transform, image
    else:
        lumen = _layer(viewer, lumen)
        if type(lumen).__name__ != "Labels":
            raise ValueError(f"layer {lumen.name!r} is not a Labels layer; pick the lumen's")
        from .volume import _world_transform

        data = lumen.data[0] if lumen.multiscale else lumen.data
        transform, _ = _world_transform(lumen)
        unit_layer = lumen
    voxel = float(np.min(np.abs(np.asarray(unit_layer.scale, float)[-3:])))
    step = voxel if step is None else float(step)
    profile = lumen_profile(curve, data, 1, step=step, **transform)
    result = stenosis(profile, window=window)
    point = frames_of(curve).at(result["s"])[0]
    mark_name = f"{curve_layer.name} {NARROWEST}"
    if mark_name in viewer.layers:
        viewer.layers[mark_name].data = point[None]
    else:
        viewer.add_points(
            point[None],
            name=mark_name,
            size=max(2.0, 2.5 * result["d_min"]),
            face_color="transparent",
            border_color="yellow",
            border_width=0.1,
            units=unit_layer.units[-3:],
        )
    for cpr in cpr_views(viewer):  # and on every CPR of this curve: flat (s, l) = (s, 0)
        if cpr.curve_layer is curve_layer:
            cpr.mark_flat(np.array([result["s"], 0.0]))
    unit = short_unit(unit_layer)
    return {**result, "point": point, "profile": profile, "units": unit}


def describe(report: dict) -> str:
    """One line for a notification or a label: where, how narrow, against what."""
    u = report["units"]
    return (
        f"narrowest at s = {report['s']:.1f} {u}: d_min {report['d_min']:.2f} {u} against "
        f"{report['reference_d']:.2f} {u} beside it — {report['percent']:.0f} % diameter "
        "reduction"
    )
