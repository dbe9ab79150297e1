"""Console API of the vessel workflow: a straightened CPR in the flat canvas, cross-sections
that follow a slider, the mouse over the CPR and the keyboard, the lumen profile, and a
centerline from a labels layer.

Examples
--------
In napari's console, with a marker curve ``"aorta curve"`` on the volume ``"phantom CT"``::

    from napari_curved_sections.plugin import vessel

    cpr = vessel.add_straightened_cpr(viewer, "aorta curve", "phantom CT", width=40)
    cpr.set_angle(30)                       # rotate the CPR about the centerline
    xs = vessel.add_cross_sections(viewer, "aorta curve", "phantom CT", cpr=cpr)
    xs.set_position(55.0)                   # section at s = 55 mm; marker and CPR line move
    xs.step(+1)                             # one step further (also: the ] and [ keys)
    vessel.centerline_from_labels_layer(viewer, "vessel labels", label=1)
    vessel.export_straightened_volume_layer(viewer, "aorta curve", "phantom CT",
                                            "aorta.ome.zarr", width=40, depth=40)
"""

from __future__ import annotations

import numpy as np

from ..geometry.arclength import check_arc
from ..vessel import (
    centerline_from_labels,
    cross_section,
    lumen_profile,
    straighten,
    straighten_volume,
)
from ..vessel.export import export_blocks
from . import first_use
from ._qt.section_panel import PLOT_SIZE, ProfileFigure, SectionPanel
from ._util import find_layer as _layer
from ._util import short_unit, window_open
from ._util import unwrap as _unwrap
from .cpr_edit import CPREditing
from .cpr_link import CPRLinking, straighten_noting_folds
from .curves import curve_from_layer
from .flat.linked import LinkedView
from .state import state_of
from .viewer_api import add_marker_curve
from .viewer_api_flat import flat_canvas
from .volume import _world_transform, follow_frames
from .worker import SingleWorker

__all__ = [
    "CPRView",
    "CenterlineJob",
    "CrossSectionView",
    "add_cross_sections",
    "add_straightened_cpr",
    "centerline_from_labels_layer",
    "export_straightened_volume_layer",
    "straightened_volume_export",
]


def _labels_source(layer):
    if type(layer).__name__ != "Labels":
        raise ValueError(
            f"layer {layer.name!r} is a {type(layer).__name__} layer; pick a Labels layer"
        )
    data = layer.data[0] if layer.multiscale else layer.data
    if data.ndim != 3:
        raise ValueError(f"labels layer {layer.name!r} must be 3D (z, y, x), got {data.ndim}D")
    transform, _ = _world_transform(layer)
    return data, transform


def _in_progress(event) -> bool:
    """True for a layer's "changing" / "adding" / "removing" data event (sent before the
    data changes; the "-ed" one follows)."""
    action = getattr(event, "action", "")
    return str(getattr(action, "value", action)).endswith("ing")


class CPRView(CPRLinking, CPREditing):
    """A straightened CPR of a marker curve in the flat canvas, rebuilt when the curve moves.

    Linked like the other flat views (:class:`~.cpr_link.CPRLinking`): hover shows world,
    voxel and value in the status bar, a click marks the 3D point and moves the slice,
    shapes drawn on :attr:`measure_layer` are measured in 3D (:attr:`measurements`),
    :meth:`export` writes it like a flat view. Folded rows are red and announced by a
    warning notification when they appear.

    Attributes
    ----------
    image : StraightenedImage
        The current core result (``to_world``, ``folded``, ``s`` …).
    layer : napari.layers.Image
        In the flat canvas (``scale = pixel_size``, ``translate = origin``: the canvas's
        world is the flat ``(s, l)`` plane, mm).
    folded_layer : napari.layers.Image
        Folded pixels in red (empty when nothing folds).
    cursor_layer : napari.layers.Shapes
        The line across the band at the cross-section's ``s``.
    measure_layer : napari.layers.Shapes
        Draw lines, paths or closed shapes: measured in 3D.
    pick_layer : napari.layers.Points
        The last clicked CPR point.
    handles_layer : napari.layers.Points
        The curve's control points on the CPR: drag one sideways to move it in 3D
        (:meth:`move_control_point`; :class:`~.cpr_edit.CPREditing`).
    """

    def __init__(self, viewer, curve_layer, volume_layer, *, width, pixel_size, **options):
        self.viewer = viewer
        self.curve_layer = curve_layer
        self.volume_layer = volume_layer
        self.source = state_of(viewer).volume_source(volume_layer)
        first_use.ensure(self.source.warm_stages("vessel"))  # first use
        self.width = float(width)
        self.pixel_size = float(pixel_size or self.source.voxel_size)
        self.options = dict(options)
        self.curve = curve_from_layer(curve_layer)
        self.name = f"{curve_layer.name} CPR"
        self._folds_shown = False
        self.image = self._compute()
        self.canvas = flat_canvas(viewer)
        fv = self.canvas.flat_viewer
        for ly in fv.layers:  # one flat view on screen at a time
            ly.visible = False
        from ._util import text_overlay  # the directions of this image, not the last view's

        text_overlay(fv).text = f"{self.name}: ↓ along the curve   → across it"
        name, units = self.name, (self._units(),) * 2  # one unit on the canvas: scale bar
        self.layer = fv.add_image(
            self.image.data, name=name, colormap="gray", units=units, **self._place()
        )
        self.folded_layer = fv.add_image(
            self.image.folded.astype(np.float32),
            name=f"{name} folded",
            colormap="red",
            contrast_limits=(0.0, 1.0),
            blending="additive",
            opacity=0.6,
            units=units,
            **self._place(),
        )
        self.cursor_layer = fv.add_shapes(
            [self._cursor_line(0.0)],
            shape_type="line",
            edge_color="yellow",
            edge_width=max(self.image.pixel_size, 0.5),
            name=f"{name} position",
            units=units,
        )
        self._link()
        self._add_handles()
        fv.reset_view()
        curve_layer.events.data.connect(self._on_curve)
        self._unfollow = follow_frames(viewer, volume_layer, self._on_frame)

    def _on_frame(self) -> None:
        """The time slider shows another frame of the volume: straighten that one."""
        if self.closed:
            self._unfollow()
            return
        self.source = state_of(self.viewer).volume_source(self.volume_layer)
        self._show(self._compute())

    def _compute(self):
        image, folds = straighten_noting_folds(
            self.name,
            straighten,
            self.curve,
            self.source.array,
            width=self.width,
            pixel_size=self.pixel_size,
            **self.options,
            **self.source.transform,
        )
        if folds is not None and not self._folds_shown:  # once per appearance, not per step
            from .feedback import notify

            notify("warning", folds)
        self._folds_shown = folds is not None
        return image

    def _place(self) -> dict:
        ps = self.image.pixel_size
        return {"scale": (ps, ps), "translate": tuple(self.image.origin)}

    def _cursor_line(self, s: float) -> np.ndarray:
        half = self.image.width / 2
        return np.array([[s, -half], [s, half]])

    def update(self, **changes) -> None:
        """Re-straighten with new ``width``, ``pixel_size`` or core options (``angle`` …).

        Raises
        ------
        ValueError, TypeError
            Bad values (from :func:`~napari_curved_sections.vessel.straighten`); the CPR
            on screen and the settings are unchanged then.
        """
        old = (self.width, self.pixel_size, self.options)
        for key in ("width", "pixel_size"):
            if key in changes:
                value = changes.pop(key)
                if key == "pixel_size" and value is None:
                    value = self.source.voxel_size
                setattr(self, key, float(value))
        self.options = dict(self.options, **changes)
        try:
            image = self._compute()
        except (TypeError, ValueError):
            self.width, self.pixel_size, self.options = old
            raise
        self._show(image)

    def set_angle(self, angle: float) -> None:
        """Rotate the CPR about the centerline (degrees)."""
        self.update(angle=float(angle))

    def set_cursor(self, s: float) -> None:
        """Move the position line to arc length ``s``."""
        self.cursor_layer.data = [self._cursor_line(float(s))]

    def world_at(self, canvas_pos) -> np.ndarray:
        """World ``(z, y, x)`` under a flat-canvas position (NaN off the band)."""
        rc = (np.asarray(canvas_pos, float)[-2:] - self.image.origin) / self.image.pixel_size
        return self.image.to_world(rc[0], rc[1])

    def _show(self, image) -> None:
        self.image = image
        place = self._place()
        for ly, data in ((self.layer, image.data), (self.folded_layer, image.folded)):
            ly.data = np.asarray(data, dtype=np.float32 if ly is self.folded_layer else None)
            ly.scale, ly.translate = place["scale"], place["translate"]
        self._place_handles()

    def _on_curve(self, event=None) -> None:
        if _in_progress(event):  # napari announces a change before making it
            return
        try:
            curve = curve_from_layer(self.curve_layer)
        except ValueError:  # fewer than 2 points while editing: keep the last CPR
            return
        old, self.curve = self.curve, curve
        try:
            self._show(self._compute())
        except ValueError as exc:  # e.g. shorter than a pixel: say so, keep the last CPR
            from .feedback import notify

            self.curve = old
            notify("error", f"{self.name} not updated: {exc}")


def add_straightened_cpr(
    viewer,
    curve_layer,
    volume_layer,
    *,
    width: float = 40.0,
    pixel_size: float | None = None,
    angle: float = 0.0,
    thickness: float = 0.0,
    slab: str = "mean",
    up=None,
    order: int = 1,
) -> CPRView:
    """Show the straightened CPR of a marker curve in the docked flat canvas.

    Parameters
    ----------
    viewer : napari.Viewer
    curve_layer : napari.layers.Points or str
        A marker-curve layer.
    volume_layer : napari.layers.Image or str
        The 3D volume.
    width : float
        Band width across the curve, mm.
    pixel_size : float, optional
        Default: the volume's smallest voxel spacing.
    angle, thickness, slab, up, order
        As in :func:`napari_curved_sections.straighten`.

    Returns
    -------
    CPRView

    Raises
    ------
    ValueError
        A layer of the wrong kind, a curve of fewer than 2 points, bad options — before
        anything is added.
    """
    viewer = _unwrap(viewer)
    return CPRView(
        viewer,
        _layer(viewer, curve_layer),
        _layer(viewer, volume_layer),
        width=width,
        pixel_size=pixel_size,
        angle=float(angle),
        thickness=float(thickness),
        slab=slab,
        up=up,
        order=order,
    )


class CrossSectionView(LinkedView):
    """Cross-sections of a volume perpendicular to a curve, at a position ``s``.

    A member of the linked-view family (:class:`~.flat.linked.LinkedView`): hovering the
    section shows world, voxel and value, a click marks the 3D point and moves the slice
    (and the volume's plane) there, :meth:`export` writes it like a flat view.

    Attributes
    ----------
    s : float
        Current arc length (mm).
    section : CrossSection
        The current core section.
    widget : QWidget
        The docked panel: section canvas (calibrated, scale bar on), slider, label and,
        with labels, the lumen profile plot.
    layer : napari.layers.Image
        The section, in the panel's canvas (flat ``(a, b)`` world, mm).
    lumen_layer : napari.layers.Labels or None
        The lumen's section (contour) when a labels layer is given.
    marker_layer : napari.layers.Points
        ``curve(s)`` in the main viewer (3D and slices).
    profile : dict or None
        :func:`napari_curved_sections.lumen_profile` of the labels along the curve.
    """

    _SLIDER_STEPS = 1000
    measure_method = "cross_section"

    def __init__(
        self,
        viewer,
        curve_layer,
        volume_layer,
        *,
        size,
        pixel_size,
        up,
        angle,
        labels_layer,
        label,
        cpr,
        step,
        position=0.0,
        asynchronous=False,
    ):
        from napari.utils.events import EmitterGroup

        self.viewer = viewer
        self.curve_layer = curve_layer
        self.volume_layer = volume_layer
        self.source = state_of(viewer).volume_source(volume_layer)
        self.curve = curve_from_layer(curve_layer)
        self.name = f"{curve_layer.name} section"
        self.events = EmitterGroup(source=self, measured=None, picked=None)
        self.measurements: list[dict] = []
        self.size = float(size)
        self.pixel_size = float(pixel_size or self.source.voxel_size)
        self.up, self.angle = up, float(angle)
        self.cpr = cpr
        self.step_size = float(step or self.pixel_size)
        self.labels_layer = labels_layer
        self.labels = None if labels_layer is None else _labels_source(labels_layer)
        self.label = label
        self.profile = self._indicator = None
        self._marker_at = None  # where the marker moves on the next turn
        self.layer = self.lumen_layer = self.section = None
        self.error = None
        self.ready = False
        self._on_docked: list = []  # called (each on its own turn) once it is docked
        self._on_ready: list = []  # called once the panel is on screen
        start = float(check_arc(position, self.curve.length, "position"))
        self._wanted = None  # the latest requested position not yet being sampled
        self._sampler = SingleWorker(self._on_sampled, self._on_sample_error, self._start_sampling)
        self._preparer = None
        stages = self.source.warm_stages("vessel")
        if not asynchronous:
            first_use.ensure(stages)  # first use
            self._finish(self._prepare(start))
            return
        # the lumen profile, the first section and matplotlib's fonts: in a worker; the
        # panel is docked when they are ready (an error: one notification, nothing docked)
        self._preparer = SingleWorker(self._finish, self._on_prepare_error, warm=lambda: stages)
        self._preparer.start(
            self._prepare, start, progress=f"cross-sections of {self.curve_layer.name}"
        )

    def _prepare(self, s: float) -> dict:
        """What the panel shows first (thread-safe: reads the arrays, adds nothing)."""
        out = {"s": s, "indicator": None, "profile": None, "lumen": None}
        if self.labels is not None:
            data, transform = self.labels
            out["indicator"] = indicator = np.asarray(data) == self.label  # once, not per step
            out["profile"] = lumen_profile(
                self.curve, data, self.label, step=self.step_size * 4, size=self.size,
                **transform,
            )  # fmt: skip
            out["lumen"] = self._lumen(s, indicator)
            # the plot, built and drawn once here (matplotlib's font cache too, the first
            # time): the UI thread only paints the image
            out["plot"] = plot = ProfileFigure.of(out["profile"])
            out["rendered"] = plot.render(*PLOT_SIZE)
        out["section"] = self._section(s)
        return out

    def _on_prepare_error(self, message: str) -> None:
        from .feedback import notify

        self.error = message
        self.closed = True
        notify("error", f"{self.name} not shown: {message}")

    def _finish(self, ready: dict) -> None:
        """Make the panel, add its layers, dock it and show it (the UI thread's part of
        opening it). Asynchronous: one step per event-loop turn (:class:`~._qt.turns.Turns`),
        each with the first draw it causes: the panel and its plot are made hidden, the
        section's layers added, the marker added then shown in the main viewer, the panel
        docked with its canvas and plot still hidden, then the canvas shown (its GL context,
        the section's first draw), the lumen contour, the scale bar and the plot each on a
        turn of their own, so no turn holds more than one first draw."""
        if self.closed or not window_open(self.viewer):
            self.closed = True
            return
        self._indicator, self.profile = ready["indicator"], ready["profile"]
        self.s, self.section = ready["s"], ready["section"]
        lumen, staged = ready["lumen"], self._preparer is not None
        steps = [lambda: self._make_panel(staged)]
        if self.profile is not None:
            steps.append(
                lambda: self.widget.add_plot(ready["plot"], ready["rendered"], held=staged)
            )
        steps.append(self._add_section_image)
        if self.labels is not None:
            steps.append(lambda: self._add_lumen(lumen, shown=not staged))
        steps += [lambda: self._add_marker(shown=not staged), self._dock]
        steps += [lambda cb=callback: cb(self) for callback in self._on_docked]
        if staged:  # each a first draw of its own (shaders, GL context, glyphs)
            steps.append(lambda: setattr(self.marker_layer, "visible", True))
            steps.append(lambda: self.canvas.qt_viewer.show())
            if self.labels is not None:
                steps.append(lambda: setattr(self.lumen_layer, "visible", True))
            steps.append(lambda: setattr(self._scale_bar, "visible", True))
        steps.append(self._go_live)
        if not staged:
            for make in steps:
                make()
            return
        from ._qt.turns import Turns

        self._turns = turns = Turns()

        def guarded(make):
            def turn():
                if self.closed or not window_open(self.viewer):  # closed meanwhile
                    self._abandon()
                    return
                make()

            return turn

        for make in steps:
            turns.add(guarded(make))

    def _abandon(self) -> None:
        """Closed while it was being opened: undo what the staged turns made so far (with
        the window gone, only the panel's own canvas)."""
        self.closed = True
        turns = getattr(self, "_turns", None)
        if turns is not None:
            turns.cancel()
        if getattr(self, "widget", None) is None:
            return
        self.canvas.close_canvas()
        if not window_open(self.viewer):
            return
        marker = getattr(self, "marker_layer", None)
        if marker is not None and marker in self.viewer.layers:
            self.viewer.layers.remove(marker)
        if getattr(self, "dock", None) is not None:
            self.viewer.window.remove_dock_widget(self.dock)

    def _add_marker(self, *, shown: bool = True) -> None:
        """``curve(s)`` in the main viewer (``shown=False``: drawn from a later turn)."""
        self.marker_layer = self.viewer.add_points(
            self.section.point[None],
            name=f"{self.curve_layer.name} section",
            size=max(3.0 * self.source.voxel_size, 1.0),
            face_color="red",
            ndim=3,
            units=self.volume_layer.units[-3:],  # mixed units disable napari's scale bar
            visible=shown,
        )

    def _dock(self) -> None:
        self.dock = self.viewer.window.add_dock_widget(
            self.widget, name=f"Cross-section ({self.curve_layer.name})", area="right"
        )

    def _go_live(self) -> None:
        """Everything is on screen: link the panel (slider, CPR, frames, curve edits)."""
        viewer, s = self.viewer, self.s
        if self.widget.plot is not None and self.widget.plot.held:
            self.widget.plot.release()  # drawn at its docked size, in a worker
        if self.cpr is not None:  # the canvas's callbacks run whichever layer is selected
            self.cpr.canvas.flat_viewer.mouse_move_callbacks.append(self._on_cpr_move)
            self.cpr.set_cursor(s)
        self._show_position(s)
        state_of(viewer).sections.append(self)
        self._unfollow = follow_frames(viewer, self.volume_layer, self._on_frame)
        self.curve_layer.events.data.connect(self._on_curve)
        self.ready = True
        for callback in self._on_ready:
            callback(self)
        if self._wanted is not None and not self._sampler.running:
            self._start_sampling()  # a position asked for while it was being prepared

    # ---- what the view produces ---------------------------------------------------------
    @property
    def flat_image(self):
        """The :class:`~napari_curved_sections.vessel.CrossSection` on screen."""
        return self.section

    def view_layers(self) -> list:
        """The section's layers in its canvas."""
        return [ly for ly in (self.layer, self.lumen_layer) if ly is not None]

    def _export_metadata(self) -> dict:
        sec = self.section
        return {
            "kind": "cross-section",
            "curve_layer": self.curve_layer.name,
            "volume_layer": self.volume_layer.name,
            "s": float(sec.s),
            "angle": float(sec.angle),
            "size": float(sec.size),
        }

    def _on_frame(self) -> None:
        """The time slider shows another frame of the volume: section that one."""
        if getattr(self, "closed", False):
            return
        self.source = state_of(self.viewer).volume_source(self.volume_layer)
        self.set_position(self.s)

    def _on_curve(self, event=None) -> None:
        """The curve was edited (in 3D or on its CPR): the section and profile follow."""
        if getattr(self, "closed", False) or _in_progress(event):
            return
        try:
            curve = curve_from_layer(self.curve_layer)
        except ValueError:  # fewer than 2 points while editing: keep the last section
            return
        old = self.curve, self.profile
        self.curve = curve
        try:
            if self.labels is not None:
                data, transform = self.labels
                self.profile = lumen_profile(
                    curve, data, self.label, step=self.step_size * 4, size=self.size, **transform
                )
                self.widget.show_profile(self.profile)
            self.set_position(min(self.s, curve.length))
        except ValueError as exc:
            from .feedback import notify

            self.curve, self.profile = old
            notify("error", f"{self.name} not updated: {exc}")

    # ---- model -------------------------------------------------------------------------
    def _section(self, s: float):
        return cross_section(
            self.curve,
            self.source.array,
            s,
            size=self.size,
            pixel_size=self.pixel_size,
            up=self.up,
            angle=self.angle,
            **self.source.transform,
        )

    def _lumen(self, s: float, indicator=None):
        sec = cross_section(
            self.curve,
            self._indicator if indicator is None else indicator,
            s,
            size=self.size,
            pixel_size=self.pixel_size,
            up=self.up,
            angle=self.angle,
            **self.labels[1],
        )
        return (sec.data >= 0.5).astype(np.uint8)

    def set_position(self, s: float, *, clip: bool = True) -> None:
        """Show the section at arc length ``s``.

        Moves the marker to ``curve(s)``, the CPR's position line and the profile cursor.

        Parameters
        ----------
        s : float
            Arc length, world units.
        clip : bool
            Clip ``s`` to ``[0, curve.length]``; otherwise an ``s`` outside raises.

        Raises
        ------
        ValueError
            ``s`` outside ``[0, curve.length]`` with ``clip=False`` (nothing changes).
        """
        s = float(np.clip(float(s), 0.0, self.curve.length)) if clip else float(s)
        if not self.ready:  # still being prepared: shown from there
            self._wanted = s
            return
        sec = self._section(s)
        self._show(s, sec, self._lumen(s) if self.lumen_layer is not None else None)

    def _show(self, s: float, sec, lumen, *, marker_later: bool = False) -> None:
        """Put a sampled section on screen (the UI thread's part of a step); ``marker_later``:
        the marker in the main view moves on the next turn (its redraw on a turn of its own)."""
        self.s, self.section = s, sec
        place = ((sec.pixel_size,) * 2, tuple(sec.origin))
        _place_layer(self.layer, sec.data, *place)
        if self.lumen_layer is not None and lumen is not None:
            _place_layer(self.lumen_layer, lumen, *place)
        if hasattr(self, "marker_layer"):
            if not marker_later:
                self._marker_at = None
                self.marker_layer.data = sec.point[None]
            elif self._marker_at is None:
                from ._qt.events import call_soon
                from ._qt.turns import STEP_GAP_MS

                self._marker_at = sec.point
                call_soon(self._move_marker, STEP_GAP_MS)
            else:  # a move is waiting: it takes the latest point
                self._marker_at = sec.point
        if self.cpr is not None:
            self.cpr.set_cursor(s)
        self._show_position(s)

    def _move_marker(self) -> None:
        point, self._marker_at = self._marker_at, None
        if point is not None and not self.closed and self.marker_layer in self.viewer.layers:
            self.marker_layer.data = point[None]

    def _show_position(self, s: float) -> None:
        """The slider, label and plot cursor at ``s``."""
        value = round(s / max(self.curve.length, 1e-300) * self._SLIDER_STEPS)
        self.widget.show_position(s, value, f"s = {s:.2f} of {self.curve.length:.2f} mm")

    def step(self, k: int = 1) -> None:
        """Move ``k`` steps along the curve (negative: backwards)."""
        self.set_position(self.s + k * self.step_size)

    # ---- interactive moves: sampled off the UI thread, the latest position wins --------
    def request_position(self, s: float, *, clip: bool = True) -> None:
        """Show the section at ``s`` (clipped) soon: it is sampled in a thread worker and
        put on screen when ready. While one is being sampled, a newer request replaces any
        waiting one (a slider drag shows the latest position, never a queue of old ones).
        The slider, the mouse over the CPR and the ``[`` ``]`` keys move the section so;
        :meth:`set_position` is the immediate form, :meth:`wait` waits for the last one.

        Raises
        ------
        ValueError
            ``s`` outside ``[0, curve.length]`` with ``clip=False`` (nothing changes).
        """
        if clip:
            self._wanted = float(np.clip(float(s), 0.0, self.curve.length))
        else:
            self._wanted = float(check_arc(s, self.curve.length))
        if self.ready and not self._sampler.running:
            self._start_sampling()  # (before the panel is ready: it starts from there)

    @property
    def busy(self) -> bool:
        """True while the panel is being prepared (``asynchronous``), a requested section
        is being sampled or waits for its turn, or the lumen plot is being drawn."""
        if self.closed or not window_open(self.viewer):
            return False
        plot = getattr(getattr(self, "widget", None), "plot", None)
        drawing = plot is not None and plot.busy  # the lumen plot, at its docked size
        drawing = drawing or self._marker_at is not None  # the marker moves on a later turn
        return not self.ready or self._sampler.running or self._wanted is not None or drawing

    def wait(self, timeout: float = 30.0) -> bool:
        """Process events until the requested sections are on screen (console, tests)."""
        from ._qt.events import wait_until

        return wait_until(lambda: not self.busy, timeout)

    def _start_sampling(self) -> None:
        if not self.ready:
            return
        s, self._wanted = self._wanted, None
        if s is None or getattr(self, "closed", False):
            return
        sample_section, sample_lumen = self._section, None
        if self.lumen_layer is not None:
            sample_lumen = self._lumen

        def job():
            return s, sample_section(s), None if sample_lumen is None else sample_lumen(s)

        self._sampler.start(job)

    def _on_sampled(self, result) -> None:
        if getattr(self, "closed", False):
            return
        s, sec, lumen = result
        if s <= self.curve.length:  # the curve may have been shortened meanwhile
            self._show(s, sec, lumen, marker_later=True)

    def _on_sample_error(self, message: str) -> None:
        from .feedback import notify

        notify("error", f"{self.name}: section not shown: {message}")

    # ---- widgets -----------------------------------------------------------------------
    def _make_panel(self, staged: bool = False) -> None:
        """The panel (its plot is added by :meth:`SectionPanel.add_plot`); ``staged``: its
        canvas and scale bar hidden until their own turns."""
        self.widget = SectionPanel(self.viewer, self._SLIDER_STEPS, self._on_slider)
        self.canvas, self.slider = self.widget.canvas, self.widget.slider
        self.label_widget = self.widget.label
        self.flat_viewer = self.canvas.flat_viewer
        self._scale_bar = self.flat_viewer.canvas.overlays.scale_bar
        self._show_position(self.s)  # the label's line now: no relayout once it is shown
        if staged:
            self.canvas.qt_viewer.hide()
            self._scale_bar.visible = False

    def _add_section_image(self) -> None:
        fv, sec = self.flat_viewer, self.section
        self.layer = fv.add_image(
            sec.data, name="cross-section", colormap="gray", units=self._units(),
            scale=(sec.pixel_size,) * 2, translate=tuple(sec.origin),
        )  # fmt: skip
        self.lumen_layer = None
        fv.reset_view()
        self._follow_mouse()
        fv.bind_key("]", lambda _v: self._key_step(+1), overwrite=True)
        fv.bind_key("[", lambda _v: self._key_step(-1), overwrite=True)

    def _add_lumen(self, lumen, *, shown: bool = True) -> None:
        sec = self.section
        self.lumen_layer = self.flat_viewer.add_labels(
            lumen, name="lumen", opacity=0.8, units=self._units(), visible=shown,
            scale=(sec.pixel_size,) * 2, translate=tuple(sec.origin),
        )  # fmt: skip
        self.lumen_layer.contour = 1

    def _units(self) -> tuple:
        return tuple(self.volume_layer.units[-2:])  # the mm scale bar

    @property
    def _cursor(self):
        """The lumen plot's line at ``s`` (None without a profile)."""
        return self.widget.cursor

    def _on_slider(self, value: int) -> None:
        self.request_position(value / self._SLIDER_STEPS * self.curve.length)

    def _key_step(self, k: int) -> None:
        """A key press: one step from where the section is going (keys held down repeat)."""
        base = self._wanted if self._wanted is not None else self.s
        self.request_position(base + k * self.step_size)

    def _on_cpr_move(self, layer, event) -> None:
        # the flat canvas's world is (s, l): the row coordinate is the arc length
        if self.cpr.closed or not self.cpr.layer.visible:
            return
        s = float(np.asarray(event.position, float)[-2])
        if 0.0 <= s <= self.curve.length and s != self.s:
            self.request_position(s)

    def close(self) -> None:
        """Remove the marker, unhook the CPR and close the panel."""
        if not self.ready:  # still being prepared: undo what is made so far
            self._abandon()
            return
        if self.cpr is not None:
            callbacks = self.cpr.canvas.flat_viewer.mouse_move_callbacks
            if self._on_cpr_move in callbacks:
                callbacks.remove(self._on_cpr_move)
        if self.marker_layer in self.viewer.layers:
            self.viewer.layers.remove(self.marker_layer)
        self._unfollow_mouse()
        self._remove_pick_marker()
        self.canvas.close_canvas()
        self.viewer.window.remove_dock_widget(self.dock)
        self._unfollow()
        self.curve_layer.events.data.disconnect(self._on_curve)
        self.closed = True
        sections = state_of(self.viewer).sections
        if self in sections:
            sections.remove(self)


def _place_layer(layer, data, scale, translate) -> None:
    """New ``data`` for ``layer`` at ``scale`` / ``translate``, refreshed once (napari
    refreshes a layer at each of the three setters; a section step sets all of them)."""
    block = getattr(layer, "_block_refresh", None)  # napari's own guard, where it has one
    if block is not None:
        with block():
            if not np.array_equal(layer.scale, scale):
                layer.scale = scale
            if not np.array_equal(layer.translate, translate):
                layer.translate = translate
        layer.data = data  # its refresh shows the new placement too
        return
    layer.data = data
    layer.scale, layer.translate = scale, translate


def add_cross_sections(
    viewer,
    curve_layer,
    volume_layer,
    *,
    size: float = 30.0,
    pixel_size: float | None = None,
    up=None,
    angle: float = 0.0,
    labels_layer=None,
    label: int = 1,
    cpr: CPRView | None = None,
    step: float | None = None,
    position: float = 0.0,
    asynchronous: bool = False,
) -> CrossSectionView:
    """Dock a cross-section panel whose position follows a slider, the CPR and keys.

    Parameters
    ----------
    viewer : napari.Viewer
    curve_layer, volume_layer : layer or str
    size : float
        Side of the square section, mm.
    pixel_size : float, optional
        Default: the volume's smallest voxel spacing.
    up, angle
        Frame of the sections (use the CPR's to keep them consistent).
    labels_layer : napari.layers.Labels or str, optional
        Shows the lumen contour on the section and the lumen profile plot.
    label : int
        The lumen's label.
    cpr : CPRView, optional
        The mouse over this CPR moves the section; the CPR shows a position line.
    step : float, optional
        Keyboard step (``]`` / ``[`` in the section canvas), mm; default one pixel.
    position : float
        Arc length of the first section, mm, in ``[0, curve.length]``.
    asynchronous : bool
        Compute the lumen profile and the first section in a thread worker and dock the
        panel when they are ready (the widget's form): the view is returned at once,
        ``.ready`` turns True then (``.wait()`` for scripts); an error is one notification
        and nothing is docked.

    Returns
    -------
    CrossSectionView

    Raises
    ------
    ValueError
        A layer of the wrong kind, ``position`` outside the curve (before anything is
        added); synchronously also a label absent from the labels layer.
    """
    viewer = _unwrap(viewer)
    labels = None if labels_layer is None else _layer(viewer, labels_layer)
    if cpr is not None:
        up = cpr.options.get("up") if up is None else up
        angle = cpr.options.get("angle", 0.0) if angle == 0.0 else angle
    return CrossSectionView(
        viewer,
        _layer(viewer, curve_layer),
        _layer(viewer, volume_layer),
        size=size,
        pixel_size=pixel_size,
        up=up,
        angle=angle,
        labels_layer=labels,
        label=label,
        cpr=cpr,
        step=step,
        position=position,
        asynchronous=asynchronous,
    )


class CenterlineJob:
    """A centerline being computed in a thread worker; its marker curve is added when done.

    Returned by ``centerline_from_labels_layer(..., asynchronous=True)`` (the "Centerline
    from labels" widget's form): the skeleton and its path are computed off the UI thread
    (a napari progress bar meanwhile) and only the new layer is added on it; an error is
    one notification (and :attr:`error`).

    Attributes
    ----------
    layer : napari.layers.Points or None
        The new marker curve, once added.
    error : str or None
        Why no curve was made, once the job failed.
    """

    def __init__(self, viewer, labels_layer, label, *, start, end, spacing, name):
        from .. import _warmup

        self.viewer = viewer
        self.layer = self.error = None
        self._name = name or f"{labels_layer.name} centerline"
        data, transform = _labels_source(labels_layer)  # a bad layer: raised here, at once
        self._worker = SingleWorker(
            self._on_result, self._on_error, warm=lambda: _warmup.stages_for("vessel")
        )

        def job():
            return centerline_from_labels(
                data, label, start=start, end=end, spacing=spacing, **transform
            )

        self._worker.start(job, progress=f"centerline of {labels_layer.name}")

    @property
    def busy(self) -> bool:
        """True until the curve is added (or the job failed)."""
        return self._worker.running or (self.layer is None and self.error is None)

    def wait(self, timeout: float = 300.0):
        """Process events until the job ended (console, tests); returns :attr:`layer`."""
        from ._qt.events import wait_until

        wait_until(lambda: not self.busy, timeout, nap=0.002)
        return self.layer

    def _on_result(self, curve) -> None:
        if self.viewer.window is None:  # pragma: no cover - the viewer was closed
            return
        self.layer = _add_centerline(self.viewer, curve, self._name)

    def _on_error(self, message: str) -> None:
        from .feedback import notify

        self.error = message
        notify("error", f"{self._name} not made: {message}")


def _add_centerline(viewer, curve, name):
    out = add_marker_curve(viewer, curve.points, name=name)
    out.mode = "select"
    return out


def centerline_from_labels_layer(
    viewer,
    labels_layer,
    label: int = 1,
    *,
    start=None,
    end=None,
    spacing=None,
    name=None,
    asynchronous: bool = False,
):
    """A new marker-curve layer along the centerline of ``label`` (editable like any other).

    Parameters
    ----------
    viewer : napari.Viewer
    labels_layer : napari.layers.Labels or str
    label : int
    start, end : (3,) world points, optional
        Path between them (snapped to the skeleton); default the longest path.
    spacing : float, optional
        Control-point spacing, mm (default 4 voxels).
    name : str, optional
        Default ``"<labels> centerline"``.
    asynchronous : bool
        Compute in a thread worker and return a :class:`CenterlineJob` at once (its
        ``.wait()`` returns the layer); errors are then notifications.

    Returns
    -------
    napari.layers.Points or CenterlineJob
        The new layer; the job with ``asynchronous=True``.
    """
    viewer = _unwrap(viewer)
    layer = _layer(viewer, labels_layer)
    if asynchronous:
        return CenterlineJob(
            viewer, layer, label, start=start, end=end, spacing=spacing, name=name
        )
    data, transform = _labels_source(layer)
    curve = centerline_from_labels(data, label, start=start, end=end, spacing=spacing, **transform)
    return _add_centerline(viewer, curve, name or f"{layer.name} centerline")


# ---- straightened volume export -------------------------------------------------------
def _export_path(path):
    from pathlib import Path

    if path is None or not str(path).strip():
        raise ValueError("path is empty; choose where to write the OME-Zarr (a new folder)")
    out = Path(path).expanduser()
    if not out.parent.is_dir():
        raise ValueError(f"path {str(out)!r}: folder {str(out.parent)!r} does not exist")
    if out.exists() and not (out.is_dir() and (out / "zarr.json").is_file()):
        raise ValueError(
            f"path {str(out)!r} exists and is not an OME-Zarr; pick a new name (an existing "
            "OME-Zarr is replaced, nothing else is)"
        )
    return out


def straightened_volume_export(
    viewer,
    curve_layer,
    volume_layer,
    path,
    *,
    width: float = 40.0,
    depth: float = 40.0,
    pixel_size: float | None = None,
    angle: float = 0.0,
    up=None,
    order: int = 1,
):
    """Check an export of the straightened volume now; write it later, block by block.

    Everything is validated on the caller's (UI) thread and nothing is written yet: the
    returned ``run`` is safe in a thread worker.

    Parameters
    ----------
    viewer : napari.Viewer
    curve_layer, volume_layer : layer or str
        A marker curve and the 3D volume.
    path : str or os.PathLike
        The OME-Zarr folder to write (a new name, or an OME-Zarr to replace).
    width, depth : float
        Extent across the curve along ``N_φ`` (the CPR's columns) and ``B_φ``, mm.
    pixel_size : float, optional
        Default: the volume's smallest voxel spacing.
    angle, up, order
        As in :func:`napari_curved_sections.straighten_volume`.

    Returns
    -------
    run : callable
        A generator function: each step writes one row block and yields ``(done,
        total)``; it returns the :class:`pathlib.Path` written.
    total : int
        Its number of steps.

    Raises
    ------
    ValueError, TypeError
        Bad layers, options or path (before anything is written).
    """
    viewer = _unwrap(viewer)
    curve_layer, volume_layer = _layer(viewer, curve_layer), _layer(viewer, volume_layer)
    out = _export_path(path)
    source = state_of(viewer).volume_source(volume_layer)
    curve = curve_from_layer(curve_layer)
    px = float(pixel_size or source.voxel_size)
    volume = straighten_volume(
        curve, source.array, width=width, depth=depth, pixel_size=px, up=up,
        angle=float(angle), order=order, **source.transform,
    )  # fmt: skip
    meta = {
        "curve_layer": curve_layer.name,
        "volume_layer": volume_layer.name,
        "width": float(width),
        "depth": float(depth),
        "angle": float(angle),
    }

    def run():
        yield from export_blocks(out, volume, units=short_unit(volume_layer), metadata=meta)
        return out

    return run, len(volume.data.chunks[0])


def export_straightened_volume_layer(viewer, curve_layer, volume_layer, path, **options):
    """Write the straightened volume of a curve to an OME-Zarr now (blocking; the console's
    form of :func:`straightened_volume_export`, same arguments). Returns the path."""
    run, _ = straightened_volume_export(viewer, curve_layer, volume_layer, path, **options)
    gen = run()
    while True:
        try:
            next(gen)
        except StopIteration as stop:
            return stop.value
