"""The flat view of a surface, linked to 3D: :class:`FlatViewController`.

One controller owns a core :class:`~napari_curved_sections.flatview.FlatView` (surface of
a :class:`~.surfaces.SurfaceLink`, the volume of its Image layer) and the layers that
show it in a *flat* ``ViewerModel`` (the docked flat canvas, :mod:`.flat_canvas`):

==============  ==========  ==========================================================
layer           type        content
==============  ==========  ==========================================================
``<s> flat``    Image       the flattened texture, ``scale = pixel size`` (true scale bar)
``<s> D``       Image       distortion map, grayscale, black = 1, contrast ``[1, max]``
``<s> folded``  Image       flipped (folded-over) triangles, red, additive
``<s> D dir``   Vectors     main distortion direction on a regular subsample
``<s> lines``   Shapes      lines of distance preservation (subsampled paths)
``<s> edge``    Shapes      boundary of the flat mesh and the reference curve
``<s> focus``   Points      the focus: drag it to re-flatten
``<s> ROI``     Shapes      draw a closed shape: re-flatten with the ROI-optimal plane
``<s> measure`` Shapes      draw lines/paths/shapes: lengths and areas on the surface
==============  ==========  ==========================================================

Coordinates: flat ``(row, col)`` world units (the flat mesh's ``xy``); the flat canvas
shows flat point ``p`` at ``anchor + p`` (every layer is translated by ``anchor``), so
while the focus is dragged the new focus stays under the cursor. Each layer carries one
:class:`~.flat_metadata.FlatViewMeta`.

Renders run in a napari thread worker, one at a time; requests made meanwhile are merged
(latest value of each setting wins) and results carry a generation number, so a stale
result is never drawn. Drag frames are ``FlatView.render(preview=True)`` (coarse steps,
atlas texture, no volume read); the release frame is the exact render.
"""

from __future__ import annotations

import contextlib
import itertools
import time

import numpy as np

from .._constants import METADATA_KEY
from ..flatten import _locate
from ..flatview import FlatResult, FlatView
from ..geometry.meshes import barycentric_3d, boundary_loops
from ..measure import MeasurementError, distance_from_focus, enclosed_area, polyline_length
from ..measure.shapes import shape_polygon
from ..spec import FlattenSpec
from ._util import unwrap as _unwrap
from .flat_metadata import FlatViewMeta
from .volume import VolumeSource

__all__ = [
    "FlatViewController",
    "flat_view_of",
    "measure_layer",
]

_VIEWS: dict = {}  # view_id -> FlatViewController
_IDS = itertools.count(1)
# subsampling of the overlays
_MAX_LINES = 14
_LINE_POINTS = 120
_DIR_GRID = 28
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
    for ctl in _VIEWS.values():
        if ctl.surface_layer is layer:
            return ctl
    meta = FlatViewMeta.from_layer(layer)
    ctl = _VIEWS.get(meta.view_id)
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
        from napari.utils.notifications import show_error

        show_error(f"measurement not made: {exc}")
        return None


def _decimate(pts: np.ndarray, n: int) -> np.ndarray:
    if len(pts) <= n:
        return pts
    idx = np.unique(np.linspace(0, len(pts) - 1, n).round().astype(int))
    return pts[idx]


class FlatViewController:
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
    ):
        from napari.utils.events import EmitterGroup

        from .viewer_api import get_link

        self.viewer = _unwrap(viewer)
        link = get_link(surface_layer)
        if link.result is None:
            raise ValueError(f"surface {link.layer.name!r} has not been built yet")
        self.link = link
        self.surface_layer = link.layer
        self.volume_layer = link.volume_layer
        self.source = VolumeSource.from_layer(self.volume_layer)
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
        self._worker = None
        self._pending: dict | None = None
        self._job_anchor: dict = {}
        self._roi_pending = None
        self._uv_index = None
        self._last_flipped = -1
        self._settle = None
        self._pick_layer = None
        self._hidden: dict = {}
        _VIEWS[self.view_id] = self
        self._connect_main()

    # ---- rendering --------------------------------------------------------------------
    @property
    def spec(self) -> FlattenSpec:
        """The spec of the last request (what the next full render uses)."""
        return self.view.spec

    @property
    def busy(self) -> bool:
        """True while a render runs or waits."""
        return self._worker is not None or self._pending is not None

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
        self._gen += 1
        if spec is not None:
            self.view.spec = FlattenSpec.validated(spec)
        result = self.view.render(preview=preview, **changes)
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
        if self._worker is None:
            self._start()

    def wait(self, timeout: float = 60.0) -> bool:
        """Process Qt events until no render is running or waiting; True if idle."""
        from qtpy.QtWidgets import QApplication

        end = time.perf_counter() + timeout
        while (self.busy or self._settle_active()) and time.perf_counter() < end:
            QApplication.processEvents()
            time.sleep(0.002)
        return not self.busy

    def _settle_active(self) -> bool:
        return self._settle is not None and self._settle.isActive()

    def _start(self) -> None:
        from napari.qt.threading import create_worker

        job, self._pending = self._pending, None
        try:
            spec = job.get("spec", self.view.spec).replace(**job["changes"])
        except ValueError as exc:
            self._fail(str(exc))
            return
        self.view.spec = spec
        worker = create_worker(
            self._compute, job["gen"], job["preview"], spec, _start_thread=False
        )
        worker.returned.connect(lambda out, a=job["anchor_at"]: self._apply(*out, a))
        worker.errored.connect(lambda exc: self._fail(str(exc)))
        worker.finished.connect(self._finished)
        self._worker = worker
        worker.start()

    def _compute(self, gen, preview, spec):
        return self.view.render(preview=preview, spec=spec), gen

    def _finished(self) -> None:
        self._worker = None
        if self._pending is not None:
            self._start()

    def _fail(self, message: str) -> None:
        from napari.utils.notifications import show_error

        self._roi_pending = None
        show_error(f"{self.name} flat view: not updated — {message}")
        self.events.failed(value=message)

    def _apply(self, result: FlatResult, gen: int, anchor_at=None) -> None:
        if gen <= self._applied:
            return  # stale: a newer result is on screen
        self._applied = gen
        t0 = time.perf_counter()
        if anchor_at is not None and result.flat.focus_xy is not None:
            self.anchor = np.asarray(anchor_at, float)[-2:] - np.asarray(result.flat.focus_xy)
        self.result = result
        self._uv_index = None
        self._draw(result)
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
            from napari.utils.notifications import show_warning

            show_warning(
                f"{self.name}: {n} folded-over triangle(s) in the {result.spec.method} "
                "flat view (red on the distortion map); the surface is too curved for this "
                "method or focus — try another focus, orientation or the radial method"
            )
        self._last_flipped = n

    # ---- layers -----------------------------------------------------------------------
    def meta(self, kind: str) -> FlatViewMeta:
        """The metadata model of the layer of ``kind`` for the current result."""
        r = self.result
        return FlatViewMeta(
            kind=kind,
            view_id=self.view_id,
            surface_layer=self.surface_layer.name,
            volume_layer=self.volume_layer.name,
            spec=r.spec,
            focus=self.view.focus(r.spec),
            pixel_size=r.image.pixel_size,
            origin=tuple(float(x) for x in r.image.origin),
            anchor=tuple(float(x) for x in self.anchor),
            shape=r.image.shape,
            distortion_mean=float(r.distortion.mean),
            distortion_max=float(r.distortion.max),
            n_flipped=r.n_flipped,
            preview=r.preview,
        )

    def _md(self, kind):
        return {METADATA_KEY: self.meta(kind).to_metadata()}

    def _units(self):
        try:
            unit = str(self.volume_layer.units[-1])
        except (AttributeError, IndexError):
            unit = "mm"
        return (unit, unit)

    def _draw(self, r: FlatResult) -> None:
        fv, img, n = self.flat_viewer, r.image, self.name
        px = img.pixel_size
        img_kw = {"scale": (px, px), "translate": tuple(self.anchor + img.origin)}
        data = np.asarray(img.data, dtype=np.float32)
        first = "image" not in self.layers
        if r.preview and not first:
            self._draw_preview(r, data, img_kw)
            return
        dmap = r.distortion_map.astype(np.float32)
        dmax = float(max(r.distortion.max, 1.0 + 1e-6))
        folded = r.flipped_map.astype(np.float32)
        if first:
            vol = self.volume_layer
            self.layers["image"] = fv.add_image(
                data,
                name=f"{n} flat",
                colormap=vol.colormap,
                contrast_limits=vol.contrast_limits,
                units=self._units(),
                metadata=self._md("image"),
                **img_kw,
            )
            self.layers["distortion"] = fv.add_image(
                dmap,
                name=f"{n} D",
                colormap="gray",
                contrast_limits=(1.0, dmax),
                # additive: black (D = 1) leaves the texture as it is, distortion brightens
                opacity=0.6,
                blending="additive",
                units=self._units(),
                metadata=self._md("distortion"),
                **img_kw,
            )
            self.layers["folded"] = fv.add_image(
                folded,
                name=f"{n} folded",
                colormap="red",
                contrast_limits=(0.0, 1.0),
                blending="additive",
                units=self._units(),
                metadata=self._md("folded"),
                **img_kw,
            )
        else:
            for kind, arr in (("image", data), ("distortion", dmap), ("folded", folded)):
                ly = self.layers[kind]
                ly.data = arr
                ly.scale, ly.translate = img_kw["scale"], img_kw["translate"]
                ly.metadata = {**ly.metadata, **self._md(kind)}
            self.layers["distortion"].contrast_limits = (1.0, dmax)
        self._draw_focus(r, first)
        self._draw_overlays(r, first)
        for kind, shown in self._hidden.items():
            self.layers[kind].visible = shown
        self._hidden.clear()
        for kind in ("roi", "measure", "pick"):
            if kind in self.layers:
                self.layers[kind].translate = tuple(self.anchor)
                self.layers[kind].metadata = {**self.layers[kind].metadata, **self._md(kind)}
        if first:
            self._make_drawing_layers()
            fv.reset_view()

    def _draw_preview(self, r: FlatResult, data, img_kw) -> None:
        """A drag frame: only the texture and the focus move.

        The distortion layers, overlays and drawn shapes (stale until release) are hidden
        for the drag, metadata is written on release (the controller's ``result`` answers
        hover and picks in between). Every napari setter refreshes the layer and
        re-emits layer-list events, so only values that changed are set (measured: the
        redundant setters cost more than the new texture).
        """
        ly = self.layers["image"]
        with _dims_frozen(self.flat_viewer, ly, self.layers.get("focus")):
            ly.data = data
            _set_changed(ly, "scale", img_kw["scale"])
            _set_changed(ly, "translate", img_kw["translate"])
            self._draw_focus(r, False, metadata=False)
        for kind in ("distortion", "folded", "directions", "lines", "boundary", "roi",
                     "measure", "pick"):  # fmt: skip
            other = self.layers.get(kind)
            if other is not None and other.visible:
                self._hidden.setdefault(kind, True)
                other.visible = False

    def _draw_focus(self, r: FlatResult, first: bool, *, metadata: bool = True) -> None:
        pts = np.zeros((0, 2)) if r.flat.focus_xy is None else np.atleast_2d(r.flat.focus_xy)
        if first:
            ly = self.flat_viewer.add_points(
                pts,
                ndim=2,
                name=f"{self.name} focus",
                size=max(r.image.pixel_size * 8, 1e-3),
                face_color="yellow",
                border_color="black",
                symbol="cross",
                translate=tuple(self.anchor),
                metadata=self._md("focus"),
                units=self._units(),
            )
            ly.mouse_drag_callbacks.append(self._on_focus_drag)
            self.layers["focus"] = ly
        else:
            ly = self.layers["focus"]
            if not np.array_equal(np.asarray(ly.data), pts):
                with ly.events.data.blocker():
                    ly.data = pts
            _set_changed(ly, "translate", tuple(self.anchor))
            if metadata:
                ly.metadata = {**ly.metadata, **self._md("focus")}

    def _draw_overlays(self, r: FlatResult, first: bool) -> None:
        flat, img = r.flat, r.image
        tr = tuple(self.anchor)
        # distortion directions on a regular grid of the image's extent
        h, w = img.shape
        step = max(h, w) * img.pixel_size / _DIR_GRID
        rows = np.arange(img.origin[0], img.origin[0] + h * img.pixel_size, step)
        cols = np.arange(img.origin[1], img.origin[1] + w * img.pixel_size, step)
        grid = np.stack(np.meshgrid(rows, cols, indexing="ij"), -1).reshape(-1, 2)
        face, _ = flat.locate(grid)
        ok = face >= 0
        d = r.distortion
        fd = d.per_face[face[ok]]
        good = np.isfinite(fd)
        pos, fd, f = grid[ok][good], fd[good], face[ok][good]
        span = max(d.max - 1.0, 1e-9)
        length = step * 0.9 * np.clip((fd - 1.0) / span, 0.15, 1.0)
        vec = d.direction[f] * length[:, None]
        vectors = np.stack([pos - vec / 2, vec], axis=1) if len(pos) else np.zeros((0, 2, 2))
        lines = [flat.xy[ix] for ix in flat.lines if len(ix) > 1]
        if len(lines) > _MAX_LINES:
            lines = [lines[i] for i in np.linspace(0, len(lines) - 1, _MAX_LINES).astype(int)]
        lines = [_decimate(p, _LINE_POINTS) for p in lines]
        edge = [_decimate(flat.xy[lp], 4 * _LINE_POINTS) for lp in boundary_loops(flat.faces)]
        edge_colors = ["white"] * len(edge)
        if flat.reference is not None and len(flat.reference) > 1:
            edge.append(_decimate(flat.xy[flat.reference], 4 * _LINE_POINTS))
            edge_colors.append("orange")
        lw = max(img.pixel_size * 1.5, 1e-3)
        if first:
            fv = self.flat_viewer
            self.layers["directions"] = fv.add_vectors(
                vectors,
                name=f"{self.name} D dir",
                edge_color="cyan",
                edge_width=lw,
                opacity=0.5,
                vector_style="line",
                translate=tr,
                metadata=self._md("directions"),
                units=self._units(),
            )
            self.layers["lines"] = fv.add_shapes(
                lines,
                shape_type="path",
                name=f"{self.name} lines",
                edge_color="lime",
                edge_width=lw * 0.4,
                opacity=0.35,
                translate=tr,
                metadata=self._md("lines"),
                units=self._units(),
            )
            self.layers["boundary"] = fv.add_shapes(
                edge,
                shape_type="path",
                name=f"{self.name} edge",
                edge_color=edge_colors or "white",
                edge_width=lw * 1.5,
                translate=tr,
                metadata=self._md("boundary"),
                units=self._units(),
            )
            self.layers["lines"].editable = False
            self.layers["boundary"].editable = False
            return
        vl = self.layers["directions"]
        vl.data = vectors
        ll = self.layers["lines"]
        ll.data = lines
        ll.shape_type = "path"
        bl = self.layers["boundary"]
        bl.data = edge
        bl.shape_type = "path"
        if edge:
            bl.edge_color = edge_colors
        for kind in ("directions", "lines", "boundary"):
            ly = self.layers[kind]
            ly.translate = tr
            ly.metadata = {**ly.metadata, **self._md(kind)}

    def _make_drawing_layers(self) -> None:
        fv, lw = self.flat_viewer, max(self.result.image.pixel_size * 1.5, 1e-3)
        roi = fv.add_shapes(
            name=f"{self.name} ROI",
            ndim=2,
            edge_color="magenta",
            face_color="transparent",
            edge_width=lw,
            translate=tuple(self.anchor),
            metadata=self._md("roi"),
            units=self._units(),
        )
        roi.events.data.connect(self._on_roi_data)
        measure = fv.add_shapes(
            name=f"{self.name} measure",
            ndim=2,
            edge_color="yellow",
            face_color="transparent",
            edge_width=lw,
            translate=tuple(self.anchor),
            metadata=self._md("measure"),
            units=self._units(),
        )
        measure.events.data.connect(self._on_measure_data)
        pick = fv.add_points(
            np.zeros((0, 2)),
            ndim=2,
            name=f"{self.name} pick",
            size=max(self.result.image.pixel_size * 6, 1e-3),
            face_color="magenta",
            translate=tuple(self.anchor),
            metadata=self._md("pick"),
            units=self._units(),
        )
        self.layers.update(roi=roi, measure=measure, pick=pick)
        fv.layers.selection.active = self.layers["focus"]
        self.layers["focus"].mode = "pan_zoom"
        fv.mouse_move_callbacks.append(self._on_flat_move)
        fv.mouse_drag_callbacks.append(self._on_flat_click)

    # ---- flat → 3D --------------------------------------------------------------------
    def flat_point(self, canvas_pos) -> np.ndarray:
        """Flat ``(row, col)`` of a flat-canvas position."""
        return np.asarray(canvas_pos, float)[-2:] - self.anchor

    def pixel_at(self, canvas_pos) -> tuple[int, int] | None:
        """Flat-image pixel ``(row, col)`` under a flat-canvas position (None outside)."""
        img = self.result.image
        rc = np.round((self.flat_point(canvas_pos) - img.origin) / img.pixel_size).astype(int)
        h, w = img.shape
        if not (0 <= rc[0] < h and 0 <= rc[1] < w) or not img.mask[rc[0], rc[1]]:
            return None
        return int(rc[0]), int(rc[1])

    def inspect(self, canvas_pos) -> dict | None:
        """What is under a flat-canvas position (None off the surface).

        Returns
        -------
        dict
            ``pixel`` (row, col), ``world`` (3,) = ``FlatImage.to_world(row, col)``,
            ``voxel`` (3,) data coordinates of the volume, ``value`` (the volume sampled
            there with the view's interpolation), ``labels`` (list of ``(layer name,
            label, structure name or None)``), ``D`` of the face and ``D_mean``.
        """
        if self.result is None:
            return None
        rc = self.pixel_at(canvas_pos)
        if rc is None:
            return None
        img, r = self.result.image, self.result
        world = np.asarray(img.to_world(*rc), float)
        values, _ = self.source.sample(
            world[None], order=r.spec.order, fill_value=self.view.fill_value
        )
        voxel = np.asarray(self.volume_layer.world_to_data(world), float)[-3:]
        face = int(img.face[rc])
        return {
            "pixel": rc,
            "world": world,
            "voxel": voxel,
            "value": np.asarray(values)[0],
            "labels": self._labels_at(world),
            "D": float(r.distortion.per_face[face]),
            "D_mean": float(r.distortion.mean),
        }

    def _labels_at(self, world) -> list:
        out = []
        for ly in self.viewer.layers:
            if type(ly).__name__ != "Labels":
                continue
            data = ly.data[0] if ly.multiscale else ly.data
            idx = np.round(np.asarray(ly.world_to_data(world), float)[-3:]).astype(int)
            if np.any(idx < 0) or np.any(idx >= np.asarray(data.shape[-3:])):
                continue
            value = int(np.asarray(data[tuple(idx)]))
            name = None
            feats = getattr(ly, "features", None)
            if feats is not None and "index" in feats and len(feats):
                hit = feats[feats["index"] == value]
                col = next((c for c in ("structure", "name", "label") if c in feats), None)
                if len(hit) and col is not None:
                    name = str(hit[col].iloc[0])
            out.append((ly.name, value, name))
        return out

    def status_at(self, canvas_pos) -> str:
        """The status-bar text for a flat-canvas position."""
        info = self.inspect(canvas_pos)
        if info is None:
            return f"{self.name} flat view: off the surface"
        w, v = info["world"], info["voxel"]
        value = np.atleast_1d(info["value"])
        vals = ", ".join(f"{x:.4g}" for x in value)
        text = (
            f"{self.name} [{info['pixel'][0]}, {info['pixel'][1]}] → world "
            f"({w[0]:.2f}, {w[1]:.2f}, {w[2]:.2f}) voxel ({v[0]:.1f}, {v[1]:.1f}, "
            f"{v[2]:.1f}) {self.volume_layer.name}: {vals}"
        )
        for lname, lab, sname in info["labels"]:
            text += f"; {lname}: {lab}" + (f" ({sname})" if sname else "")
        return text + f"; D {info['D']:.3f} (surface mean {info['D_mean']:.3f})"

    def mark_world(self, world) -> None:
        """Mark a 3D point in the main viewer and move the slice there."""
        world = np.asarray(world, float)[-3:]
        vw = self.viewer
        if self._pick_layer is None or self._pick_layer not in vw.layers:
            self._pick_layer = vw.add_points(
                world[None],
                ndim=3,
                name=f"{self.name} pick",
                size=max(3 * self.source.voxel_size, 1e-3),
                face_color="magenta",
                border_color="white",
                units=self.volume_layer.units,  # mixed units disable napari's scale bar
                metadata={},
            )
            vw.layers.selection.active = self.surface_layer
        else:
            self._pick_layer.data = world[None]
        nd = vw.dims.ndim
        vw.dims.set_point(list(range(nd - 3, nd)), tuple(world))
        vol = self.volume_layer
        if getattr(vol, "depiction", "volume") == "plane":
            vol.plane.position = tuple(np.asarray(vol.world_to_data(world), float)[-3:])

    def mark_flat(self, flat_xy) -> None:
        """Mark a flat ``(row, col)`` point on the flat view."""
        ly = self.layers.get("pick")
        if ly is not None:
            ly.data = np.atleast_2d(np.asarray(flat_xy, float))

    def pick_flat(self, canvas_pos) -> dict | None:
        """Click on the flat view: mark the 3D point in 3D and the slice; returns inspect()."""
        info = self.inspect(canvas_pos)
        if info is None:
            return None
        self.mark_world(info["world"])
        self.mark_flat(self.flat_point(canvas_pos))
        self.events.picked(value=info)
        return info

    # ---- 3D → flat --------------------------------------------------------------------
    def uv_to_flat(self, uv) -> np.ndarray | None:
        """Flat ``(row, col)`` of surface parameters ``(u, v)`` (None off the flat mesh)."""
        flat = self.result.flat
        if self._uv_index is None:
            self._uv_index = _locate.FaceIndex(np.ascontiguousarray(flat.uv), flat.faces)
        face, bary = self._uv_index.query(np.atleast_2d(np.asarray(uv, float)))
        if face[0] < 0:
            return None
        return flat.interpolate(flat.xy, face, bary)[0]

    def pick_ray(self, position, view_direction) -> np.ndarray | None:
        """Intersect a 3D view ray with the surface; mark the hit on both views.

        Returns the hit's flat ``(row, col)`` (None when the ray misses).
        """
        from napari.utils.geometry import find_nearest_triangle_intersection

        res = self.link.result
        layer = self.surface_layer
        start = np.asarray(layer.world_to_data(position), float)[-3:]
        direction = np.asarray(layer._world_to_data_ray(view_direction), float)[-3:]
        tri = res.vertices[res.faces].astype(float)
        index, point = find_nearest_triangle_intersection(start, direction, tri)
        if index is None:
            return None
        corners = tri[index]
        bary = barycentric_3d(np.asarray(point, float), corners)
        uv = (bary[:, None] * res.uv[res.faces[index]]).sum(axis=0)
        xy = self.uv_to_flat(uv)
        world = np.asarray(layer.data_to_world(point), float)[-3:]
        self.mark_world(world)
        if xy is not None:
            self.mark_flat(xy)
        return xy

    # ---- events -----------------------------------------------------------------------
    def _connect_main(self) -> None:
        self.viewer.mouse_drag_callbacks.append(self._on_main_click)

    def close(self, *, remove_layers: bool = True) -> None:
        """Stop following the 3D viewer and remove the flat layers (unless the whole
        canvas is being cleared anyway: ``remove_layers=False``)."""
        if self._on_main_click in self.viewer.mouse_drag_callbacks:
            self.viewer.mouse_drag_callbacks.remove(self._on_main_click)
        fv = self.flat_viewer
        for cb, lst in (
            (self._on_flat_move, fv.mouse_move_callbacks),
            (self._on_flat_click, fv.mouse_drag_callbacks),
        ):
            if cb in lst:
                lst.remove(cb)
        for ly in self.layers.values() if remove_layers else ():
            if ly in fv.layers:
                fv.layers.remove(ly)
        if self._pick_layer is not None and self._pick_layer in self.viewer.layers:
            self.viewer.layers.remove(self._pick_layer)
        self.layers.clear()
        _VIEWS.pop(self.view_id, None)

    def _on_main_click(self, viewer, event):
        if viewer.dims.ndisplay != 3 or self.surface_layer not in viewer.layers:
            return
        pos, direction = np.asarray(event.position), event.view_direction
        yield
        moved = False
        while event.type == "mouse_move":
            moved = True
            yield
        if not moved and direction is not None:
            self.pick_ray(pos, direction)

    def _on_flat_move(self, viewer, event):
        if self.result is None:
            return
        text = self.status_at(event.position)
        self.viewer.status = text
        self.flat_viewer.status = text

    def _on_flat_click(self, viewer, event):
        active = viewer.layers.selection.active
        if active is not None and getattr(active, "mode", "pan_zoom") != "pan_zoom":
            return
        pos = np.asarray(event.position)
        yield
        moved = False
        while event.type == "mouse_move":
            moved = True
            yield
        if not moved and self.result is not None:
            self.pick_flat(pos)

    def _on_focus_drag(self, layer, event):
        """Drag near the focus point: preview frames while moving, exact on release."""
        if self.result is None or len(layer.data) == 0:
            return
        focus_canvas = layer.data[0] + self.anchor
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

        Returns False (and keeps the view) when the position is off the surface.
        """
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
            from qtpy.QtCore import QTimer

            self._settle = QTimer()
            self._settle.setSingleShot(True)
            self._settle.timeout.connect(lambda: self.request(False))
        self._settle.start(_SETTLE_MS)

    # ---- ROI --------------------------------------------------------------------------
    def _on_roi_data(self, event) -> None:
        if getattr(event, "action", None) not in ("added", "changed"):
            return
        layer = self.layers["roi"]
        if len(layer.data):
            self._notify(self.apply_roi, layer, len(layer.data) - 1)

    def apply_roi(self, shapes_layer, index: int = -1, *, sync: bool = False) -> dict:
        """Re-flatten with the plane and focus optimal for a closed shape on the flat view.

        Returns ``{"roi_uv": ..., "before": {"roi", "surface"}}``; the ``after`` report
        arrives with the render (``events.roi`` and :attr:`roi_report`).

        Raises
        ------
        ValueError
            Not a closed shape, no area, or not over the surface (the view is unchanged).
        """
        shape_type = shapes_layer.shape_type[index]
        poly, closed = shape_polygon(shape_type, shapes_layer.data[index])
        if not closed:
            raise ValueError(f"a {shape_type} is not a closed shape; draw an ellipse or polygon")
        poly = poly + np.asarray(shapes_layer.translate)[-2:] - self.anchor
        x, y = poly[:, 0], poly[:, 1]
        if 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) <= 1e-12:
            raise ValueError("the ROI encloses no area; draw a closed shape with an inside")
        res = self.result
        roi_uv = self.view.roi_from_flat(res, poly)
        before = self.view.roi_report(res, roi_uv)
        roi = tuple(tuple(float(c) for c in p) for p in roi_uv)
        self._roi_pending = (roi_uv, before)
        if sync:
            self.render_now(False, roi=roi)
        else:
            self.request(False, roi=roi)
        return {"roi_uv": roi_uv, "before": before}

    def clear_roi(self) -> None:
        """Back to the whole-surface plane (the ROI shapes stay drawn)."""
        self.request(False, roi=None)

    # ---- measurement ------------------------------------------------------------------
    def _on_measure_data(self, event) -> None:
        if getattr(event, "action", None) != "added":
            return
        layer = self.layers["measure"]
        if len(layer.data):
            self._notify(self.measure, layer, len(layer.data) - 1)

    def _notify(self, fn, *args):
        from napari.utils.notifications import show_error

        try:
            return fn(*args)
        except (ValueError, MeasurementError) as exc:
            show_error(f"{self.name}: {exc}")
            self.events.failed(value=str(exc))
            return None

    def measure(self, shapes_layer, index: int = -1) -> dict:
        """Measure one shape drawn on the flat view, on the surface, in world units.

        Lines and paths: the 3D length of their image (a line on a ruled or a straight
        distance-preserving line: the on-surface distance). Closed shapes: the enclosed
        surface area and perimeter; an ellipse around the focus of a radial view also
        gives its on-surface radius. The row is appended to :attr:`measurements`.

        Raises
        ------
        ValueError
            The layer is not a flat-view layer of this view, or the shape is degenerate or
            leaves the surface (``MeasurementError``).
        """
        meta = FlatViewMeta.from_layer(shapes_layer)
        if meta.view_id != self.view_id:
            raise ValueError(f"layer {shapes_layer.name!r} belongs to another flat view")
        n = len(shapes_layer.data)
        if n == 0:
            raise ValueError(f"layer {shapes_layer.name!r} has no shape to measure")
        index = index % n
        shape_type = shapes_layer.shape_type[index]
        pts, closed = shape_polygon(shape_type, shapes_layer.data[index])
        pts = pts + np.asarray(shapes_layer.translate)[-2:] - self.anchor
        flat = self.result.flat
        unit = self._units()[0]
        row = {
            "shape": index,
            "type": shape_type,
            "method": self.result.spec.method,
            "surface": self.name,
        }
        if closed:
            area = enclosed_area(flat, pts)
            perim = polyline_length(flat, pts, closed=True)
            row.update(
                quantity="area",
                flat=area.area_flat,
                on_surface=area.area_3d,
                unit=f"{unit}²",
                perimeter=perim.length_3d,
            )
            if shape_type == "ellipse" and flat.focus_xy is not None:
                centre = pts.mean(axis=0)
                if np.hypot(*(centre - flat.focus_xy)) < 0.05 * np.ptp(pts, axis=0).max():
                    radii = [distance_from_focus(flat, p) for p in pts]
                    row["radius"] = float(np.mean(radii))
        else:
            if len(pts) < 2 or np.allclose(pts, pts[0]):
                raise MeasurementError("the shape has no length; draw a line with 2 points")
            length = polyline_length(flat, pts)
            row.update(
                quantity="length",
                flat=length.length_flat,
                on_surface=length.length_3d,
                unit=unit,
            )
        self.measurements.append(row)
        self.events.measured(value=row)
        return row


@contextlib.contextmanager
def _dims_frozen(viewer, *layers):
    """Skip the viewer's dims update on these layers' data/transform events for a drag frame.

    Each such event makes napari recompute the dims range over every layer (about 10 ms
    each here, several per frame). The flat canvas is 2D with both axes displayed, so the
    range changes nothing on screen while dragging; the release frame sets the layers
    again and brings it up to date. Drawing is unaffected: only that one callback is
    blocked.
    """
    update = getattr(viewer, "_on_layers_change", None)
    with contextlib.ExitStack() as stack:
        if update is not None and viewer.dims.ndisplay == 2 and viewer.dims.ndim == 2:
            for ly in layers:
                if ly is None:
                    continue
                for name in ("data", "scale", "translate"):
                    stack.enter_context(getattr(ly.events, name).blocker(update))
        yield


def _set_changed(layer, attr: str, value) -> None:
    """Set a layer attribute only when the value differs (each set refreshes the layer)."""
    if not np.array_equal(np.asarray(getattr(layer, attr), float), np.asarray(value, float)):
        setattr(layer, attr, value)
