"""Console API of the plugin: one call per thing the widgets do.

Every function takes the viewer and layers (or layer names) and returns the layer or the
:class:`~.surfaces.SurfaceLink` it made. Bad input raises ``ValueError`` with a message
fit for a notification *before* anything is added to the viewer. World coordinates are
napari's ``(z, y, x)`` in physical units.

Examples
--------
In napari's console (or a script) on the embedded phantom::

    import napari
    from napari_curved_sections.plugin import viewer_api as api

    viewer = napari.Viewer(ndisplay=3)
    viewer.open_sample("napari-curved-sections", "phantom_small")
    ct = viewer.layers["phantom CT"]

    # a ruled surface (curved planar reformation) along the aorta, 60 mm wide
    aorta = api.add_ruled_surface(viewer, "aorta curve", ct, width=60.0, theta=0.0)
    aorta.set_params(theta=30.0)             # turn the ruling; the texture follows
    aorta.result.surface                     # the core RuledSurface

    # a Coons surface through the chest-wall curves, in this order
    chest = api.add_coons_surface(
        viewer, ["coons_1 curve", "coons_2 curve", "coons_3 curve", "coons_4 curve"], ct
    )
    chest.result.surface.reversed            # curves flipped by auto-orientation

    # a new curve from clicked points, or from a path drawn on a slice
    c = api.add_marker_curve(viewer, [[200, 150, 100], [200, 160, 140]], name="mine")
"""

from __future__ import annotations

import numpy as np

from .._constants import METADATA_KEY
from . import first_use
from ._util import find_layer as _layer
from ._util import unwrap as _unwrap
from .curves import CurveManager, points_from_shape
from .feedback import notify
from .metadata import MarkerCurveMeta, role_of
from .state import state_of, states
from .surfaces import (
    SurfaceLink,
    compute_surface,
    get_link,
    surface_layer_data,
    surface_layer_kwargs,
)
from .undo import CurveHistory
from .volume import VolumeSource

__all__ = [
    "add_coons_surface",
    "add_marker_curve",
    "add_ruled_surface",
    "curve_manager",
    "get_link",
    "links",
    "marker_curve_from_shape",
    "marker_curve_layers",
    "volume_layers",
]


# ---- curves --------------------------------------------------------------------------
def curve_manager(viewer, *, crossings: bool = True) -> CurveManager:
    """The viewer's :class:`~.curves.CurveManager` (made on first use).

    It adopts every marker-curve layer (sample curves included), draws its spline in 3D
    and its crossing with the current slice, and reorders newly clicked points.
    ``crossings=False`` leaves the slice-crossings layer to a later call (the panel adds
    it on the next event-loop turn).
    """
    viewer = _unwrap(viewer)
    state = state_of(viewer)
    mgr = state.curves
    if mgr is not None and crossings and not mgr.wants_crossings:
        mgr.add_crossings()
    if mgr is None:
        mgr = CurveManager(viewer, crossings=crossings)
        mgr.history = CurveHistory(viewer, mgr)  # Ctrl+Z / Ctrl+Shift+Z
        state.curves = mgr
        viewer.layers.events.removed.connect(_on_layer_removed)
    return mgr


def add_marker_curve(
    viewer,
    points=None,
    *,
    name: str = "curve",
    color="yellow",
    size: float = 3.0,
    insert: str = "nearest",
):
    """Add a marker-curve Points layer (empty, to click points into, or with points).

    Parameters
    ----------
    viewer : napari.Viewer
    points : array_like (n, 3), optional
        World ``(z, y, x)`` control points in curve order.
    name : str
        Layer name (napari makes it unique).
    color : color
        Point and spline colour.
    size : float
        Point size in world units.
    insert : {"nearest", "append"}
        Where a clicked point goes (see :class:`~.metadata.MarkerCurveMeta`).

    Returns
    -------
    napari.layers.Points
        In add mode, selected, ready for clicks in the slice view.

    Examples
    --------
    >>> pts = [[10, 20, 30], [10, 40, 60]]
    >>> layer = add_marker_curve(viewer, pts, name="mine")  # doctest: +SKIP
    """
    viewer = _unwrap(viewer)
    pts = np.zeros((0, 3)) if points is None else np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3) (z, y, x); got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise ValueError("points contain NaN or infinity")
    meta = MarkerCurveMeta(curve=name, insert=insert)
    mgr = curve_manager(viewer)
    layer = viewer.add_points(
        pts,
        ndim=3,
        name=name,
        size=size,
        face_color=color,
        border_color="black",
        metadata={METADATA_KEY: meta.to_metadata()},
        units=mgr._units(),
    )
    layer.current_face_color = color
    mgr.adopt(layer)
    viewer.layers.selection.active = layer
    layer.mode = "add"
    return layer


def marker_curve_from_shape(viewer, shapes_layer, index: int = -1, *, name=None, color="cyan"):
    """Make a marker curve from a path/polyline drawn on a slice (thesis Fig. 1-4).

    The shape's vertices become the control points, in the slice's plane; a ruled surface
    on it is the planar-directrix case (ruling = slice normal at θ = 0).

    Parameters
    ----------
    viewer : napari.Viewer
    shapes_layer : napari.layers.Shapes or str
    index : int
        Which shape (default: the last one).
    name : str, optional
        Curve name (default: ``"<shapes layer> path"``).
    color : color

    Returns
    -------
    napari.layers.Points
    """
    viewer = _unwrap(viewer)
    shapes_layer = _layer(viewer, shapes_layer)
    pts = points_from_shape(shapes_layer, index, slice_point=viewer.dims.point)
    if len(pts) < 2:
        raise ValueError("the shape has fewer than 2 vertices; draw a longer path")
    layer = add_marker_curve(
        viewer, pts, name=name or f"{shapes_layer.name} path", color=color, insert="nearest"
    )
    MarkerCurveMeta(curve=layer.name, source="shapes").write(layer)
    layer.mode = "select"
    return layer


def marker_curve_layers(viewer) -> list:
    """Points layers with marker-curve metadata, in layer-list order."""
    viewer = _unwrap(viewer)
    return [
        ly
        for ly in viewer.layers
        if type(ly).__name__ == "Points" and role_of(ly) == "marker_curve"
    ]


def volume_layers(viewer) -> list:
    """Image layers holding a 3D volume, in layer-list order."""
    viewer = _unwrap(viewer)
    out = []
    for ly in viewer.layers:
        try:
            VolumeSource.from_layer(ly)
        except (ValueError, AttributeError, IndexError):
            continue
        out.append(ly)
    return out


# ---- surfaces ------------------------------------------------------------------------
def add_ruled_surface(
    viewer,
    curve_layer,
    volume_layer,
    *,
    width: float = 40.0,
    theta: float = 0.0,
    resolution: float = 1.0,
    order: int = 1,
    name: str | None = None,
    asynchronous: bool = False,
) -> SurfaceLink:
    """Add a ruled surface (curved planar reformation) along a marker curve, textured.

    ``σ(t, v) = α(t) + v·p_θ``: ``α`` the curve's spline, ``p_θ`` the PCA ruling turned by
    ``theta`` (methods §2), ``v ∈ [-width/2, width/2]``. The Surface layer is textured from
    ``volume_layer`` (its colormap and contrast) at ``resolution`` vertices per voxel and
    follows every edit of the curve and of the parameters (``link.set_params``).

    Parameters
    ----------
    viewer : napari.Viewer
    curve_layer : napari.layers.Points or str
        The directrix (≥ 2 points). A plain Points layer is adopted as a marker curve.
    volume_layer : napari.layers.Image or str
        A 3D image; its scale/translate/affine map the surface to voxels.
    width : float
        World units, > 0.
    theta : float
        Degrees, usually in [0, 180).
    resolution : float
        Vertices per smallest voxel spacing (1 = the volume's resolution), > 0.
    order : {0, 1}
        Nearest or trilinear texture.
    name : str, optional
        Layer name (default ``"<curve> ruled"``).
    asynchronous : bool
        Sample the texture in a worker thread (the layer appears at once, the texture a
        moment later); the geometry is still checked before anything is added.

    Returns
    -------
    SurfaceLink
        ``.layer`` is the Surface layer, ``.result.surface`` the core ``RuledSurface``.

    Raises
    ------
    ValueError
        Too few or coincident points, non-positive width/resolution, a volume that is not
        3D — nothing is added then.

    Examples
    --------
    >>> link = add_ruled_surface(viewer, "aorta curve", "phantom CT", width=60)  # doctest: +SKIP
    >>> link.set_params(theta=45.0)  # doctest: +SKIP
    """
    viewer = _unwrap(viewer)
    curve_layer = _curve_layer(viewer, curve_layer)
    params = {"width": width, "theta": theta, "resolution": resolution, "order": order}
    return _add_surface(
        viewer,
        "ruled",
        [curve_layer],
        volume_layer,
        params,
        name or f"{curve_layer.name} ruled",
        asynchronous,
    )


def add_coons_surface(
    viewer,
    curve_layers,
    volume_layer,
    *,
    resolution: float = 1.0,
    order: int = 1,
    name: str | None = None,
    asynchronous: bool = False,
) -> SurfaceLink:
    """Add a Coons surface through an ordered list of marker curves, textured.

    Curves are oriented automatically (a curve starting nearer the previous curve's end is
    reversed; ``link.result.surface.reversed`` says which, and a notification tells the
    user). Patches are Hermite-blended Coons patches joined C¹ (methods §3).

    Parameters
    ----------
    viewer : napari.Viewer
    curve_layers : sequence of napari.layers.Points or str
        At least 2 curves, in order across the surface.
    volume_layer : napari.layers.Image or str
    resolution, order, name, asynchronous
        As :func:`add_ruled_surface`.

    Returns
    -------
    SurfaceLink

    Examples
    --------
    >>> link = add_coons_surface(
    ...     viewer, ["coons_1 curve", "coons_2 curve", "coons_3 curve"], "phantom CT"
    ... )  # doctest: +SKIP
    """
    viewer = _unwrap(viewer)
    layers = [_curve_layer(viewer, c) for c in curve_layers]
    if len(layers) < 2:
        raise ValueError(f"a Coons surface needs at least 2 curves, got {len(layers)}")
    if len({id(ly) for ly in layers}) != len(layers):
        raise ValueError("the same curve is listed twice; each boundary curve once")
    params = {"resolution": resolution, "order": order}
    return _add_surface(
        viewer, "coons", layers, volume_layer, params, name or "Coons surface", asynchronous
    )


def links(viewer) -> list:
    """All live surface links of ``viewer``."""
    return list(state_of(viewer).links.values())


# ---- internals -----------------------------------------------------------------------
def _curve_layer(viewer, layer):
    layer = _layer(viewer, layer)
    if type(layer).__name__ != "Points":
        raise ValueError(
            f"layer {layer.name!r} is a {type(layer).__name__} layer; a marker curve is a "
            "Points layer"
        )
    role = role_of(layer)
    if role is None:  # a plain Points layer: adopt it as a curve
        MarkerCurveMeta(curve=layer.name).write(layer)
    elif role != "marker_curve":
        raise ValueError(f"layer {layer.name!r} is a {role} layer, not a marker curve")
    curve_manager(viewer).adopt(layer)
    return layer


def _add_surface(viewer, kind, curve_layers, volume_layer, params, name, asynchronous):
    volume_layer = _layer(viewer, volume_layer)
    VolumeSource.from_layer(volume_layer)  # validates dimensionality
    for key in ("width", "resolution"):
        if key in params and not (np.isfinite(params[key]) and params[key] > 0):
            raise ValueError(f"{key} must be a finite number > 0, got {params[key]!r}")
    if params.get("order", 1) not in (0, 1):
        raise ValueError(f"order must be 0 (nearest) or 1 (linear), got {params['order']!r}")
    mgr = curve_manager(viewer)
    link = SurfaceLink(viewer, None, kind, curve_layers, volume_layer, params)
    inputs = link.snapshot()
    stages = link.warm_stages()  # first use: the kernels come compiled by the warm-up
    ready = stages is None or first_use.request(stages)
    if not ready and not asynchronous:
        first_use.ensure(stages)  # a script's synchronous call waits for them
        ready = True
    if ready:
        result = compute_surface(inputs, link.fill_value(), texture=not asynchronous)
        data, colours = surface_layer_data(result, volume_layer)
        kwargs = surface_layer_kwargs(volume_layer, name, link.metadata(result))
    else:  # a placeholder triangle until the worker, once the kernels are cached, builds
        result, colours = None, None
        pts = np.asarray(inputs.curves[0][:3], np.float32)
        data = (np.resize(pts, (3, 3)), np.array([[0, 1, 2]]), np.zeros(3, np.float32))
        kwargs = surface_layer_kwargs(volume_layer, name, None)
    layer = viewer.add_surface(data, vertex_colors=colours, **kwargs)
    link.layer = layer
    if result is not None:
        link._apply(result)
    link.connect()
    mgr.connect(link.on_curve_changed, settle=link.settle)
    state_of(viewer).links[layer.unique_id] = link
    if result is not None and result.warnings:
        notify("info", f"{layer.name}: " + "; ".join(result.warnings))
    if asynchronous:
        # the texture's worker starts once the new layer has been drawn: run alongside
        # that first frame (software OpenGL on the same cores) it would double its stall
        link.schedule_after_frame()
    return link


def _on_layer_removed(event) -> None:
    layer = event.value
    for state in states():
        _drop_links(state, layer)


def _drop_links(state, layer) -> None:
    """Forget the links of a removed surface layer, or whose input ``layer`` was removed."""
    for key, link in list(state.links.items()):
        if link.layer is layer:
            link.disconnect()
            if state.curves is not None:
                state.curves.disconnect(link.on_curve_changed)
            del state.links[key]
        elif layer is link.volume_layer or any(layer is c for c in link.curve_layers):
            link.disconnect()
            notify(
                "warning",
                f"{link.layer.name}: its input layer {layer.name!r} was removed; the surface "
                "stays as it is but no longer updates",
            )
            del state.links[key]
