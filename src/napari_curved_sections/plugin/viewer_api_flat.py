"""Console API of the flat views: flatten a surface next to the 3D view, inspect, measure.

Examples
--------
On the demo (``napari-curved-sections``), in napari's console::

    from napari_curved_sections.plugin import viewer_api_flat as flat_api

    fv = flat_api.flatten_surface(viewer, "chest wall (Coons)", method="parallel")
    fv.result.distortion.mean                 # whole-surface mean D
    fv.render_now(focus=(0.4, 1.5))           # move the focus (exact render)
    fv.set_angle(30)                          # rotate N_p by φ = 30° in (u_1, u_2)
    fv.inspect(fv.anchor + fv.result.image.origin + 40)  # world, voxel, value, labels, D
    fv.layers["image"].metadata["napari_curved_sections"]  # the FlatViewMeta dict
    fv.measurements                           # rows of the measurement table
"""

from __future__ import annotations

import weakref
from dataclasses import asdict

from ..flatview import FlatSettings
from .flat import FlatViewController, flat_view_of, measure_layer

__all__ = [
    "close_flat_views",
    "flat_canvas",
    "flat_view_of",
    "flat_views",
    "flatten_surface",
    "measure_layer",
]

_CANVASES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_CONTROLLERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _unwrap(obj):
    return getattr(obj, "__wrapped__", obj)


def flat_canvas(viewer, *, dock: bool = True):
    """The viewer's docked flat canvas (made and docked on the right on first use)."""
    viewer = _unwrap(viewer)
    canvas = _CANVASES.get(viewer)
    if canvas is not None and not canvas._closed:
        return canvas
    from ._qt.flat_canvas import FlatCanvas

    canvas = FlatCanvas(viewer)
    _CANVASES[viewer] = canvas
    _CONTROLLERS[viewer] = []
    if dock:
        viewer.window.add_dock_widget(canvas, name="Flat view", area="right")
    _watch_close(viewer)
    return canvas


def flat_views(viewer) -> list:
    """The live :class:`~.flat.FlatViewController` objects of ``viewer``."""
    return list(_CONTROLLERS.get(_unwrap(viewer), []))


def flatten_surface(
    viewer,
    surface_layer,
    *,
    method: str = "parallel",
    focus=None,
    angle: float = 0.0,
    normal=None,
    dtheta: float = 0.5,
    pixel_size: float | None = None,
    order: int | None = None,
    thickness: float = 0.0,
    slab: str = "mean",
    offset: float = 0.0,
    preview_factor: float = 1.0,
    steps=None,
    asynchronous: bool = False,
) -> FlatViewController:
    """Flatten a textured surface into the docked flat canvas, linked to the 3D view.

    Parameters
    ----------
    viewer : napari.Viewer
    surface_layer : napari.layers.Surface or str
        A surface made by this plugin (``add_ruled_surface`` / ``add_coons_surface``).
    method : {"parallel", "radial", "ruled", "bennis"}
    focus : (u, v), optional
        Surface parameters of the focus (default: the parameter centre).
    angle : float
        Degrees: φ of the plane normal in ``(u_1, u_2)`` (parallel) or the reference
        direction (radial).
    normal : (3,), optional
        Explicit plane normal (default: the optimal plane).
    dtheta : float
        Radial step, degrees.
    pixel_size : float, optional
        World units (mm) per flat pixel (default: the volume's smallest voxel spacing).
    order : {0, 1}, optional
        Interpolation (default: the surface's).
    thickness, slab, offset
        Thick-slab integration along the normal.
    preview_factor : float
        Drag frames at this multiple of the pixel size.
    steps : (float, float), optional
        Parameter steps of the full flattening.
    asynchronous : bool
        Render the first frame in a worker (the call returns at once).

    Returns
    -------
    FlatViewController
        ``.layers``, ``.result``, ``.render_now``, ``.request``, ``.set_angle``,
        ``.drag_to``, ``.apply_roi``, ``.measure``, ``.inspect``, ``.pick_ray``.

    Raises
    ------
    ValueError
        Not a linked surface, bad settings — nothing is added then.
    """
    from .viewer_api import _layer, get_link

    viewer = _unwrap(viewer)
    layer = _layer(viewer, surface_layer)
    link = get_link(layer)
    from .volume import VolumeSource

    source = VolumeSource.from_layer(link.volume_layer)
    settings = FlatSettings(
        method=method,
        focus=None if focus is None else (float(focus[0]), float(focus[1])),
        angle=float(angle),
        normal=None if normal is None else tuple(float(x) for x in normal),
        dtheta=float(dtheta),
        pixel_size=float(pixel_size or source.voxel_size),
        order=int(link.params.get("order", 1) if order is None else order),
        thickness=float(thickness),
        slab=slab,
        offset=float(offset),
    )
    if not settings.pixel_size > 0:
        raise ValueError(f"pixel_size must be > 0, got {pixel_size!r}")
    canvas = flat_canvas(viewer)
    for old in flat_views(viewer):
        if old.surface_layer is layer:  # re-flatten in place: same layers, new settings
            if method == "ruled" or old.settings.method == "ruled":
                _close(viewer, old)
                continue
            old.view.preview_factor = preview_factor
            changes = asdict(settings)
            if asynchronous:
                old.request(False, **changes)
            else:
                old.render_now(False, **changes)
            return old
        for ly in old.layers.values():  # one flat view on screen at a time
            ly.visible = False
    ctl = FlatViewController(
        viewer,
        layer,
        canvas.flat_viewer,
        settings=settings,
        preview_factor=preview_factor,
        steps=steps,
    )
    _CONTROLLERS[viewer].append(ctl)
    if asynchronous:
        ctl.request(False)
    else:
        ctl.render_now(False)
    return ctl


def close_flat_views(viewer) -> None:
    """Close every flat view of ``viewer`` and its flat canvas."""
    viewer = _unwrap(viewer)
    for ctl in flat_views(viewer):
        _close(viewer, ctl, remove_layers=False)  # the canvas clears them in one batch
    canvas = _CANVASES.pop(viewer, None)
    if canvas is not None:
        canvas.close_canvas()


def _close(viewer, ctl, *, remove_layers: bool = True) -> None:
    ctl.wait(10.0)
    ctl.close(remove_layers=remove_layers)
    lst = _CONTROLLERS.get(viewer, [])
    if ctl in lst:
        lst.remove(ctl)


def _watch_close(viewer) -> None:
    """Close the flat canvas (and its QtViewer) when the main viewer's canvas closes."""
    from qtpy.QtCore import QEvent, QObject

    qt_viewer = viewer.window._qt_viewer
    if getattr(qt_viewer, "_flat_close_filter", None) is not None:
        return
    ref = weakref.ref(viewer)

    class _Filter(QObject):
        def eventFilter(self, obj, event):
            if event.type() == QEvent.Type.Close and ref() is not None:
                close_flat_views(ref())
            return False

    filt = _Filter(qt_viewer)
    qt_viewer.installEventFilter(filt)
    qt_viewer._flat_close_filter = filt
