"""The flat view's layers in the flat canvas: what each render draws, and how cheaply."""

from __future__ import annotations

import contextlib

import numpy as np

from ..._constants import METADATA_KEY
from ...flatview import FlatResult
from ...geometry.meshes import boundary_loops
from ..flat_metadata import FlatViewMeta

# subsampling of the overlays
_MAX_LINES = 14
_LINE_POINTS = 120
_DIR_GRID = 28


class Drawing:
    """Draw a controller's :class:`~napari_curved_sections.FlatResult` as layers."""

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
        data = _image_data(img.data, self.volume_layer)
        first = "image" not in self.layers
        if self.channel_layers:  # the surface's channel here, the others in their layers
            data, others = data[..., 0], data[..., 1:]
            self._draw_channels(others, img_kw, first)
        if r.preview and not first:
            self._draw_preview(r, data, img_kw)
            return
        dmap = r.distortion_map.astype(np.float32)
        dmax = float(max(r.distortion.max, 1.0 + 1e-6))
        folded = r.flipped_map.astype(np.float32)
        if first:
            vol = self.volume_layer
            look = {"rgb": True} if vol.rgb else {"colormap": vol.colormap}
            self.layers["image"] = fv.add_image(
                data,
                name=f"{n} flat",
                contrast_limits=vol.contrast_limits,
                **look,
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


def _image_data(data, volume_layer) -> np.ndarray:
    """The flat texture as the image layer shows it: colour in its own dtype (uint8 RGB
    stays uint8 so napari draws it as the volume), scalar values as float32."""
    arr = np.asarray(data)
    if volume_layer.rgb and arr.dtype.kind in "uib":
        return arr
    return arr.astype(np.float32)


def _decimate(pts: np.ndarray, n: int) -> np.ndarray:
    if len(pts) <= n:
        return pts
    idx = np.unique(np.linspace(0, len(pts) - 1, n).round().astype(int))
    return pts[idx]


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
