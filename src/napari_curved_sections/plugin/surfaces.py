"""Live links: marker-curve layers + parameters + a volume layer → a textured Surface layer.

Data flow of one rebuild (:func:`compute_surface`, pure, runs in a worker thread)::

    curve points (world) ──MarkerCurve──► RuledSurface / CoonsSurface (core geometry)
        ──regular (u, v) grid at the target spacing──► (vertices, faces, uv)
        ──core ``sample`` with the volume layer's scale/translate/affine──► vertex values

The Surface layer gets ``(vertices, faces, values)`` in world coordinates with the volume
layer's colormap and contrast limits (kept in sync); for an RGB volume the sampled colours
are the layer's ``vertex_colors`` (RGBA, stretched by the volume's contrast limits and
gamma like napari draws the RGB image, :func:`surface_layer_data`) and the values are the
inside mask (napari reads (V, 3) values as three time points). What is drawn *is* the volume at
the surface, at the volume's resolution (vertex spacing = the smallest voxel spacing
divided by ``resolution``). The mesh is a regular ``nu × nv`` grid, vertex ``i * nv + j``
at ``(u_i, v_j)``: ``values.reshape(nu, nv)`` is the ``(u, v)`` texture atlas, which the
flat views reuse without reading the volume again.

:class:`SurfaceLink` keeps that up to date: edits of the curves or parameters schedule a
rebuild — throttled to one start per :data:`REBUILD_DEBOUNCE_MS` (a
single-shot ``QTimer``; an isolated edit starts at once), off the UI thread
(``napari.qt.threading.create_worker``), one worker at a time with later edits coalesced,
results tagged with a generation number so a stale one is never drawn. Once an edit has
redrawn its curve, the UI waits briefly (:data:`SETTLE_WAIT_MS`) for the
rebuild that edit started, so curve and surface reach the screen in one frame. A failed live
rebuild (e.g. a curve edited down to one point) shows a warning and leaves the last good
surface on screen.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .._constants import METADATA_KEY
from ..geometry.meshes import build_surface, grid_shape_for_spacing
from ..sampling.colour import vertex_colours
from ._util import unwrap
from .curves import world_points
from .metadata import SurfaceMeta
from .state import state_of, states
from .volume import VolumeSource, follow_frames
from .worker import SingleWorker

#: debounce window of live rebuilds (ms): at most one rebuild starts per window
REBUILD_DEBOUNCE_MS = 50
#: after an edit redrew its curve, how long (ms) the UI waits for the rebuild that edit
#: started, so curve and surface reach the screen in the same frame
SETTLE_WAIT_MS = 100
#: delay (ms) of an asynchronous first build's worker: a 0 ms timer fires before the new
#: layer's first frame (which Qt paints on a later turn), this one after it
FIRST_FRAME_MS = 40

__all__ = [
    "SurfaceInputs",
    "SurfaceLink",
    "SurfaceResult",
    "compute_surface",
    "get_link",
    "surface_layer_data",
]

# vertex count above which a rebuild shows a progress bar
_PROGRESS_VERTICES = 100_000


@dataclass(frozen=True)
class SurfaceInputs:
    """Everything one rebuild needs, snapshotted on the UI thread.

    Attributes
    ----------
    kind : {"ruled", "coons"}
    curves : tuple of ndarray (n_i, 3)
        World control points of each curve, in surface order.
    volume : VolumeSource
    width, theta : float
        Ruled surfaces only: width (world units) and ruling rotation (degrees).
    resolution : float
        Vertices per smallest voxel spacing (1 = the volume's resolution).
    order : {0, 1}
        Texture interpolation: nearest or trilinear.
    generation : int
        Tag of the rebuild (larger = newer).
    """

    kind: str
    curves: tuple
    volume: VolumeSource
    width: float = 40.0
    theta: float = 0.0
    resolution: float = 1.0
    order: int = 1
    generation: int = 0

    @property
    def spacing(self) -> float:
        """Target vertex spacing in world units."""
        return self.volume.voxel_size / self.resolution


@dataclass
class SurfaceResult:
    """Output of :func:`compute_surface`.

    Attributes
    ----------
    surface : RuledSurface or CoonsSurface
    vertices : ndarray (V, 3) float32, world ``(z, y, x)``
    faces : ndarray (F, 3) int
    uv : ndarray (V, 2)
    shape : (nu, nv)
    values : ndarray (V,) or (V, C)
        The volume sampled at the vertices (``fill_value`` outside).
    mask : ndarray (V,) bool
        Inside the volume.
    warnings : list of str
        Messages to tell the user (merged duplicates, straight directrix, reversed curves).
    inputs : SurfaceInputs
    """

    surface: object
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    shape: tuple
    values: np.ndarray
    mask: np.ndarray
    warnings: list = field(default_factory=list)
    inputs: SurfaceInputs | None = None

    @property
    def atlas(self) -> np.ndarray:
        """The per-vertex texture as a ``(nu, nv[, C])`` image over the parameter grid."""
        return self.values.reshape(*self.shape, *self.values.shape[1:])


def compute_surface(
    inputs: SurfaceInputs, fill_value: float = 0.0, *, texture: bool = True
) -> SurfaceResult:
    """One full rebuild: geometry, mesh and texture (pure; safe in a worker thread).

    Parameters
    ----------
    inputs : SurfaceInputs
    fill_value : float
        Texture value outside the volume.
    texture : bool
        False skips sampling (values all ``fill_value``, mask all False): the geometry
        check and placeholder of an asynchronous first build.

    Returns
    -------
    SurfaceResult
    """
    surface, messages = build_surface(
        inputs.kind, inputs.curves, width=inputs.width, theta=inputs.theta
    )
    nu, nv = grid_shape_for_spacing(surface, inputs.spacing)
    verts, faces, uv = surface.mesh(nu, nv)
    # sample at exactly the float32 vertices napari draws (nearest rounding must agree)
    verts = verts.astype(np.float32)
    if texture:
        values, mask = inputs.volume.sample(verts, order=inputs.order, fill_value=fill_value)
    else:
        c = inputs.volume.channels
        values = np.full((len(verts),) if c is None else (len(verts), c), fill_value, float)
        mask = np.zeros(len(verts), dtype=bool)
    return SurfaceResult(
        surface=surface,
        vertices=verts,
        faces=faces,
        uv=uv,
        shape=(nu, nv),
        values=values,
        mask=mask,
        warnings=messages,
        inputs=inputs,
    )


class SurfaceLink:
    """A Surface layer kept equal to the surface of its curve layers and volume layer.

    Made by ``viewer_api.add_ruled_surface`` / ``add_coons_surface``, held by the viewer's
    :class:`~.state.ViewerState` (``links``); find it again with :func:`get_link`.

    Attributes
    ----------
    viewer : napari.Viewer
    layer : napari.layers.Surface
    curve_layers : list of napari.layers.Points
    volume_layer : napari.layers.Image
    kind : {"ruled", "coons"}
    params : dict
        ``width``, ``theta``, ``resolution``, ``order``.
    result : SurfaceResult or None
        The last result drawn (``result.surface`` is the core surface object).
    events : napari.utils.events.EmitterGroup
        ``rebuilt(value=SurfaceResult)`` after a result is drawn, ``failed(value=str)``.
    """

    def __init__(self, viewer, layer, kind, curve_layers, volume_layer, params):
        from napari.utils.events import EmitterGroup

        self.viewer = viewer
        self.layer = layer
        self.kind = kind
        self.curve_layers = list(curve_layers)
        self.volume_layer = volume_layer
        self.params = dict(params)
        self.result: SurfaceResult | None = None
        self.events = EmitterGroup(source=self, rebuilt=None, failed=None)
        self.live = True
        self._generation = 0
        self._applied = -1
        self._dirty = False
        self._jobs = SingleWorker(self._apply, self._fail, self._finished, warm=self.warm_stages)
        self._last_start = 0.0
        self._last_error: str | None = None
        self._timer = None
        self._fresh = False  # the running rebuild was started by the current edit

    # ---- inputs -----------------------------------------------------------------------
    def snapshot(self) -> SurfaceInputs:
        """The current inputs, read from the layers (UI thread); ``ValueError`` if invalid."""
        curves = []
        for ly in self.curve_layers:
            pts = world_points(ly)
            if len(pts) < 2:
                raise ValueError(
                    f"curve {ly.name!r} has {len(pts)} point(s); a surface needs at least 2 "
                    "per curve"
                )
            curves.append(pts)
        self._generation += 1
        return SurfaceInputs(
            kind=self.kind,
            curves=tuple(curves),
            volume=state_of(self.viewer).volume_source(self.volume_layer),
            width=float(self.params.get("width", 40.0)),
            theta=float(self.params.get("theta", 0.0)),
            resolution=float(self.params.get("resolution", 1.0)),
            order=int(self.params.get("order", 1)),
            generation=self._generation,
        )

    def warm_stages(self) -> list[str] | None:
        """The first-use warm-up stages a rebuild needs (this volume's dtype); None when
        the volume is unusable (the rebuild reports that itself)."""
        try:
            return VolumeSource.from_layer(self.volume_layer).warm_stages("build")
        except ValueError:
            return None

    def fill_value(self) -> float:
        """Texture value outside the volume: the lower contrast limit (drawn black)."""
        return float(self.volume_layer.contrast_limits[0])

    # ---- rebuilding -------------------------------------------------------------------
    def set_params(self, **params) -> None:
        """Change ``width``, ``theta``, ``resolution`` or ``order`` and schedule a rebuild."""
        unknown = set(params) - {"width", "theta", "resolution", "order"}
        if unknown:
            raise ValueError(f"unknown surface parameter(s) {sorted(unknown)}")
        self.params.update(params)
        self.schedule()

    def rebuild(self) -> SurfaceResult:
        """Rebuild now, on the calling thread, and draw the result (raises on bad input)."""
        result = compute_surface(self.snapshot(), self.fill_value())
        self._apply(result)
        return result

    def schedule(self, *_args) -> None:
        """Ask for a rebuild soon, off the UI thread (throttled, coalesced)."""
        self._fresh = False  # set again only if this request launches a rebuild now
        if not self.live:
            return
        self._dirty = True
        if self._jobs.running:
            return  # started again when the running one finishes
        timer = self._ensure_timer()
        if timer.isActive():
            return
        wait = REBUILD_DEBOUNCE_MS - (time.perf_counter() - self._last_start) * 1000.0
        if wait <= 0:
            # an isolated edit starts now: a 0 ms timer would only fire after the repaint
            # the edit itself triggers (a whole frame on software OpenGL)
            self._launch()
            self._fresh = self._jobs.running
            return
        timer.start(int(wait))

    def schedule_after_frame(self) -> None:
        """Ask for a rebuild that starts after the next frame is drawn (:attr:`busy` at
        once): a new layer's first frame and the rebuild's worker then do not share the
        CPU."""
        from ._qt.events import call_soon

        self._dirty = True
        call_soon(self.schedule, FIRST_FRAME_MS)

    @property
    def busy(self) -> bool:
        """True while a rebuild is pending or running."""
        timer_on = self._timer is not None and self._timer.isActive()
        return bool(self._dirty or self._jobs.running or timer_on)

    def wait(self, timeout: float = 30.0) -> bool:
        """Process Qt events until no rebuild is pending (console/tests); True if idle."""
        from ._qt.events import wait_until

        return wait_until(lambda: not self.busy, timeout, nap=0.002)

    def _ensure_timer(self):
        if self._timer is None:
            from ._qt.events import restartable_timer

            self._timer = restartable_timer(self._launch)
        return self._timer

    def _launch(self) -> None:
        if not self._dirty or self._jobs.running or not self.live:
            return
        self._dirty = False
        try:
            inputs = self.snapshot()
        except ValueError as exc:
            self._fail(str(exc))
            return
        self._last_start = time.perf_counter()
        big = self.result is not None and self.result.vertices.shape[0] > _PROGRESS_VERTICES
        self._jobs.start(
            compute_surface,
            inputs,
            self.fill_value(),
            progress=f"rebuilding {self.layer.name}" if big else None,
        )

    def settle(self, curve_layer=None, timeout_ms: float | None = None) -> None:
        """Draw the rebuild the current edit started, if it ends within ``timeout_ms``.

        Called once the edit has redrawn its curve: instead of a frame with the new curve
        and the old surface, then another frame (on software OpenGL a frame costs more
        than a rebuild), both land in one. Only a rebuild launched by this very edit is
        waited for, so a continuous drag waits at most once per throttle window, and not
        at all when the previous rebuild took longer than the wait.

        Parameters
        ----------
        curve_layer : napari.layers.Points, optional
            The edited curve; nothing happens if this surface does not depend on it.
        timeout_ms : float, optional
            Longest wait; default :data:`SETTLE_WAIT_MS`.
        """
        fresh, self._fresh = self._fresh, False
        if not fresh or not self._jobs.running:
            return
        if curve_layer is not None and not any(curve_layer is ly for ly in self.curve_layers):
            return
        wait = SETTLE_WAIT_MS if timeout_ms is None else timeout_ms
        if self._jobs.last_ms is not None and self._jobs.last_ms > wait:
            return  # this surface rebuilds slower than the wait: do not stall the UI
        result = self._jobs.wait_result(wait / 1000.0)
        if result is not None:
            self._apply(result)  # the worker's own delivery is then stale

    def _finished(self) -> None:
        if self._dirty:
            self.schedule()

    def _fail(self, message: str) -> None:
        from .feedback import notify

        if message != self._last_error:
            notify("warning", f"{self.layer.name}: not updated — {message}")
        self._last_error = message
        self.events.failed(value=message)

    def _apply(self, result: SurfaceResult) -> None:
        gen = result.inputs.generation if result.inputs is not None else self._generation
        if gen <= self._applied or self.layer not in self.viewer.layers:
            return  # stale (a newer result is on screen) or the layer is gone
        self._applied = gen
        self._last_error = None
        self.result = result
        data, colours = surface_layer_data(result, self.volume_layer)
        if colours is None:
            if self.layer.vertex_colors is not None:
                self.layer.vertex_colors = None
            self.layer.data = data
        else:
            # one slice and redraw for the mesh and its colours (napari would otherwise
            # slice the new mesh with the old colours, whose length may differ)
            with self.layer._block_refresh():
                self.layer.data = data
            self.layer.vertex_colors = colours
        self.layer.contrast_limits = self.volume_layer.contrast_limits
        self.metadata(result).write(self.layer)
        self.events.rebuilt(value=result)

    def metadata(self, result: SurfaceResult | None = None) -> SurfaceMeta:
        """The :class:`SurfaceMeta` describing ``result`` (default: the current one)."""
        result = result or self.result
        inputs = result.inputs
        return SurfaceMeta(
            kind=self.kind,
            curve_layers=[ly.name for ly in self.curve_layers],
            volume_layer=self.volume_layer.name,
            control_points=[c.tolist() for c in inputs.curves],
            width=inputs.width if self.kind == "ruled" else None,
            theta=inputs.theta if self.kind == "ruled" else None,
            reversed=[bool(r) for r in getattr(result.surface, "reversed", [])],
            spacing=inputs.spacing,
            order=inputs.order,
            mesh_shape=result.shape,
        )

    # ---- wiring -----------------------------------------------------------------------
    def connect(self) -> None:
        """Follow the curves, the volume's data/transform and its colormap/contrast."""
        vol = self.volume_layer
        vol.events.colormap.connect(self._sync_colormap)
        vol.events.contrast_limits.connect(self._sync_colormap)
        vol.events.gamma.connect(self._sync_colormap)
        for name in ("data", "scale", "translate", "affine", "rotate", "shear"):
            getattr(vol.events, name).connect(self.schedule)
        # a time series: rebuild on the frame the time slider shows
        self._unfollow = follow_frames(self.viewer, vol, self.schedule)

    def disconnect(self) -> None:
        """Stop following (the Surface layer keeps its last state)."""
        self.live = False
        vol = self.volume_layer
        for name in ("colormap", "contrast_limits", "gamma"):
            getattr(vol.events, name).disconnect(self._sync_colormap)
        for name in ("data", "scale", "translate", "affine", "rotate", "shear"):
            getattr(vol.events, name).disconnect(self.schedule)
        getattr(self, "_unfollow", lambda: None)()
        if self._timer is not None:
            self._timer.stop()

    def on_curve_changed(self, curve_layer) -> None:
        """Curve-manager callback: rebuild when one of this surface's curves changed."""
        if any(curve_layer is ly for ly in self.curve_layers):
            self.schedule()

    def _sync_colormap(self, event=None) -> None:
        if self.result is not None and self.volume_layer.rgb:
            self.layer.vertex_colors = surface_layer_data(self.result, self.volume_layer)[1]
            return
        self.layer.colormap = self.volume_layer.colormap
        self.layer.contrast_limits = self.volume_layer.contrast_limits
        self.layer.gamma = self.volume_layer.gamma


def get_link(surface_layer) -> SurfaceLink:
    """The live :class:`SurfaceLink` of a Surface layer made by this plugin.

    Raises
    ------
    ValueError
        The layer has no live link (not made here, or its inputs were removed).
    """
    surface_layer = unwrap(surface_layer)
    key = getattr(surface_layer, "unique_id", None)
    link = next((s.links[key] for s in states() if key in s.links), None)
    if link is None:
        raise ValueError(
            f"layer {getattr(surface_layer, 'name', surface_layer)!r} has no live surface "
            "link; build it with add_ruled_surface / add_coons_surface"
        )
    return link


def surface_layer_data(result: SurfaceResult, volume_layer) -> tuple[tuple, np.ndarray | None]:
    """The Surface layer's ``(vertices, faces, values)`` and ``vertex_colors`` of a result.

    A scalar volume gives its samples as values and no colours; an RGB volume gives the
    inside mask as values and its samples as RGBA colours (see the module docstring).
    """
    if not getattr(volume_layer, "rgb", False):
        return (result.vertices, result.faces, result.values), None
    colours = vertex_colours(
        result.values, volume_layer.contrast_limits, volume_layer.gamma, result.mask
    )
    return (result.vertices, result.faces, result.mask.astype(np.float32)), colours


def surface_layer_kwargs(volume_layer, name: str, meta: SurfaceMeta | None) -> dict:
    """Keyword arguments of a new Surface layer textured like ``volume_layer`` (``meta``
    None: written by the first rebuild)."""
    return {
        "name": name,
        "colormap": volume_layer.colormap,
        "contrast_limits": volume_layer.contrast_limits,
        "gamma": volume_layer.gamma,
        "shading": "none",
        "units": volume_layer.units[-3:],
        "metadata": {} if meta is None else {METADATA_KEY: meta.to_metadata()},
    }
