"""The flat canvas's toolbar: fit, drawing tools, pick, export, screenshot, turn, overlays.

Each action works on the flat view on screen (``FlatCanvas.controller``). The drawing
tools put that view's measure (line, path, polygon, ellipse) or ROI layer in the matching
add mode, so nobody needs to know the layer or napari's keys; *Pick* goes back to
clicking (a click marks the point in 3D).
"""

from __future__ import annotations

from pathlib import Path

from qtpy.QtWidgets import QFileDialog, QMenu, QToolBar, QToolButton

__all__ = ["OVERLAYS", "TOOLS", "FlatToolbar"]

#: tool -> (layer kind, napari mode, tooltip)
TOOLS = {
    "line": ("measure", "add_line", "Measure a length: drag a line on the flat view"),
    "path": ("measure", "add_path", "Measure along a path: click vertices, double-click ends"),
    "polygon": ("measure", "add_polygon", "Measure an area: click a polygon, double-click ends"),
    "ellipse": ("measure", "add_ellipse", "Measure an area (and radius around the focus)"),
    "ROI": ("roi", "add_polygon", "Draw a region: re-flatten with the plane optimal for it"),
    "pick": ("focus", "pan_zoom", "Click to mark the point in 3D; drag the focus to re-flatten"),
}
#: overlay toggle -> (overlay kind, shown by default)
OVERLAYS = {
    "directions": ("directions", False),
    "lines": ("lines", False),
    "boundary": ("boundary", True),
}


class FlatToolbar(QToolBar):
    """Actions on the flat view shown in a :class:`~.flat_canvas.FlatCanvas`."""

    def __init__(self, canvas, parent=None):
        super().__init__("flat view", parent)
        self.canvas = canvas
        self.actions_by_name = {}
        self._add("fit", "Fit the whole flat image in the canvas", self.fit)
        self.addSeparator()
        for name, (_, _, tip) in TOOLS.items():
            act = self._add(name, tip, lambda *_, n=name: self.use_tool(n))
            act.setCheckable(True)
        self.addSeparator()
        export = QMenu(self)
        formats = (("TIFF…", "tiff"), ("OME-Zarr…", "zarr"), ("Mesh (PLY, OBJ)…", "mesh"))
        for label, kind in formats:
            export.addAction(label, lambda k=kind: self.export(k))
        button = QToolButton(self)
        button.setText("export")
        button.setToolTip("Export the flat view like the CLI: TIFF, OME-Zarr or the mesh")
        button.setMenu(export)
        button.setPopupMode(QToolButton.ToolButtonPopupMode.InstantPopup)
        self.addWidget(button)
        self._add("screenshot", "Save a PNG of the flat canvas", lambda *_: self.screenshot())
        self.addWidget(self._turn_button())
        self.addSeparator()
        # the overlay toggles share one "show" menu, so every tool fits a narrow dock
        # (no overflow chevron hiding one of them)
        shows = QMenu(self)
        for name, (_, shown) in OVERLAYS.items():
            act = shows.addAction(name)
            act.setToolTip(f"Show the {name} overlay")
            act.setCheckable(True)
            act.setChecked(shown)
            act.toggled.connect(lambda on, n=name: self.toggle(n, on))
            self.actions_by_name[name] = act
        shows.setToolTipsVisible(True)
        show = QToolButton(self)
        show.setText("show")
        show.setToolTip("Overlays on the flat view: " + ", ".join(OVERLAYS))
        show.setMenu(shows)
        show.setPopupMode(QToolButton.ToolButtonPopupMode.InstantPopup)
        self.addWidget(show)

    def _turn_button(self) -> QToolButton:
        """ "turn": rotate the flat view by 90°, mirror it, or put S / A up (display only)."""
        menu = QMenu(self)
        for label, change in (
            ("Rotate 90° left", {"by": 90}),
            ("Rotate 90° right", {"by": 270}),
            ("Mirror left-right", {"mirror": True}),
            ("Superior up", {"up": "S"}),
            ("Anterior up", {"up": "A"}),
            ("As flattened", {}),
        ):
            menu.addAction(label, lambda c=change: self.turn(**c))
        button = QToolButton(self)
        button.setText("turn")
        button.setToolTip(
            "Turn the flat view on screen (90° steps, mirror, or a direction up); picks, "
            "measurements and exports are unchanged"
        )
        button.setMenu(menu)
        button.setPopupMode(QToolButton.ToolButtonPopupMode.InstantPopup)
        self.turn_button = button
        return button

    def turn(self, *, by: int = 0, mirror: bool = False, up: str | None = None) -> dict | None:
        """Turn the flat view on screen: ``by`` degrees more, ``mirror`` toggled, or ``up``
        put up; nothing given: back to as flattened (``set_display`` of the controller)."""
        ctl = self.controller
        if ctl is None:
            return None
        d = ctl.display
        try:
            if up is not None:
                return ctl.set_display(flip=d["flip"], up=up)
            if by or mirror:
                flip = d["flip"] != mirror
                return ctl.set_display(rotate=(d["rotate"] + by) % 360, flip=flip)
            return ctl.set_display()
        except ValueError as exc:
            from ..feedback import notify

            notify("error", f"flat view not turned: {exc}")
            return None

    def _add(self, name, tip, slot):
        act = self.addAction(name)
        act.setToolTip(tip)
        act.triggered.connect(slot)
        self.actions_by_name[name] = act
        return act

    @property
    def controller(self):
        return self.canvas.controller

    def fit(self, *_args) -> None:
        """Fit the flat image on screen into the canvas."""
        if self.controller is not None:
            self.controller.fit()

    def use_tool(self, name: str) -> None:
        """Select the layer of tool ``name`` and put it in its add mode."""
        for other, act in self.actions_by_name.items():
            if other in TOOLS:
                act.setChecked(other == name)
        ctl = self.controller
        if ctl is None:
            return
        kind, mode, _ = TOOLS[name]
        layer = ctl.layers[kind]
        self.canvas.flat_viewer.layers.selection.active = layer
        layer.mode = mode

    def toggle(self, name: str, shown: bool) -> None:
        """Show or hide one overlay of the flat view."""
        if self.controller is not None:
            self.controller.set_overlay(OVERLAYS[name][0], bool(shown))

    def overlay_states(self) -> dict:
        """``overlay -> shown`` as the toggles say."""
        return {n: self.actions_by_name[n].isChecked() for n in OVERLAYS}

    def export(self, kind: str, directory=None) -> dict | None:
        """Export like the CLI: ``kind`` "tiff", "zarr" or "mesh" into ``directory``."""
        ctl = self.controller
        if ctl is None:
            return None
        if directory is None:
            directory = QFileDialog.getExistingDirectory(self, f"Export the flat view ({kind})")
            if not directory:
                return None
        formats = {"tiff": ("tiff",), "zarr": ("zarr",), "mesh": ()}[kind]
        meshes = ("ply", "obj") if kind == "mesh" else ()
        try:
            return ctl.export(directory, formats=formats, meshes=meshes)
        except (ValueError, OSError) as exc:
            from ..feedback import notify

            notify("error", f"export failed: {exc}")
            return None

    def screenshot(self, path=None) -> str | None:
        """Save a PNG of the flat canvas (asks for a file when ``path`` is None)."""
        if path is None:
            path, _ = QFileDialog.getSaveFileName(self, "Flat view screenshot", "", "PNG (*.png)")
            if not path:
                return None
        self.canvas.qt_viewer.screenshot(str(path), flash=False)
        return str(Path(path))
