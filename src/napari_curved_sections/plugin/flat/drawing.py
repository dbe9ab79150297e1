"""The flat view's layers in the flat canvas: what each render draws, and how cheaply."""

from __future__ import annotations

import contextlib
import warnings

import numpy as np

from ..._constants import METADATA_KEY
from ...flatview import FlatResult
from ...geometry.meshes import boundary_loops
from .._util import text_overlay
from ..metadata import FlatViewMeta

# subsampling of the overlays
_MAX_LINES = 14
_LINE_POINTS = 120
_DIR_GRID = 28
# overlay colours (RGBA: the alpha keeps the dense overlays faint)
_CYAN, _LIME = (0.0, 1.0, 1.0, 0.5), (0.0, 1.0, 0.0, 0.35)
_WHITE, _ORANGE = (1.0, 1.0, 1.0, 1.0), (1.0, 0.65, 0.0, 1.0)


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
            channels=[ly.name for ly in self.channel_layers],
            rotate=self.display["rotate"],
            flip=self.display["flip"],
        )

    def _md(self, kind):
        return {METADATA_KEY: self.meta(kind).to_metadata()}

    def _units(self):
        try:
            unit = str(self.volume_layer.units[-1])
        except (AttributeError, IndexError):
            unit = "mm"
        return (unit, unit)

    def _draw(self, r: FlatResult, staged: bool = False, prepared: dict | None = None) -> None:
        """Draw ``r``; ``staged``: a first frame's layers are added one per event-loop
        turn (``self.turns``: each add and its first paint — shaders, glyphs — cost a few
        hundred ms on software OpenGL), a later frame updates them at once. ``prepared``:
        what :func:`prepare` made of a full render in the worker."""
        fv, img = self.flat_viewer, r.image
        px = img.pixel_size
        img_kw = {"scale": (px, px), "translate": tuple(self.anchor + img.origin)}
        first = "image" not in self.layers
        if r.preview and not first and self._draw_gpu_preview(r):
            return
        data = _image_data(img.data, self.volume_layer)
        if self.channel_layers:  # the surface's channel here, the others in their layers
            data, others = data[..., 0], data[..., 1:]
            self._draw_channels(others, img_kw, first)
        if r.preview and not first:
            self._draw_preview(r, data, img_kw)
            return
        self.gpu_frame.hide()
        prepared = prepare(r) if prepared is None else prepared
        dmap, parts = prepared["distortion"], prepared["overlays"]
        if not first:

            def textures():
                for kind, arr in (("image", data), ("distortion", dmap)):
                    ly = self.layers[kind]
                    ly.data = arr
                    ly.scale, ly.translate = img_kw["scale"], img_kw["translate"]
                    ly.metadata = {**ly.metadata, **self._md(kind)}

            def marks():
                self._draw_focus(r, False)
                self._draw_overlays(r, False, parts)

            # a worker's exact frame over three turns (each of napari's setters refreshes
            # its layer): the textures, then the marks, then what a drag hid shown again
            steps = (textures, marks, lambda: self._draw_rest(r, False))
            for step in steps:
                if staged:
                    self.turns.add(step)
                else:
                    step()
            return
        vol = self.volume_layer
        look = {"rgb": True} if vol.rgb else {"colormap": vol.colormap}

        def image():
            self.layers["image"] = fv.add_image(
                data,
                name=f"{self.name} flat",
                contrast_limits=vol.contrast_limits,
                **look,
                units=self._units(),
                metadata=self._md("image"),
                **img_kw,
            )

        def distortion():
            self.layers["distortion"] = fv.add_image(
                dmap,
                name=f"{self.name} D",
                rgb=True,
                contrast_limits=(0.0, 1.0),
                # additive: black (D = 1) leaves the texture as it is, distortion brightens
                opacity=0.6,
                blending="additive",
                units=self._units(),
                metadata=self._md("distortion"),
                **img_kw,
            )

        def hidden(add, kind):
            # added on one turn, drawn on the next: napari builds a Points or Shapes
            # layer's shaders at its first draw, about as long as the add itself
            def step():
                add()
                self.layers[kind].visible = False

            return (step, lambda: setattr(self.layers[kind], "visible", True))

        steps = (
            image,
            distortion,
            *hidden(lambda: self._draw_focus(r, True), "focus"),
            *hidden(lambda: self._draw_overlays(r, True, parts), "overlays"),
            *hidden(lambda: self._add_drawing_layer("roi"), "roi"),
            *hidden(lambda: self._add_drawing_layer("measure"), "measure"),
            lambda: self._draw_rest(r, True, orientation=False),
            # the text's glyphs are made the first time they are drawn (each its distance
            # field, on the CPU, ~15 ms): a few new ones per turn
            *(
                lambda n=n: self._show_orientation(upto=n)
                for n in _glyph_turns(self._orientation_text() or "")[:-1]
            ),
            self._show_orientation,
            # the main viewer's pick marker, empty, so that a pick only sets its data:
            # added hidden, then drawn (its shaders) on a turn of its own
            lambda: self._add_pick_marker(visible=False),
            self._show_pick_marker,
        )
        for step in steps:
            if staged:
                self.turns.add(step)
            else:
                step()

    def _draw_rest(self, r: FlatResult, first: bool, *, orientation: bool = True) -> None:
        """What follows the layers' data: hidden layers shown, the drawn shapes moved
        with the anchor, the display turn, the fit, the orientation letters."""
        for kind, shown in self._hidden.items():
            self.layers[kind].visible = shown
        self._hidden.clear()
        for kind in ("roi", "measure"):
            if kind in self.layers and not first:
                self.layers[kind].translate = tuple(self.anchor)
                self.layers[kind].metadata = {**self.layers[kind].metadata, **self._md(kind)}
        key = (r.spec.method, float(r.image.pixel_size))
        self._apply_display()
        if first or key != getattr(self, "_fit_key", None):
            self._fit_key = key
            self.fit()
        if orientation:
            self._show_orientation()

    def fit(self) -> None:
        """Fit the whole flat image in the flat canvas (centre and zoom)."""
        self.flat_viewer.fit_to_view(layers=[self.layers["image"]])

    def _display_changed(self) -> None:
        """The view was turned: refit, new letters, the layers' metadata record it."""
        if self.result is None or "image" not in self.layers:
            return
        for key, ly in self.layers.items():
            ly.metadata = {**ly.metadata, **self._md(key.split()[0])}
        if self.gpu_frame.visible:
            self.gpu_frame.draw(self.result)
        self.fit()
        self._show_orientation()

    def set_overlay(self, kind: str, shown: bool) -> None:
        """Show or hide an overlay (``directions``, ``lines``, ``boundary``); it stays so."""
        if kind not in self.overlay_shown:
            raise ValueError(f"overlay must be one of {sorted(self.overlay_shown)}, got {kind!r}")
        if self.overlay_shown[kind] != bool(shown):
            self.overlay_shown[kind] = bool(shown)
            self._show_overlays()

    def _orientation_text(self) -> str | None:
        """The orientation letters' text (None: the view has no orientation there)."""
        try:
            labels = self.screen_axes()["labels"]
        except ValueError:
            return None
        return f"{self.name}: ↓ {labels[0]}   → {labels[1]}"

    def _show_orientation(self, *, upto: int | None = None) -> None:
        """Write the anatomical directions of screen down and right on the canvas (+row
        and +col, or what the display turn shows there); ``upto``: only the text's first
        characters (the first frame's turns)."""
        text = self._orientation_text()
        if text is None:
            return
        overlay = text_overlay(self.flat_viewer)
        overlay.text = text[:upto]
        overlay.position = "top_left"
        overlay.visible = True

    def _draw_gpu_preview(self, r: FlatResult) -> bool:
        """A drag frame as the textured flat mesh on the GPU (``gpu_frame``), standing in
        for the hidden image layer; False (nothing drawn) without a Qt canvas or with
        extra channel layers, whose frames are then rasterized on the CPU."""
        ly = self.layers["image"]
        if self.channel_layers or not (ly.visible or self._hidden.get("image", False)):
            return False
        dist = self.layers.get("distortion")
        shown = self._hidden.get("distortion", False) or (dist is not None and dist.visible)
        shaded = self.gpu_frame.distortion and shown
        if not self.gpu_frame.draw(r, distortion=shaded):
            return False
        with _dims_frozen(self.flat_viewer, self.layers.get("focus")):
            self._draw_focus(r, False, metadata=False)
        self._hide_for_drag(("image",))
        return True

    def _hide_for_drag(self, extra=()) -> None:
        """Hide the layers a drag frame leaves stale; the release frame shows them again."""
        for kind in (*extra, "distortion", "overlays", "roi", "measure"):
            other = self.layers.get(kind)
            if other is not None and other.visible:
                self._hidden.setdefault(kind, True)
                other.visible = False

    def _draw_preview(self, r: FlatResult, data, img_kw) -> None:
        """A drag frame rasterized on the CPU: only the texture and the focus move.

        The distortion layers, overlays and drawn shapes (stale until release) are hidden
        for the drag, metadata is written on release (the controller's ``result`` answers
        hover and picks in between). Every napari setter refreshes the layer and
        re-emits layer-list events, so only values that changed are set (measured: the
        redundant setters cost more than the new texture).
        """
        ly = self.layers["image"]
        if self._hidden.pop("image", False):  # a GPU frame before this one hid it
            ly.visible = True
        with _dims_frozen(self.flat_viewer, ly, self.layers.get("focus")):
            ly.data = data
            _set_changed(ly, "scale", img_kw["scale"])
            _set_changed(ly, "translate", img_kw["translate"])
            self._draw_focus(r, False, metadata=False)
        self.gpu_frame.hide()
        self._hide_for_drag()

    def _draw_focus(self, r: FlatResult, first: bool, *, metadata: bool = True) -> None:
        """The focus (yellow cross, point 0) and the last picked point (magenta disc)."""
        pts = np.zeros((0, 2)) if r.flat.focus_xy is None else np.atleast_2d(r.flat.focus_xy)
        pick = self.pick_xy
        if pick is not None and len(pts):
            pts = np.vstack([pts, pick])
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
                if len(pts) == 2:
                    ly.face_color = ["yellow", "magenta"]
                    ly.symbol = ["cross", "disc"]
            _set_changed(ly, "translate", tuple(self.anchor))
            if metadata:
                ly.metadata = {**ly.metadata, **self._md("focus")}

    def _draw_overlays(self, r: FlatResult, first: bool, parts: dict | None = None) -> None:
        """One Shapes layer: distortion directions, lines of distance preservation, the
        boundary and the reference curve, each shown as :attr:`overlay_shown` says
        (``parts``: their :func:`overlay_parts`, when a worker made them already)."""
        self._overlay_parts = overlay_parts(r) if parts is None else parts
        if first:
            ly = self.flat_viewer.add_shapes(
                name=f"{self.name} overlays",
                ndim=2,
                translate=tuple(self.anchor),
                metadata=self._md("overlays"),
                units=self._units(),
            )
            ly.editable = False
            self.layers["overlays"] = ly
        else:
            ly = self.layers["overlays"]
            ly.translate = tuple(self.anchor)
            ly.metadata = {**ly.metadata, **self._md("overlays")}
        self._show_overlays()

    def _show_overlays(self) -> None:
        ly = self.layers.get("overlays")
        if ly is None or not hasattr(self, "_overlay_parts"):
            return
        paths, colours, widths = [], [], []
        for kind, (parts, cols, width) in self._overlay_parts.items():
            if self.overlay_shown.get(kind):
                paths += parts
                colours += cols
                widths += [width] * len(parts)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ly.data = []
            if paths:
                ly.add_paths(paths, edge_width=widths, edge_color=np.asarray(colours))

    def _add_drawing_layer(self, kind: str) -> None:
        """The empty Shapes layer ``roi`` or ``measure`` the user draws in (the second
        one made selects the focus layer and starts following the mouse)."""
        label, colour, on_data = {
            "roi": ("ROI", "magenta", self._on_roi_data),
            "measure": ("measure", "yellow", self._on_measure_data),
        }[kind]
        ly = self.flat_viewer.add_shapes(
            name=f"{self.name} {label}",
            ndim=2,
            edge_color=colour,
            face_color="transparent",
            edge_width=max(self.result.image.pixel_size * 1.5, 1e-3),
            translate=tuple(self.anchor),
            metadata=self._md(kind),
            units=self._units(),
        )
        ly.events.data.connect(on_data)
        self.layers[kind] = ly
        if "roi" in self.layers and "measure" in self.layers:
            self.flat_viewer.layers.selection.active = self.layers["focus"]
            self.layers["focus"].mode = "pan_zoom"
            self._follow_mouse()


#: new glyphs a first frame's turn draws at most (each costs its distance field)
_GLYPHS_PER_TURN = 6


def _glyph_turns(text: str) -> list[int]:
    """Lengths of the growing prefixes of ``text`` drawn a turn each, each bringing at
    most :data:`_GLYPHS_PER_TURN` characters not drawn before; the last is the text."""
    cuts, seen, new = [], set(), 0
    for k, ch in enumerate(text):
        if ch not in seen and not ch.isspace():
            if new == _GLYPHS_PER_TURN:
                cuts.append(k)
                new = 0
            seen.add(ch)
            new += 1
    return [*cuts, len(text)]


def prepare(r: FlatResult) -> dict:
    """What a full render's layers show besides its image, made off the UI thread: the
    ``distortion`` RGBA map and the ``overlays`` paths (:func:`overlay_parts`)."""
    return {"distortion": _distortion_rgba(r), "overlays": overlay_parts(r)}


def overlay_parts(r: FlatResult) -> dict:
    """The overlay paths of a full render: ``kind -> (paths, colours, width)`` for the
    distortion directions, the lines of distance preservation and the boundary (with the
    reference curve). Pure numpy: the render's worker makes them."""
    flat, img = r.flat, r.image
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
    directions = [np.stack([p - v / 2, p + v / 2]) for p, v in zip(pos, vec, strict=True)]
    lines = [flat.xy[ix] for ix in flat.lines if len(ix) > 1]
    if len(lines) > _MAX_LINES:
        lines = [lines[i] for i in np.linspace(0, len(lines) - 1, _MAX_LINES).astype(int)]
    lines = [_decimate(p, _LINE_POINTS) for p in lines]
    edge = [_decimate(flat.xy[lp], 4 * _LINE_POINTS) for lp in boundary_loops(flat.faces)]
    edge_colors = [_WHITE] * len(edge)
    if flat.reference is not None and len(flat.reference) > 1:
        edge.append(_decimate(flat.xy[flat.reference], 4 * _LINE_POINTS))
        edge_colors.append(_ORANGE)
    lw = max(img.pixel_size * 1.5, 1e-3)
    return {
        "directions": (directions, [_CYAN] * len(directions), lw),
        "lines": (lines, [_LIME] * len(lines), lw * 0.4),
        "boundary": (edge, edge_colors, lw * 1.5),
    }


def _distortion_rgba(r: FlatResult) -> np.ndarray:
    """Distortion map and folds in one RGBA image: gray ``(D - 1) / (D_max - 1)``
    (black = no distortion), folded-over triangles pure red; NaN-free."""
    dmax = float(max(r.distortion.max, 1.0 + 1e-6))
    level = np.nan_to_num((r.display_distortion.astype(np.float32) - 1.0) / (dmax - 1.0))
    rgba = np.repeat(np.clip(level, 0.0, 1.0)[..., None], 4, axis=-1)
    rgba[..., 3] = 1.0
    folded = r.flipped_map.astype(bool)
    rgba[folded, :3] = (1.0, 0.0, 0.0)
    return rgba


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
