"""Marker curves as napari Points layers, their 3D display and their slice crossings.

Model: **one Points layer per curve**; the points, in layer order, are the control points
(world ``(z, y, x)``) of one :class:`~napari_curved_sections.MarkerCurve`. napari's own
tools then do everything a marker curve needs — add in the slice view, select, drag,
delete, rename, recolour — and a Coons surface is an ordered list of layers a widget can
offer (a single layer with a curve-id feature would need a "current curve" switch for
every click). The layer carries :class:`~.metadata.MarkerCurveMeta`.

A point napari appends (add mode) is moved to where it lengthens the curve least: between
the neighbours ``a, b`` minimizing ``|a p| + |p b| - |a b|``, or before the first / after
the last point (cost ``|p x_0|`` / ``|p x_n|``).

Display (thesis Fig. 3-15): a Shapes layer per curve holds the spline as a thick 3D path
(role ``curve_display``; its edge colour/width are the curve's, editable in its layer
controls) and one shared Points layer (role ``slice_crossings``) marks where every curve
crosses the current 2D slice; both follow every edit and ``viewer.dims.events``.
"""

from __future__ import annotations

import contextlib
import warnings

import numpy as np

from .._constants import CROSSINGS_LAYER_NAME, METADATA_KEY
from ..geometry import MarkerCurve
from ..geometry.editing import insertion_index, slice_crossings
from ..units import short_unit
from .metadata import (
    CurveDisplayMeta,
    MarkerCurveMeta,
    SliceCrossingsMeta,
    role_of,
    validate_layer,
)
from .plane_click import install_plane_add

__all__ = [
    "CurveManager",
    "curve_from_layer",
    "curve_label",
    "points_from_shape",
    "world_points",
]

# tolerance (world units) of the spline display polyline
_DISPLAY_TOLERANCE = 0.2
_DISPLAY_WIDTH = 2.0
_CROSSING_SIZE = 7.0
# curve lengths by control points (the labels of every curve combo are re-read after each
# edit; only the edited curve's spline is fitted again)
_LENGTHS: dict[bytes, float] = {}
_LENGTHS_MAX = 256


def world_points(layer) -> np.ndarray:
    """A Points layer's points in world coordinates, ``(n, 3)`` float64, layer order."""
    data = np.asarray(layer.data, dtype=float)
    if len(data) == 0:
        return np.zeros((0, 3))
    return np.asarray(layer._data_to_world(data), dtype=float)[:, -3:]


def curve_from_layer(layer) -> MarkerCurve:
    """The :class:`MarkerCurve` through a marker-curve layer's points.

    Consecutive duplicates (a double click) are merged with a ``UserWarning``.

    Raises
    ------
    ValueError
        Not a Points layer of 3D points, or fewer than 2 distinct points.
    """
    if type(layer).__name__ != "Points":
        raise ValueError(
            f"layer {layer.name!r} is a {type(layer).__name__} layer; a marker curve is a "
            "Points layer"
        )
    pts = world_points(layer)
    if layer.ndim != 3:
        raise ValueError(f"curve layer {layer.name!r} must hold 3D points, has ndim {layer.ndim}")
    if len(pts) < 2:
        raise ValueError(
            f"curve {layer.name!r} has {len(pts)} point(s); place at least 2 points (click "
            "in the slice view with the layer in add mode)"
        )
    try:
        return MarkerCurve(pts, merge_duplicates=True)
    except ValueError as exc:
        raise ValueError(f"curve {layer.name!r}: {exc}") from None


def curve_label(layer) -> str:
    """``"name (L mm)"``: a curve layer's name and its :attr:`MarkerCurve.length`."""
    ok = type(layer).__name__ == "Points" and layer.ndim == 3
    pts = world_points(layer) if ok else None
    length = None if pts is None else _LENGTHS.get(pts.tobytes())
    if length is None:
        try:
            with warnings.catch_warnings():  # a listing is no place to warn about duplicates
                warnings.simplefilter("ignore", UserWarning)
                length = curve_from_layer(layer).length
        except ValueError:
            return f"{layer.name} ({len(layer.data)} point(s))"
        _remember_length(pts, length)
    unit = short_unit(layer.units[-1]) if len(layer.units) else "mm"
    return f"{layer.name} ({length:.1f} {unit})"


def points_from_shape(shapes_layer, index: int = -1, *, slice_point=None) -> np.ndarray:
    """World control points from the vertices of one shape (a path/polyline on a slice).

    Parameters
    ----------
    shapes_layer : napari.layers.Shapes
    index : int
        Which shape (default: the last drawn).
    slice_point : sequence of float, optional
        World position of the slice (``viewer.dims.point``) for a 2D Shapes layer in a 3D
        scene: it supplies the missing leading coordinate.

    Returns
    -------
    ndarray, shape (n, 3)
        The vertices in world ``(z, y, x)``: they all lie in the slice's plane.

    Raises
    ------
    ValueError
        No shapes, a shape type without an ordered vertex list (rectangle, ellipse), or a
        2D layer without ``slice_point``.
    """
    if type(shapes_layer).__name__ != "Shapes":
        raise ValueError(f"layer {shapes_layer.name!r} is not a Shapes layer")
    if len(shapes_layer.data) == 0:
        raise ValueError(f"Shapes layer {shapes_layer.name!r} has no shapes; draw a path first")
    kind = shapes_layer.shape_type[index]
    if kind not in ("path", "polygon", "line"):
        raise ValueError(
            f"shape {index} of {shapes_layer.name!r} is a {kind}; draw a path (polyline), "
            "polygon or line to make a marker curve"
        )
    verts = np.asarray(shapes_layer._data_to_world(np.asarray(shapes_layer.data[index])))
    if verts.shape[1] == 3:
        return verts.astype(float)
    if verts.shape[1] == 2:
        if slice_point is None or len(slice_point) < 3:
            raise ValueError(
                f"Shapes layer {shapes_layer.name!r} is 2D; pass the slice position to lift "
                "its vertices into 3D"
            )
        z = float(slice_point[-3])
        return np.column_stack([np.full(len(verts), z), verts]).astype(float)
    raise ValueError(f"Shapes layer {shapes_layer.name!r} has {verts.shape[1]} dimensions")


def _curve_colour(layer) -> np.ndarray:
    fc = np.asarray(layer.face_color)
    if fc.ndim == 2 and len(fc):
        return fc[0]
    from napari.utils.colormaps.standardize_color import transform_color

    return transform_color(layer.current_face_color)[0]


class CurveManager:
    """Keeps every marker-curve layer of a viewer displayed and ordered.

    One manager per viewer (``viewer_api.curve_manager(viewer)``). It adopts Points layers
    whose metadata role is ``marker_curve`` (already there, or added later), and for each:
    moves newly added points to their best position, draws the spline as a 3D path in a
    Shapes layer, and refreshes the shared slice-crossings layer on every edit and slice
    change. Callbacks registered with :meth:`connect` run after every change of a curve's
    points (the surface links use it). Made with ``crossings=False``, it adds the
    crossings layer only when :meth:`add_crossings` is called (a later event-loop turn).
    """

    def __init__(self, viewer, *, crossings: bool = True):
        self.viewer = viewer
        self.wants_crossings = crossings
        self._curves: dict[int, dict] = {}  # id(points layer) -> state
        self._listeners: list = []  # (callback, settle or None) pairs
        self._busy = False
        self._adopting = False  # True while __init__ adopts the layers already there
        self.crossings = None
        viewer.layers.events.inserted.connect(self._on_inserted)
        viewer.layers.events.removed.connect(self._on_removed)
        viewer.dims.events.current_step.connect(self._update_crossings)
        viewer.dims.events.ndisplay.connect(self._update_crossings)
        viewer.layers.selection.events.active.connect(self._show_length)
        self._adopting = True  # the crossings are drawn once, after every curve is in
        try:
            for layer in list(viewer.layers):
                self._maybe_adopt(layer)
        finally:
            self._adopting = False
        self._update_crossings()

    # ---- registry ---------------------------------------------------------------------
    def connect(self, callback, *, settle=None) -> None:
        """Call ``callback(points_layer)`` after every change of a curve's points.

        ``callback`` runs before the curve's own display is redrawn (so work it starts in
        a thread overlaps that redraw); ``settle(points_layer)``, if given, runs after it.
        """
        self._listeners.append((callback, settle))

    def disconnect(self, callback) -> None:
        """Stop calling ``callback`` (and its ``settle``)."""
        self._listeners = [(cb, st) for cb, st in self._listeners if cb != callback]

    def curve_layers(self) -> list:
        """The adopted marker-curve layers, in layer-list order."""
        return [ly for ly in self.viewer.layers if id(ly) in self._curves]

    def display_layer(self, curve_layer):
        """The Shapes layer drawing ``curve_layer``'s spline (or None)."""
        state = self._curves.get(id(curve_layer))
        return None if state is None else state["display"]

    def adopt(self, layer) -> None:
        """Manage ``layer`` (a Points layer with marker-curve metadata)."""
        validate_layer(layer, "marker_curve", layer_type="Points")
        if id(layer) in self._curves:
            return
        state = {"layer": layer, "display": None, "last": None, "polyline": np.zeros((0, 3))}
        self._curves[id(layer)] = state
        layer.events.data.connect(self._on_data)
        layer.events.set_data.connect(self._on_set_data)
        layer.events.name.connect(self._on_rename)
        if self.wants_crossings:
            self._ensure_crossings()
        install_plane_add(self.viewer, layer)
        state["display"] = self._make_display(layer)
        self._refresh(layer, force=True)

    def _maybe_adopt(self, layer) -> None:
        if type(layer).__name__ == "Points" and role_of(layer) == "marker_curve":
            try:
                self.adopt(layer)
            except ValueError as exc:
                from .feedback import notify

                notify("warning", str(exc))

    def _on_inserted(self, event) -> None:
        self._maybe_adopt(event.value)

    def _on_removed(self, event) -> None:
        layer = event.value
        state = self._curves.pop(id(layer), None)
        if state is not None:
            for emitter, cb in (
                (layer.events.data, self._on_data),
                (layer.events.set_data, self._on_set_data),
                (layer.events.name, self._on_rename),
            ):
                emitter.disconnect(cb)
            display = state["display"]
            if display is not None and display in self.viewer.layers:
                self.viewer.layers.remove(display)
            self._update_crossings()
        if layer is self.crossings:
            self.crossings = None
        for st in self._curves.values():
            if st["display"] is layer:
                st["display"] = None

    def _show_length(self, event=None) -> None:
        """The selected curve's length in the status bar."""
        layer = self.viewer.layers.selection.active
        if layer is not None and id(layer) in self._curves:
            self.viewer.status = f"curve {curve_label(layer)}"

    # ---- edits ------------------------------------------------------------------------
    def _on_data(self, event) -> None:
        if self._busy:
            return
        action = getattr(event, "action", "")
        action = str(getattr(action, "value", action))
        layer = event.source
        if action == "added":
            self._reorder_new(layer, event)
        if not action.endswith("ing"):
            self._refresh(layer)

    def _on_set_data(self, event) -> None:
        if not self._busy:
            self._refresh(event.source)

    def _reorder_new(self, layer, event) -> None:
        meta = MarkerCurveMeta.from_layer(layer)
        n = len(layer.data)
        indices = [int(i) % n for i in getattr(event, "data_indices", ())]
        if meta.insert != "nearest" or indices != [n - 1] or n < 3:
            return
        pts = world_points(layer)
        k = insertion_index(pts[:-1], pts[-1])
        if k == n - 1:
            return
        order = np.r_[np.arange(k), n - 1, np.arange(k, n - 1)]
        self._busy = True
        try:
            _permute_points(layer, order)
        finally:
            self._busy = False
        _select_later(layer, k)

    def _on_rename(self, event) -> None:
        layer = event.source
        display = self.display_layer(layer)
        if display is not None:
            display.name = f"{layer.name} · spline"
            CurveDisplayMeta(curve_layer=layer.name).write(display)

    def _refresh(self, layer, force: bool = False) -> None:
        state = self._curves.get(id(layer))
        if state is None:
            return
        pts = world_points(layer)
        if not force and state["last"] is not None and np.array_equal(pts, state["last"]):
            return
        state["last"] = pts.copy()
        state["polyline"] = _display_polyline(pts)
        # listeners first: surface rebuilds start in their worker while the UI thread
        # redraws the spline (napari's tube triangulation is the slow part of an edit)
        listeners = list(self._listeners)
        for cb, _ in listeners:
            cb(layer)
        display = state["display"]
        if display is not None:
            _set_path(display, state["polyline"])
        self._update_crossings()
        if self.viewer.layers.selection.active is layer:
            self._show_length()
        for _, settle in listeners:
            if settle is not None:
                settle(layer)

    # ---- display ----------------------------------------------------------------------
    def _make_display(self, layer):
        colour = _curve_colour(layer)
        poly = _display_polyline(world_points(layer))
        existing = self._existing_display(layer)
        if existing is not None:  # drawn by the sample already: adopt it
            self._move_below(existing, layer)
            return existing
        shapes = self.viewer.add_shapes(
            [poly if len(poly) >= 2 else np.zeros((2, 3))],
            shape_type="path",
            ndim=3,
            edge_width=_DISPLAY_WIDTH,
            edge_color=[colour],
            name=f"{layer.name} · spline",
            metadata={METADATA_KEY: CurveDisplayMeta(curve_layer=layer.name).to_metadata()},
            units=layer.units,
        )
        shapes.visible = len(poly) >= 2
        # keep the curve's points on top of (after) its display in the layer list
        self._move_below(shapes, layer)
        return shapes

    def _existing_display(self, layer):
        """A spline display of ``layer`` already in the viewer and not yet adopted."""
        used = {id(st["display"]) for st in self._curves.values() if st["display"] is not None}
        for ly in self.viewer.layers:
            if type(ly).__name__ != "Shapes" or role_of(ly) != "curve_display":
                continue
            entry = ly.metadata.get(METADATA_KEY, {})
            if entry.get("curve_layer") == layer.name and id(ly) not in used:
                return ly
        return None

    def _move_below(self, moving, anchor) -> None:
        layers = self.viewer.layers
        src, dst = layers.index(moving), layers.index(anchor)
        if src > dst:
            layers.move(src, dst)

    def add_crossings(self, *, visible: bool = True) -> None:
        """Add the slice-crossings layer now if a curve is managed (once; a manager made
        with ``crossings=False``), with the current crossings. ``visible=False``: hidden,
        so its first drawing (napari builds its shaders then) comes when it is shown."""
        self.wants_crossings = True
        if self._curves and (self.crossings is None or self.crossings not in self.viewer.layers):
            self._ensure_crossings(visible=visible)

    def _ensure_crossings(self, visible: bool = True):
        if self.crossings is not None and self.crossings in self.viewer.layers:
            return self.crossings
        data, colour = self._crossing_points()  # added with its points: one data event
        colours = {"face_color": "white"}
        if colour is not None:
            colours = {"face_color": colour, "border_color": colour}
        self.crossings = self.viewer.add_points(
            data,
            ndim=3,
            name=CROSSINGS_LAYER_NAME,
            symbol="ring",
            size=_CROSSING_SIZE,
            border_width=0,
            metadata={METADATA_KEY: SliceCrossingsMeta().to_metadata()},
            units=self._units(),
            visible=visible,
            **colours,
        )
        self.crossings.editable = False
        return self.crossings

    def _units(self):
        for ly in self.viewer.layers:
            if ly.ndim == 3:
                return ly.units
        return None

    def _update_crossings(self, event=None) -> None:
        layer = self.crossings
        if layer is None or layer not in self.viewer.layers or self._adopting:
            return
        data, colour = self._crossing_points()
        old = np.asarray(layer.data)
        if old.shape == data.shape and np.array_equal(old, data):
            if colour is None or np.array_equal(np.asarray(layer.face_color), colour):
                return  # unchanged (e.g. in 3D): a data set would refresh every layer list
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            layer.data = data
            if colour is not None:
                layer.face_color = colour
                layer.border_color = colour

    def _crossing_points(self):
        """The curves' crossings with the current slice (none in 3D) and their colours
        (None when there are none)."""
        dims = self.viewer.dims
        pts, colours = [], []
        if dims.ndisplay == 2 and len(dims.not_displayed) >= 1:
            axis = int(dims.not_displayed[-1]) - (dims.ndim - 3)
            value = float(dims.point[dims.not_displayed[-1]])
            for state in self._curves.values():
                hits = slice_crossings(state["polyline"], axis, value)
                pts.append(hits)
                display = state["display"]
                colour = (
                    np.asarray(display.edge_color)[0]
                    if display is not None and len(display.data)
                    else _curve_colour(state["layer"])
                )
                colours.append(np.repeat(colour[None, :4], len(hits), axis=0))
        data = np.vstack(pts) if pts else np.zeros((0, 3))
        return data, np.vstack(colours) if len(data) else None


def _remember_length(pts: np.ndarray, length: float) -> None:
    if len(_LENGTHS) >= _LENGTHS_MAX:
        _LENGTHS.clear()
    _LENGTHS[np.ascontiguousarray(pts, dtype=float).tobytes()] = float(length)


def _display_polyline(pts: np.ndarray) -> np.ndarray:
    if len(pts) < 2:
        return pts
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            curve = MarkerCurve(pts, merge_duplicates=True)
    except ValueError:
        return pts
    _remember_length(pts, curve.length)  # the curve's label needs no second fit
    return curve.polyline(_DISPLAY_TOLERANCE).points


def _set_path(shapes, poly: np.ndarray) -> None:
    """Replace the path; napari keeps its type, edge colour and width (count unchanged)."""
    if len(poly) < 2:
        shapes.visible = False
        return
    current = shapes.data
    if (
        len(current) == 1
        and np.shape(current[0]) == poly.shape
        and np.allclose(current[0], poly, rtol=1e-6, atol=1e-4 * _DISPLAY_TOLERANCE)
    ):
        # already drawn (a sample's display; napari keeps float32 vertices): napari would
        # triangulate the tube again for nothing
        if not shapes.visible:
            shapes.visible = True
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        shapes.data = [poly]
    if not shapes.visible:
        shapes.visible = True


def _permute_points(layer, order: np.ndarray) -> None:
    """Reorder a Points layer's points and every per-point property by ``order``."""
    n = len(order)
    per_point = {}
    for attr in ("size", "border_width", "face_color", "border_color", "symbol", "shown"):
        val = getattr(layer, attr, None)
        if isinstance(val, np.ndarray) and len(val) == n:
            per_point[attr] = val[order].copy()
    features = layer.features.iloc[order].reset_index(drop=True) if len(layer.features) else None
    layer.data = np.asarray(layer.data)[order]
    for attr, val in per_point.items():
        with contextlib.suppress(Exception):
            setattr(layer, attr, val)
    if features is not None:
        layer.features = features


def _select_later(layer, index: int) -> None:
    """Select point ``index`` once napari has finished its own add handling."""
    from ._qt.events import call_soon

    call_soon(lambda: setattr(layer, "selected_data", {index}))
