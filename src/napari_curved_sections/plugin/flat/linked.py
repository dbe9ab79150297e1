"""The family of views linked to 3D: one base for flat views, straightened CPRs and sections.

Each view of the family *produces a flat image*: a
:class:`~napari_curved_sections.FlatImage` (pixel → 3D map) over a
:class:`~napari_curved_sections.FlatMesh` (flat ``(row, col)`` ↔ 3D). A flattening
(:class:`~.controller.FlatViewController`) produces ``FlatResult.image`` / ``.flat``; a
straightened CPR (:class:`~..vessel.CPRView`) its ``StraightenedImage`` and its ``flat``;
a cross-section (:class:`~..vessel.CrossSectionView`) its ``CrossSection`` and ``flat``.
Everything else is shared here, in :class:`LinkedView`:

- **picking**: a canvas position → flat point (:meth:`~LinkedView.flat_point`, which undoes
  the canvas placement) → pixel → world and voxel (:meth:`~LinkedView.inspect`);
- **marking**: a click marks the 3D point in the main viewer, moves the slice there and,
  when the volume is drawn as a plane in 3D, the plane (:meth:`~LinkedView.mark_world`);
- **hover text** in the status bars (:meth:`~LinkedView.status_at`);
- **measurement** of shapes on the flat mesh, in 3D (:meth:`~LinkedView.measure`);
- **export** like the CLI (:meth:`~LinkedView.export`);
- the Qt canvas GPU drag frames draw into (:meth:`~LinkedView.qt_canvas`);
- the **display orientation** (:meth:`~LinkedView.set_display`): every layer of the view
  gets one napari ``affine`` turning the canvas by 90° steps and mirroring it; the image,
  the mesh, picking and measurement stay in flat coordinates (a pick on a displayed
  pixel returns the same 3D point, lengths are unchanged), and an export writes the image
  in flat ``(row, col)`` order, as it is not turned (``flat.json`` records the display).

A subclass provides :attr:`~LinkedView.flat_image`, :attr:`~LinkedView.flat_mesh`,
:meth:`~LinkedView.mark_flat` and, when its canvas places the image elsewhere than at its
flat coordinates, :meth:`~LinkedView.canvas_offset`. A new kind of view (say a curved MPR
along a surface normal) is a producer of a flat image plus these few methods.
"""

from __future__ import annotations

import contextlib

import numpy as np

from ...flatten.orientation import LETTERS, direction_letter
from ...io import export_flat_view
from .._util import in_pan_zoom, short_unit, still_click, unwrap
from ..state import state_of, states
from .tools import shape_row

__all__ = ["ROTATIONS", "LinkedView", "display_matrix", "view_of"]

#: display rotations, degrees counter-clockwise on screen
ROTATIONS = (0, 90, 180, 270)
#: world ``(z, y, x)`` unit vector of each anatomical letter (world is (S, A, R))
_LETTER_VECTORS = {
    letter: sign * np.eye(3)[axis]
    for axis, pair in enumerate(LETTERS)
    for letter, sign in zip(pair, (1.0, -1.0), strict=True)
}


def display_matrix(rotate: int = 0, flip: bool = False) -> np.ndarray:
    """The 2 x 2 map of canvas ``(row, col)`` vectors shown turned by ``rotate`` degrees
    counter-clockwise on screen (rows go down, columns right), then mirrored left-right.

    >>> display_matrix(90) @ [0.0, 1.0]  # right turns to up (-row)
    array([-1.,  0.])
    """
    k = ROTATIONS.index(rotate)
    turn = np.linalg.matrix_power(np.array([[0.0, -1.0], [1.0, 0.0]]), k)
    mirror = np.diag([1.0, -1.0]) if flip else np.eye(2)
    return mirror @ turn


def view_of(layer):
    """The live linked view (flat view, CPR, cross-section) a layer belongs to.

    ``layer`` is one of the view's layers in its canvas, or the Surface layer a flat view
    flattens.

    Raises
    ------
    ValueError
        ``layer`` belongs to no live view.
    """
    layer = unwrap(layer)
    for state in states():
        for view in state.views():
            if getattr(view, "surface_layer", None) is layer or any(
                layer is ly for ly in view.view_layers()
            ):
                return view
    raise ValueError(
        f"layer {getattr(layer, 'name', layer)!r} is not a layer of a live flat view, "
        "straightened CPR or cross-section"
    )


class LinkedView:
    """Picking, marking, hover text, measurement and export of a flat image in a canvas.

    Attributes a subclass sets: ``viewer`` (the main viewer), ``flat_viewer`` (the model
    of its canvas), ``volume_layer``, ``source`` (its :class:`~..volume.VolumeSource`),
    ``name``, ``events`` (with ``picked`` and ``measured``) and ``measurements``.
    """

    closed = False
    #: the ``method`` of a measurement row (flat views: the flattening's)
    measure_method = "flat"
    _pick_marker = None  # the 3D Points layer of the last pick
    _click_move = None  # a click's pick (inspect dict) whose slice move is still to come
    _display = None  # {"rotate", "flip"}; None: as produced

    # ---- what the view produces (subclasses) ------------------------------------------
    @property
    def flat_image(self):
        """The :class:`~napari_curved_sections.FlatImage` on screen (None before the first)."""
        raise NotImplementedError

    @property
    def flat_mesh(self):
        """The :class:`~napari_curved_sections.FlatMesh` the image was sampled from."""
        return None if self.flat_image is None else self.flat_image.flat

    def view_layers(self) -> list:
        """The view's layers (in its canvas)."""
        return []

    def mark_flat(self, flat_xy) -> None:
        """Show the picked flat ``(row, col)`` point on the view."""

    def canvas_offset(self) -> np.ndarray:
        """Canvas position of flat ``(0, 0)`` (the layers' common translation)."""
        return np.zeros(2)

    def _listening(self) -> bool:
        """True when the mouse over the canvas is this view's (shown, not closed)."""
        return not self.closed and self.flat_image is not None

    # ---- canvas ↔ flat ----------------------------------------------------------------
    def flat_point(self, canvas_pos) -> np.ndarray:
        """Flat ``(row, col)`` of a canvas (world) position (or positions ``(..., 2)``)."""
        return self.undisplayed(canvas_pos) - self.canvas_offset()

    def canvas_point(self, flat_xy) -> np.ndarray:
        """Canvas (world) position of a flat ``(row, col)`` point (or points ``(..., 2)``)."""
        pre = np.asarray(flat_xy, float)[..., -2:] + self.canvas_offset()
        return pre @ self.display_matrix.T

    def undisplayed(self, canvas_pos) -> np.ndarray:
        """A canvas (world) position before the display turn: the layers' data frame."""
        return np.asarray(canvas_pos, float)[..., -2:] @ self.display_matrix

    # ---- display orientation ------------------------------------------------------------
    @property
    def display(self) -> dict:
        """``{"rotate": 0 | 90 | 180 | 270, "flip": bool}``: how the view is turned on screen."""
        return dict(self._display or {"rotate": 0, "flip": False})

    @property
    def display_matrix(self) -> np.ndarray:
        """:func:`display_matrix` of :attr:`display`."""
        d = self.display
        return display_matrix(d["rotate"], d["flip"])

    def set_display(self, rotate=0, flip=False, *, up=None) -> dict:
        """Turn the view on screen by ``rotate`` degrees (counter-clockwise) and mirror it
        left-right when ``flip``; or, with ``up``, turn it so that anatomical direction
        points up.

        Only the display turns: flat coordinates, picks (a click on a displayed pixel
        gives the same 3D point as before), measurements and exports (written in flat
        ``(row, col)`` order) are unchanged. The orientation letters follow the screen.

        Parameters
        ----------
        rotate : {0, 90, 180, 270}
        flip : bool
            Mirror left-right after the rotation.
        up : {"S", "I", "A", "P", "R", "L"} or array_like (3,), optional
            A letter (or world ``(z, y, x)`` direction) to put up: the rotation (with
            ``flip`` as given) whose upward screen direction is closest to it at the
            focus; ``rotate`` is ignored then.

        Returns
        -------
        dict
            The new :attr:`display`.

        Raises
        ------
        ValueError
            A rotation other than 0/90/180/270, a ``flip`` that is not a bool, an unknown
            letter, or a direction perpendicular to the view (nothing changes then).
        """
        if not isinstance(flip, bool | np.bool_):
            raise ValueError(f"flip must be True or False, got {flip!r}")
        flip = bool(flip)
        if up is not None:
            rotate = self._rotation_for(up, flip)
        elif isinstance(rotate, bool) or rotate not in ROTATIONS:
            raise ValueError(
                f"rotate must be 0, 90, 180 or 270 (degrees counter-clockwise), got {rotate!r}"
            )
        self._display = {"rotate": int(rotate), "flip": flip}
        self._apply_display()
        self._display_changed()
        return self.display

    def screen_axes(self) -> dict:
        """Unit world vectors of the screen's down and right directions and their letters
        (``{"down", "right", "labels"}``), at the view's reference point."""
        row, col = self._flat_axes_3d()
        m = self.display_matrix
        out = {}
        for key, screen in (("down", (1.0, 0.0)), ("right", (0.0, 1.0))):
            f = m.T @ np.asarray(screen)  # the flat direction shown there
            v = f[0] * row + f[1] * col
            out[key] = v / max(float(np.linalg.norm(v)), 1e-300)
        out["labels"] = tuple(direction_letter(out[k]) for k in ("down", "right"))
        return out

    def _flat_axes_3d(self) -> tuple[np.ndarray, np.ndarray]:
        """World directions of flat +row and +col (subclasses: at their reference point)."""
        raise ValueError(f"{self.name}: this view has no orientation to turn by")

    def _rotation_for(self, up, flip: bool) -> int:
        if isinstance(up, str):
            target = _LETTER_VECTORS.get(up.upper())
            if target is None:
                raise ValueError(f"up must be one of S, I, A, P, R, L (or a vector), got {up!r}")
        else:
            target = np.asarray(up, float)
            if target.shape != (3,) or not np.isfinite(target).all() or not target.any():
                raise ValueError(f"up must be a letter or a non-zero (3,) vector, got {up!r}")
        row, col = self._flat_axes_3d()
        best, score = 0, -np.inf
        for rotate in ROTATIONS:
            f = display_matrix(rotate, flip).T @ np.array([-1.0, 0.0])  # screen up
            v = f[0] * row + f[1] * col
            s = float(v @ target) / max(float(np.linalg.norm(v)), 1e-300)
            if s > score + 1e-12:
                best, score = rotate, s
        if score <= 1e-6 * float(np.linalg.norm(target)):
            raise ValueError(
                f"{self.name}: the view is perpendicular to {up!r} there; no rotation puts it up"
            )
        return best

    def _apply_display(self) -> None:
        """Give every layer of the view the display turn (only where it differs).

        napari recomputes its dims over every layer at each layer's new transform; here
        that is done once, after the last one.
        """
        m = np.eye(3)
        m[:2, :2] = self.display_matrix
        turned = [
            ly
            for ly in self.view_layers()
            if not np.allclose(np.asarray(ly.affine.affine_matrix, float)[-3:, -3:], m)
        ]
        update = getattr(self.flat_viewer, "_on_layers_change", None)
        with contextlib.ExitStack() as stack:
            if update is not None and len(turned) > 1:
                for ly in turned:
                    stack.enter_context(ly.events.affine.blocker(update))
            for ly in turned:
                ly.affine = m
        if update is not None and len(turned) > 1:
            update()

    def _display_changed(self) -> None:
        """After :meth:`set_display` (subclasses: refit, letters, metadata)."""

    @property
    def units(self) -> str:
        """The world unit symbol (``"mm"``, ``"µm"`` …) of the volume."""
        return short_unit(self.volume_layer)

    def qt_canvas(self):
        """The VispyCanvas drawing :attr:`flat_viewer` (None without a Qt canvas)."""
        canvas = state_of(self.viewer).live_canvas
        if canvas is None or canvas.flat_viewer is not self.flat_viewer:
            return None
        return canvas.qt_viewer.canvas

    # ---- flat → 3D --------------------------------------------------------------------
    def pixel_at(self, canvas_pos) -> tuple[int, int] | None:
        """Pixel ``(row, col)`` under a canvas position (None off the image's mask)."""
        img = self.flat_image
        return None if img is None else img.pixel_at(self.flat_point(canvas_pos))

    def inspect(self, canvas_pos) -> dict | None:
        """What is under a canvas position (None off the image).

        Returns
        -------
        dict
            ``pixel`` (row, col), ``world`` (3,) = ``FlatImage.to_world(row, col)``,
            ``voxel`` (3,) data coordinates of the volume and ``value`` (the pixel).
        """
        rc = self.pixel_at(canvas_pos)
        if rc is None:
            return None
        img = self.flat_image
        world = np.asarray(img.to_world(*rc), float)
        voxel = np.asarray(self.volume_layer.world_to_data(world), float)[-3:]
        return {"pixel": rc, "world": world, "voxel": voxel, "value": np.asarray(img.data[rc])}

    def status_at(self, canvas_pos) -> str:
        """The status-bar text for a canvas position."""
        info = self.inspect(canvas_pos)
        if info is None:
            return f"{self.name}: off the image"
        w, v = info["world"], info["voxel"]
        vals = ", ".join(f"{x:.4g}" for x in np.atleast_1d(info["value"]))
        return (
            f"{self.name} [{info['pixel'][0]}, {info['pixel'][1]}] → world ({w[0]:.2f}, "
            f"{w[1]:.2f}, {w[2]:.2f}) voxel ({v[0]:.1f}, {v[1]:.1f}, {v[2]:.1f}) "
            f"{self.volume_layer.name}: {vals}"
        )

    def _add_pick_marker(self, *, visible: bool = True):
        """The 3D Points layer a pick marks in the main viewer, made empty once (then
        returned as it is): a view makes it before its first pick, so a pick only sets
        its data.

        It is added without being selected (the selection stays as it was). Adding it
        and its first draw (napari's shaders) each cost a few hundred ms on software
        OpenGL: a view adds it hidden on one event-loop turn and shows it on the next
        (``visible=False``, then :meth:`_show_pick_marker`).
        """
        vw = self.viewer
        marker = self._pick_marker
        if marker is not None and marker in vw.layers:
            return marker
        with _unselected(vw.layers):
            self._pick_marker = vw.add_points(
                np.empty((0, 3)),
                ndim=3,
                name=f"{self.name} pick",
                size=max(3 * self.source.voxel_size, 1e-3),
                face_color="magenta",
                border_color="white",
                units=self.volume_layer.units[-3:],  # mixed units disable napari's scale bar
                metadata={},
                visible=visible,
            )
        return self._pick_marker

    def _show_pick_marker(self) -> None:
        """Show the pick marker made hidden by :meth:`_add_pick_marker` (its first draw)."""
        marker = self._pick_marker
        if marker is not None and marker in self.viewer.layers:
            marker.visible = True

    def mark_world(self, world) -> None:
        """Mark a 3D point in the main viewer, move the slice there and, when the volume
        is drawn as a plane in 3D, move the plane through it."""
        world = np.asarray(world, float)[-3:]
        self._add_pick_marker().data = world[None]
        self._move_to(world)

    def _move_to(self, world) -> None:
        """Move the main viewer's slice (and a volume's plane) through a world point."""
        vw = self.viewer
        nd = vw.dims.ndim
        axes = list(range(nd - 3, nd))
        vw.dims.set_point(axes, _on_steps(vw.dims, axes, world))
        vol = self.volume_layer
        if getattr(vol, "depiction", "volume") == "plane":
            vol.plane.position = tuple(np.asarray(vol.world_to_data(world), float)[-3:])

    def pick(self, canvas_pos) -> dict | None:
        """A click on the view: mark its 3D point, the slice (and plane) and the flat
        point; returns :meth:`inspect` (None off the image)."""
        info = self.inspect(canvas_pos)
        if info is None:
            return None
        self.mark_world(info["world"])
        self.mark_flat(self.flat_point(canvas_pos))
        self.events.picked(value=info)
        return info

    def _pick_click(self, canvas_pos) -> None:
        """A user's click: :meth:`pick`, over two event-loop turns when the main view is
        2D.

        The marks (3D marker, flat point) now; the slice move, napari's re-slicing of
        every layer and its paint, on the next turn, after Qt painted the marks; then
        ``picked``. A click made before that turn replaces the move (the latest wins).
        In 3D the slice move changes little on screen but each turn would draw the
        volume again: it is one turn.
        """
        if self.viewer.dims.ndisplay != 2:
            self.pick(canvas_pos)
            return
        info = self.inspect(canvas_pos)
        if info is None:
            return
        self._add_pick_marker().data = np.asarray(info["world"], float)[None, -3:]
        self.mark_flat(self.flat_point(canvas_pos))
        waiting, self._click_move = self._click_move, info
        if waiting is None:
            from .._qt.events import call_soon
            from .._qt.turns import STEP_GAP_MS

            call_soon(self._finish_click, STEP_GAP_MS)

    def _finish_click(self) -> None:
        info, self._click_move = self._click_move, None
        if info is None or self.closed or self.volume_layer not in self.viewer.layers:
            return
        self._move_to(info["world"])
        self.events.picked(value=info)

    def _remove_pick_marker(self) -> None:
        marker, self._pick_marker = self._pick_marker, None
        if marker is not None and marker in self.viewer.layers:
            self.viewer.layers.remove(marker)

    # ---- mouse ------------------------------------------------------------------------
    def _on_flat_move(self, viewer, event) -> None:
        if not self._listening():
            return
        text = self.status_at(event.position)
        self.viewer.status = text
        self.flat_viewer.status = text

    def _on_flat_click(self, viewer, event):
        if not self._listening() or not in_pan_zoom(viewer):
            return
        pos = np.asarray(event.position)
        if (yield from still_click(event)) and self._listening():
            self._pick_click(pos)

    def _follow_mouse(self) -> None:
        self.flat_viewer.mouse_move_callbacks.append(self._on_flat_move)
        self.flat_viewer.mouse_drag_callbacks.append(self._on_flat_click)

    def _unfollow_mouse(self) -> None:
        fv = self.flat_viewer
        for cb, lst in (
            (self._on_flat_move, fv.mouse_move_callbacks),
            (self._on_flat_click, fv.mouse_drag_callbacks),
        ):
            if cb in lst:
                lst.remove(cb)

    # ---- measurement ------------------------------------------------------------------
    def measure(self, shapes_layer, index: int = -1) -> dict:
        """Measure shape ``index`` of a Shapes layer drawn on the view, in 3D on its flat
        mesh: lines and paths their 3D length, closed shapes the enclosed 3D area and the
        perimeter. The row is appended to :attr:`measurements`.

        Raises
        ------
        ValueError
            No shape, a shape of no length, or one that leaves the image
            (``MeasurementError``).
        """
        row = shape_row(
            self.flat_mesh,
            shapes_layer,
            index,
            to_flat=self.flat_point,
            unit=self.units,
            method=self.measure_method,
            surface=self.name,
        )
        self.measurements.append(row)
        self.events.measured(value=row)
        return row

    # ---- export -----------------------------------------------------------------------
    def export(self, directory, *, formats=("tiff",), meshes=("ply", "obj")) -> dict:
        """Write the view like the CLI (:func:`~napari_curved_sections.io.export_flat_view`):
        image, mask, distortion and pixel → 3D coordinate maps, and its 3D mesh.

        Returns
        -------
        dict
            Role (``"image"``, ``"coords"``, ``"ply"`` …) → path written.
        """
        if self.flat_image is None:
            raise ValueError(f"{self.name}: nothing to export yet (not rendered)")
        return export_flat_view(
            directory,
            self.flat_image,
            self.flat_mesh,
            dist=self._export_distortion(),
            units=self.units,
            formats=formats,
            meshes=meshes,
            metadata=self._export_metadata(),
        )

    def _export_distortion(self):
        return None

    def _export_metadata(self) -> dict | None:
        return None


@contextlib.contextmanager
def _unselected(layers):
    """Add layers to a napari ``LayerList`` without selecting them.

    napari makes a new layer the active one, which switches the layer controls and the
    highlights and back again when the caller restores the selection: about a third of
    the add's cost here. Its ``_activate_on_insert`` switch turns that off; without it
    (another napari), the active layer is restored after the add.
    """
    active = layers.selection.active
    switch = getattr(layers, "_activate_on_insert", None)
    if isinstance(switch, bool):
        layers._activate_on_insert = False
    try:
        yield
    finally:
        if isinstance(switch, bool):
            layers._activate_on_insert = switch
        if active is not None and active in layers and layers.selection.active is not active:
            layers.selection.active = active


def _on_steps(dims, axes, values) -> tuple:
    """World ``values`` of the dims ``axes`` moved onto their sliders' steps, as napari's
    sliders compute them.

    A point between steps is snapped by each slider in turn, each a new point: napari
    re-slices every layer once per axis (three times the slice move). Set on the steps,
    the sliders find nothing to change.
    """
    out = []
    for ax, value in zip(axes, values, strict=True):
        rng, n = dims.range[ax], int(dims.nsteps[ax])
        step = rng.step or 1
        k = min(max(round((float(value) - rng.start) / step), 0), max(n - 1, 0))
        out.append(rng.start + k * step)
    return tuple(out)
