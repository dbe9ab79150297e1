"""Undo / redo of marker-curve edits: add, move, delete and reorder points.

One history per viewer, fed by the :class:`~.curves.CurveManager` after every finished
edit (a drag is one step; an added point moved to its best place is one step). Undo sets
the curve layer's points back, so the spline, the slice crossings and the live surfaces
follow as after any edit. Ctrl+Z / Ctrl+Shift+Z on the main canvas.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CurveHistory"]

_LIMIT = 200


class CurveHistory:
    """Undo / redo stacks of a viewer's marker-curve edits.

    Parameters
    ----------
    viewer : napari.Viewer
    manager : CurveManager
        Calls :meth:`record` after every change of a curve's points.
    """

    def __init__(self, viewer, manager):
        self.viewer = viewer
        self.undo_stack: list = []  # (layer, data before, data after)
        self.redo_stack: list = []
        self._seen: dict = {}  # id(layer) -> (layer, data last seen)
        self._applying = False
        manager.connect(self.record)
        for layer in manager.curve_layers():
            self._seen[id(layer)] = (layer, np.array(layer.data, copy=True))
        viewer.bind_key("Control-Z", lambda v: self.undo(), overwrite=True)
        viewer.bind_key("Control-Shift-Z", lambda v: self.redo(), overwrite=True)

    def record(self, layer) -> None:
        """Note the layer's new points as one step (called after every edit)."""
        now = np.array(layer.data, copy=True)
        _, before = self._seen.get(id(layer), (layer, None))
        self._seen[id(layer)] = (layer, now)
        if self._applying or before is None:
            return
        if before.shape == now.shape and np.array_equal(before, now):
            return
        self.undo_stack.append((layer, before, now))
        del self.undo_stack[:-_LIMIT]
        self.redo_stack.clear()

    def undo(self) -> bool:
        """Undo the last curve edit; False when there is none."""
        return self._step(self.undo_stack, self.redo_stack, before=True)

    def redo(self) -> bool:
        """Redo the last undone edit; False when there is none."""
        return self._step(self.redo_stack, self.undo_stack, before=False)

    def _step(self, source, target, *, before: bool) -> bool:
        while source:
            layer, old, new = source.pop()
            if layer in self.viewer.layers:
                break
        else:
            self.viewer.status = "nothing to " + ("undo" if before else "redo")
            return False
        self._applying = True
        try:
            layer.data = old if before else new
        finally:
            self._applying = False
        self._seen[id(layer)] = (layer, np.array(layer.data, copy=True))
        target.append((layer, old, new))
        verb = "undone" if before else "redone"
        self.viewer.status = f"{layer.name}: edit {verb} ({len(layer.data)} points)"
        return True
