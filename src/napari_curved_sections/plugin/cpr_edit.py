"""Editing a curve from its straightened CPR: the control points as handles on the CPR.

Control point ``p_j`` of the CPR's curve lies on the centre column at its arc length
``s_j``, so its handle sits at the flat point ``(s_j, 0)``. Dragging the handle to ``(s,
l)`` moves ``p_j`` to ``p_j + l N_φ(s_j)``: along the CPR's lateral direction there (the
drag's component along the curve is dropped; sliding a point along its own curve does not
change the curve's shape). The move is one ordinary edit of the curve layer, so the CPR,
the cross-sections and the surfaces built on the curve follow, and Ctrl+Z undoes it — in
the CPR's canvas as in the main one.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_finite
from ..geometry.frames import turn
from .curves import _curve_colour, world_points
from .state import state_of

__all__ = ["CPREditing"]

# handle diameter in CPR pixels
_HANDLE_PIXELS = 5.0


def _merged_runs(pts: np.ndarray) -> list[np.ndarray]:
    """Rows of the layer's points that make each control point of its :class:`MarkerCurve`
    (consecutive duplicates are merged into one, the rule of ``merge_duplicates``)."""
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    scale = max(float(np.abs(pts).max(initial=0.0)), 1.0)
    starts = np.flatnonzero(np.concatenate([[True], chords > 1e-12 * scale]))
    return np.split(np.arange(len(pts)), starts[1:])


def bind_undo_keys(keymap, viewer) -> None:
    """Ctrl+Z / Ctrl+Shift+Z on ``keymap`` (a viewer model) undo / redo ``viewer``'s curve
    edits (its :class:`~.undo.CurveHistory`)."""

    def step(redo: bool):
        mgr = state_of(viewer).curves
        history = getattr(mgr, "history", None)
        if history is not None:
            history.redo() if redo else history.undo()

    keymap.bind_key("Control-Z", lambda _v: step(False), overwrite=True)
    keymap.bind_key("Control-Shift-Z", lambda _v: step(True), overwrite=True)


class CPREditing:
    """The editing side of a :class:`~.vessel.CPRView`: handles on the control points.

    Attributes
    ----------
    handles_layer : napari.layers.Points
        One point per control point at its flat ``(s, 0)``; select mode: drag one sideways
        to move the control point in 3D.
    """

    handles_layer = None
    _placing = False

    def _add_handles(self) -> None:
        fv = self.canvas.flat_viewer
        units = self._units()
        self.handles_layer = fv.add_points(
            self._handle_positions(),
            ndim=2,
            name=f"{self.name} handles",
            size=max(self.image.pixel_size * _HANDLE_PIXELS, 1e-3),
            face_color=[_curve_colour(self.curve_layer)],
            border_color="black",
            border_width=0.15,
            units=(units, units),
        )
        self.handles_layer.mode = "select"  # picked in the canvas's layer list: drag
        self.handles_layer.events.data.connect(self._on_handles)
        fv.layers.selection.active = self.layer  # a click on the CPR still marks 3D
        bind_undo_keys(fv, self.viewer)

    def _handle_positions(self) -> np.ndarray:
        """Canvas data positions of the handles: flat ``(s_j, 0)`` of the control points."""
        s = self.image._frames.arc.knot_arc_lengths()
        return np.column_stack([s, np.zeros_like(s)]) + self.canvas_offset()

    def _place_handles(self) -> None:
        """Put the handles back on the control points of the CPR on screen."""
        layer = self.handles_layer
        if layer is None:
            return
        self._placing = True
        try:
            layer.data = self._handle_positions()
            layer.size = max(self.image.pixel_size * _HANDLE_PIXELS, 1e-3)
        finally:
            self._placing = False

    def _on_handles(self, event) -> None:
        if self._placing or self.closed:
            return
        action = getattr(event, "action", "")
        action = str(getattr(action, "value", action))
        if action.endswith("ing"):
            return
        data = np.asarray(self.handles_layer.data, dtype=float)
        n = len(self.image._frames.arc.curve.points)
        if action != "changed" or len(data) != n:  # handles are not added nor deleted
            self._place_handles()
            return
        moved = sorted({int(i) % n for i in getattr(event, "data_indices", ())})
        lateral = (data[moved] - self.canvas_offset())[:, 1]  # the layer's data is flat
        try:
            self.move_control_points(moved, lateral)
        except ValueError as exc:
            from .feedback import notify

            notify("error", f"{self.name}: control point not moved: {exc}")
            self._place_handles()

    def move_control_point(self, index, lateral) -> np.ndarray:
        """Move control point ``index`` by ``lateral`` world units across the CPR.

        The point moves along the CPR's lateral direction ``N_φ(s)`` at its arc length
        ``s`` (the direction of the CPR's columns there): ``p + lateral · N_φ(s)``. One
        edit of the curve layer: the CPR, the cross-sections and the surfaces follow, and
        Ctrl+Z undoes it.

        Parameters
        ----------
        index : int
            The control point, in curve order (negative: from the end).
        lateral : float
            Offset, world units (positive: towards the CPR's right-hand columns, ``+l``).

        Returns
        -------
        ndarray, shape (3,)
            The control point's new world position ``(z, y, x)``.

        Raises
        ------
        ValueError
            ``index`` is not a control point of the curve or ``lateral`` is not a finite
            number (nothing changes then).
        """
        return self.move_control_points([index], [lateral])[0]

    def move_control_points(self, indices, laterals) -> np.ndarray:
        """Move several control points at once (one edit, one undo step); see
        :meth:`move_control_point`. Returns their new world positions ``(k, 3)``."""
        frames = self.image._frames
        n = len(frames.arc.curve.points)
        rows = []
        for index in indices:
            if isinstance(index, bool) or not isinstance(index, int | np.integer):
                raise ValueError(f"index must be an int (a control point), got {index!r}")
            if not -n <= int(index) < n:
                raise ValueError(
                    f"index {index} is not a control point of curve {self.curve_layer.name!r}"
                    f" (it has {n}: 0 … {n - 1})"
                )
            rows.append(int(index) % n)
        shift = np.array([as_finite(v, "lateral") for v in np.atleast_1d(laterals)])
        if len(shift) != len(rows):
            raise ValueError(f"give one lateral offset per index ({len(rows)}), got {len(shift)}")
        layer = self.curve_layer
        pts = world_points(layer)
        runs = _merged_runs(pts)
        if len(runs) != n:
            raise ValueError(
                f"the CPR is out of date with curve {layer.name!r} ({n} control points shown, "
                f"{len(runs)} in the layer); fix the curve so the CPR can follow it"
            )
        s = frames.arc.knot_arc_lengths()[rows]
        _, _, normal, binormal, _ = frames.at(s)
        lateral_dir, _ = turn(normal, binormal, self.image.angle)
        new = pts.copy()
        for j, d in zip(rows, shift[:, None] * lateral_dir, strict=True):
            new[runs[j]] = pts[runs[j][0]] + d
        data = np.array(layer.data, dtype=float, copy=True)
        changed = np.concatenate([runs[j] for j in rows])
        data[changed] = np.asarray(layer._data_to_world.inverse(new[changed]))
        layer.data = data
        return new[[runs[j][0] for j in rows]]
