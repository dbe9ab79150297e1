"""The controller of a flat view: renders off the UI thread, drags, the live registry."""

from __future__ import annotations

import dataclasses
import itertools
import time

import numpy as np

from ...flatten.orientation import flat_axes
from ...flatview import FlatResult, FlatView
from ...spec import APPLIES, FlattenSpec
from .._qt.turns import Turns
from .._util import unwrap as _unwrap
from ..metadata import FlatViewMeta
from ..state import state_of, states
from ..surfaces import get_link
from ..volume import follow_frames
from ..worker import SingleWorker
from .channels import Channels, channel_source
from .drawing import Drawing, prepare
from .gpu_frame import GpuFrame, frame_result
from .picking import Picking
from .tools import Tools

_IDS = itertools.count(1)
# full render after an orientation change stops for this long (ms)
_SETTLE_MS = 250


def flat_view_of(layer) -> FlatViewController:
    """The live controller behind a flat-view layer (or a Surface layer it flattens).

    Raises
    ------
    ValueError
        The layer is not a flat-view layer, or its view was closed.
    """
    layer = _unwrap(layer)
    live = [ctl for state in states() for ctl in state.flat_views]
    for ctl in live:
        if ctl.surface_layer is layer:
            return ctl
    meta = FlatViewMeta.from_layer(layer)
    ctl = next((c for c in live if c.view_id == meta.view_id), None)
    if ctl is None:
        raise ValueError(
            f"layer {layer.name!r}: its flat view ({meta.view_id}) is closed; flatten the "
            f"surface {meta.surface_layer!r} again"
        )
    return ctl


def measure_layer(layer, index: int = -1, *, notify: bool = True) -> dict | None:
    """Measure shape ``index`` of a Shapes layer drawn on a flat view.

    With ``notify`` (the default) a layer with no flat-view link, a degenerate shape or
    one off the surface gives an error notification and None (nothing is changed);
    otherwise the ``ValueError`` is raised.
    """
    try:
        return flat_view_of(layer).measure(layer, index)
    except ValueError as exc:  # MeasurementError is a ValueError
        if not notify:
            raise
        from ..feedback import notify

        notify("error", f"measurement not made: {exc}")
        return None


class FlatViewController(Drawing, Channels, Tools, Picking):
    """A surface's flat view in the flat canvas, linked both ways to the 3D viewer.

    Parameters
    ----------
    viewer : napari.Viewer
        The main viewer (volume, slice, 3D).
    surface_layer : napari.layers.Surface
        A textured surface made by this plugin (it has a live ``SurfaceLink``).
    flat_viewer : napari.components.ViewerModel
        The flat canvas's model.
    spec : FlattenSpec, optional
        Default: parallel planes at the volume's voxel size.
    preview_factor : float
        Drag frames are rasterized at this multiple of the pixel size.
    channels : sequence of napari.layers.Image, optional
        Other channels of the surface's volume (napari ``channel_axis`` layers: same
        shape, dtype and transform), sampled with it and drawn as ``"channel <k>"``
        layers (see :mod:`.channels`).

    Attributes
    ----------
    view : FlatView
    result : FlatResult or None
        What the layers show.
    layers : dict
        ``kind -> layer`` in the flat viewer (see the module docstring).
    anchor : ndarray (2,)
        Flat canvas position of flat ``(0, 0)``.
    measurements : list of dict
        Rows of the measurement table.
    gpu_frame : GpuFrame
        Draws drag frames as the textured flat mesh (the image layer is hidden meanwhile).
    events : EmitterGroup
        ``rendered(value=FlatResult)``, ``roi(value=dict)``, ``measured(value=dict)``,
        ``picked(value=dict)``, ``failed(value=str)``.
    """

    def __init__(
        self,
        viewer,
        surface_layer,
        flat_viewer,
        *,
        spec: FlattenSpec | None = None,
        preview_factor: float = 1.0,
        channels=(),
    ):
        from napari.utils.events import EmitterGroup

        self.viewer = _unwrap(viewer)
        link = get_link(surface_layer)
        if link.result is None:
            raise ValueError(f"surface {link.layer.name!r} has not been built yet")
        self.link = link
        self.surface_layer = link.layer
        self.volume_layer = link.volume_layer
        self.channel_layers = list(channels)
        if self.channel_layers:
            self.source = channel_source(self.volume_layer, self.channel_layers)
        else:
            self.source = state_of(self.viewer).volume_source(self.volume_layer)
        if spec is None:
            spec = FlattenSpec(pixel_size=self.source.voxel_size, order=link.result.inputs.order)
        self.view = FlatView(
            link.result.surface,
            self.source.array,
            spec=spec,
            fill_value=link.fill_value(),
            preview_factor=preview_factor,
            **self.source.transform,
        )
        self.flat_viewer = flat_viewer
        self.view_id = f"flat-{next(_IDS)}"
        self.name = self.surface_layer.name
        self.result: FlatResult | None = None
        self.layers: dict = {}
        self.anchor = np.zeros(2)
        self.measurements: list[dict] = []
        self.roi_report: dict | None = None
        self.events = EmitterGroup(
            source=self, rendered=None, roi=None, measured=None, picked=None, failed=None
        )
        self.frame_times: list[float] = []
        self._gen = 0
        self._applied = -1
        self._jobs = SingleWorker(
            lambda out: self._apply(*out, staged=True),
            self._fail,
            self._finished,
            warm=self.warm_stages,
        )
        # the first frame's layers are added one per event-loop turn (a worker's result),
        # so are the canvas's docking and the first request (flatten_surface); a result
        # arriving meanwhile waits in _stashed
        self.turns = Turns(self._turns_done)
        self._stashed: tuple | None = None
        self._pending: dict | None = None
        self._roi_pending = None
        self._uv_index = None
        self._last_flipped = -1
        self._settle = None
        self.pick_xy = None  # flat (row, col) of the last pick, drawn with the focus
        self._hidden: dict = {}
        # overlays off except the boundary (the flat canvas's toggles change them)
        self.overlay_shown = {"directions": False, "lines": False, "boundary": True}
        self.gpu_frame = GpuFrame(self)
        state_of(self.viewer).flat_views.append(self)
        self._connect_main()
        self._unfollow = follow_frames(self.viewer, self.volume_layer, self._on_frame)

    def _on_frame(self) -> None:
        """The time slider shows another frame of the volume: flatten that one (the view
        keeps its spec; its caches are rebuilt for the new frame)."""
        if self.channel_layers:
            self.source = channel_source(self.volume_layer, self.channel_layers)
        else:
            self.source = state_of(self.viewer).volume_source(self.volume_layer)
        self.view = dataclasses.replace(self.view, volume=self.source.array)
        self.request(False)

    # ---- rendering --------------------------------------------------------------------
    @property
    def spec(self) -> FlattenSpec:
        """The spec of the last request (what the next full render uses)."""
        return self.view.spec

    @property
    def orientation(self) -> dict:
        """Anatomical directions of the flat image's axes at the focus.

        ``{"row": (3,), "col": (3,), "labels": (str, str)}``: unit world ``(z, y, x)``
        vectors of +row and +col (flat -> 3D Jacobian of the focus face) and the letter of
        each one's dominant direction (S/I, A/P, R/L; world is (S, A, R)).

        Raises
        ------
        ValueError
            Nothing rendered yet, or the focus is off the flat mesh.
        """
        if self.result is None:
            raise ValueError(f"{self.name}: the flat view has not been rendered yet")
        return flat_axes(self.result.flat)

    @property
    def busy(self) -> bool:
        """True while a render runs or waits."""
        return bool(
            self._jobs.running
            or self._pending is not None
            or self.turns.pending
            or self._stashed is not None
        )

    def render_now(
        self, preview: bool = False, *, anchor_at=None, spec=None, **changes
    ) -> FlatResult:
        """Render on the calling thread and draw (console, tests, benchmarks).

        Parameters
        ----------
        preview : bool
            Drag frame (coarse, atlas texture) or exact render.
        anchor_at : (float, float), optional
            Flat-canvas position where the focus should be drawn.
        spec : FlattenSpec, optional
            A whole new spec (default: the current one).
        **changes
            :class:`FlattenSpec` fields to change.
        """
        self.turns.flush()  # a staged first frame (and what it stashed) is drawn first
        self._gen += 1
        spec = self.view.spec if spec is None else FlattenSpec.validated(spec)
        result = self._render(preview, spec.replace(**changes))
        self._apply(result, self._gen, anchor_at)
        return result

    def request(self, preview: bool = False, *, anchor_at=None, spec=None, **changes) -> None:
        """Ask for a render off the UI thread (merged with a waiting one, latest wins)."""
        base = self.view.spec if spec is None else FlattenSpec.validated(spec)
        base.replace(**changes)  # validate now, on the caller's thread
        self._gen += 1
        job = self._pending or {"changes": {}}
        if spec is not None:
            job["spec"] = base
            job["changes"] = {}
        job["changes"].update(changes)
        job.update(gen=self._gen, preview=preview, anchor_at=anchor_at)
        self._pending = job
        if not self._jobs.running:
            self._start()

    def wait(self, timeout: float = 60.0) -> bool:
        """Process Qt events until no render is running or waiting; True if idle."""
        from .._qt.events import wait_until

        wait_until(lambda: not (self.busy or self._settle_active()), timeout, nap=0.002)
        return not self.busy

    def _settle_active(self) -> bool:
        return self._settle is not None and self._settle.isActive()

    def _start(self) -> None:
        job, self._pending = self._pending, None
        try:
            spec = job.get("spec", self.view.spec).replace(**job["changes"])
        except ValueError as exc:
            self._fail(str(exc))
            return
        self.view.spec = spec
        self._jobs.start(self._compute, job["gen"], job["preview"], spec, job["anchor_at"])

    def _compute(self, gen, preview, spec, anchor_at):
        result = self._render(preview, spec)
        # a full render's distortion map and overlay paths are made here too, off the UI
        prepared = None if result.preview else prepare(result)
        return result, gen, anchor_at, prepared

    def warm_stages(self) -> list[str]:
        """The first-use warm-up stages a render needs (flattening, this volume's dtype)."""
        spec = self.view.spec
        method = "roi" if spec.method == "parallel" and spec.roi is not None else spec.method
        return self.source.warm_stages("flatten", method=method)

    def _render(self, preview: bool, spec: FlattenSpec) -> FlatResult:
        # a drag frame leaves its pixels to the GPU (gpu_frame), rasterized only on demand
        if preview:
            return frame_result(self.view, spec)
        return self.view.render(spec=spec)

    def _finished(self) -> None:
        if self._pending is not None:
            self._start()

    def _fail(self, message: str) -> None:
        from ..feedback import notify

        self._roi_pending = None
        notify("error", f"{self.name} flat view: not updated — {message}")
        self.events.failed(value=message)

    def _turns_done(self) -> None:
        stashed, self._stashed = self._stashed, None
        if stashed is not None:
            self._apply(*stashed, staged=True)

    def _apply(
        self, result: FlatResult, gen: int, anchor_at=None, prepared=None, *, staged=False
    ) -> None:
        """Draw ``result`` (of request ``gen``); ``staged``: a first frame adds its layers
        over several event-loop turns (a worker's result; a synchronous render draws at
        once)."""
        if gen <= self._applied:
            return  # stale: a newer result is on screen
        if self.turns.pending:  # the first frame is still being drawn: this one follows
            if self._stashed is None or gen > self._stashed[1]:
                self._stashed = (result, gen, anchor_at, prepared)
            return
        self._applied = gen
        t0 = time.perf_counter()
        if anchor_at is not None and result.flat.focus_xy is not None:
            pre = self.undisplayed(anchor_at)  # the layers' frame, before the display turn
            self.anchor = pre - np.asarray(result.flat.focus_xy)
        self.result = result
        self._uv_index = None
        self._draw(result, staged=staged, prepared=prepared)
        if self.turns.pending:
            self.turns.add(lambda: self._applied_tail(result, t0))
        else:
            self._applied_tail(result, t0)

    def _applied_tail(self, result: FlatResult, t0: float) -> None:
        if not result.preview:
            self._check_flipped(result)
            if self._roi_pending is not None:
                roi_uv, before = self._roi_pending
                self._roi_pending = None
                after = self.view.roi_report(result, roi_uv)
                self.roi_report = {"before": before, "after": after}
                self.events.roi(value=self.roi_report)
        self.frame_times.append(time.perf_counter() - t0)
        self.events.rendered(value=result)

    def _check_flipped(self, result: FlatResult) -> None:
        n = result.n_flipped
        if n and n != self._last_flipped:
            from ..feedback import notify

            notify(
                "warning",
                f"{self.name}: {n} folded-over triangle(s) in the {result.spec.method} "
                "flat view (red on the distortion map); the surface is too curved for this "
                "method or focus — try another focus, orientation or the radial method",
            )
        self._last_flipped = n

    # ---- events -----------------------------------------------------------------------
    def _connect_main(self) -> None:
        self.viewer.mouse_drag_callbacks.append(self._on_main_click)

    def close(self, *, remove_layers: bool = True) -> None:
        """Stop following the 3D viewer and remove the flat layers (unless the whole
        canvas is being cleared anyway: ``remove_layers=False``)."""
        self.turns.cancel()
        self._stashed = None
        self.closed = True
        self._click_move = None
        canvas = state_of(self.viewer).live_canvas
        if canvas is not None and not canvas.updatesEnabled():
            canvas.setUpdatesEnabled(True)  # closed before its docking's paint turn
        if self._on_main_click in self.viewer.mouse_drag_callbacks:
            self.viewer.mouse_drag_callbacks.remove(self._on_main_click)
        self._unfollow_mouse()
        self._unfollow()
        fv = self.flat_viewer
        for ly in self.layers.values() if remove_layers else ():
            if ly in fv.layers:
                fv.layers.remove(ly)
        self._remove_pick_marker()
        self.layers.clear()
        self.gpu_frame.remove()
        views = state_of(self.viewer).flat_views
        if self in views:
            views.remove(self)

    def _on_focus_drag(self, layer, event):
        """Drag near the focus point: preview frames while moving, exact on release."""
        if self.result is None or len(layer.data) == 0:
            return
        focus_canvas = self.canvas_point(layer.data[0])
        grab = 4 * self.result.image.pixel_size + layer.size.max() if len(layer.size) else 0
        if np.hypot(*(np.asarray(event.position)[-2:] - focus_canvas)) > grab:
            return
        yield
        last = None
        while event.type == "mouse_move":
            last = np.asarray(event.position)[-2:]
            self.drag_to(last, preview=True)
            yield
        if last is not None:
            self.drag_to(last, preview=False)

    def drag_to(self, canvas_pos, *, preview: bool, sync: bool = False) -> bool:
        """Move the focus to the surface point under a flat-canvas position.

        Returns False (and keeps the view) when the position is off the surface or the
        method has no focus (the ruled unroll is exact everywhere).
        """
        if self.spec.method not in APPLIES["focus"]:
            return False
        uv, inside = self.result.flat.to_uv(self.flat_point(canvas_pos)[None])
        if not inside[0]:
            return False
        focus = (float(uv[0, 0]), float(uv[0, 1]))
        change = {"focus": focus, "roi": None}  # a dragged focus replaces the ROI's
        if sync:
            self.render_now(preview, anchor_at=canvas_pos, **change)
        else:
            self.request(preview, anchor_at=canvas_pos, **change)
        return True

    def set_angle(self, angle: float) -> None:
        """Rotate the orientation — ``phi`` of parallel planes, ``reference`` of radial
        planes (degrees): a preview frame now, the exact frame once it settles."""
        field = "reference" if self.spec.method == "radial" else "phi"
        self.request(True, **{field: float(angle)})
        if self._settle is None:
            from .._qt.events import restartable_timer

            self._settle = restartable_timer(lambda: self.request(False))
        self._settle.start(_SETTLE_MS)
