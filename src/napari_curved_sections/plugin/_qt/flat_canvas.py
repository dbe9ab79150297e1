"""The docked flat canvas: a second napari ``ViewerModel`` drawn by its own ``QtViewer``.

The flat views live in their own 2D world (flat ``(row, col)`` in world units, mm) so
the main canvas keeps the volume's world (slice and 3D) and the two are visible side by
side without toggling layers (the napari-multiple-viewer-widget pattern). The widget
adds a status line under the canvas (the text also goes to the main viewer's status
bar) and the flat viewer's layer controls collapse into the canvas's own layer list.
When the dock is resized (another dock arrives, the window changes), a view the user has
not zoomed or panned since it was last fitted is fitted again, so nothing is cut off.
"""

from __future__ import annotations

import contextlib

import numpy as np
from qtpy.QtCore import QCoreApplication, QEvent, Qt
from qtpy.QtWidgets import QLabel, QSplitter, QVBoxLayout, QWidget

from .._util import camera_of
from .events import restartable_timer
from .flat_toolbar import FlatToolbar

__all__ = ["FlatCanvas"]


class FlatCanvas(QWidget):
    """A flat-view canvas to dock in the main window.

    Parameters
    ----------
    viewer : napari.Viewer
        The main viewer (its status bar shows what the flat canvas hovers).

    Attributes
    ----------
    flat_viewer : napari.components.ViewerModel
        Model of the flat world; its scale bar is on (layer scale = pixel size).
    qt_viewer : napari.qt.QtViewer
    status : QLabel
    toolbar : FlatToolbar
    controller : FlatViewController or None
        The flat view on screen (the toolbar acts on it).
    """

    def __init__(self, viewer, parent=None):
        from napari.components import ViewerModel
        from napari.qt import QtViewer

        super().__init__(parent)
        self.viewer = viewer
        self.flat_viewer = ViewerModel(title="flat view")
        self.flat_viewer.canvas.overlays.scale_bar.visible = True
        with _shortcuts_as_bound():
            self.qt_viewer = QtViewer(self.flat_viewer)
        self.qt_viewer.setParent(self)
        self.status = QLabel("", self)
        self.status.setWordWrap(True)
        # napari's own hover status is a dict; the flat views write text
        self.flat_viewer.events.status.connect(
            lambda e: self.status.setText(e.value) if isinstance(e.value, str) else None
        )
        split = QSplitter(Qt.Orientation.Vertical, self)
        split.addWidget(self.qt_viewer)
        split.addWidget(self.qt_viewer.layers)
        split.setStretchFactor(0, 5)
        split.setSizes([640, 110])
        self.controller = None  # the flat view on screen (set by flatten_surface)
        self.toolbar = FlatToolbar(self, self)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.toolbar, 0)
        layout.addWidget(split, 1)
        layout.addWidget(self.status, 0)
        # never narrower than the toolbar (no tool behind an overflow chevron); low enough
        # that a flat view and a cross-section stack in a 1000 px window
        self.setMinimumWidth(max(380, self.toolbar.sizeHint().width()))
        self.setMinimumHeight(280)
        self._closed = False
        # refit on resize while the camera is where the last fit put it
        self._fitted = None
        self.flat_viewer.events.reset_view.connect(self._remember_fit)
        self._refit_timer = restartable_timer(self._refit)

    def _camera(self) -> tuple:
        cam = camera_of(self.flat_viewer)
        return (*np.asarray(cam.center, float)[-2:], float(cam.zoom))

    def _remember_fit(self, event=None) -> None:
        self._fitted = self._camera()

    def resizeEvent(self, event):
        super().resizeEvent(event)
        if not self._closed:
            self._refit_timer.start(60)  # after the embedded canvas has its new size

    def _refit(self) -> None:
        if self._closed or self._fitted is None or not len(self.flat_viewer.layers):
            return
        if np.allclose(self._camera(), self._fitted, rtol=1e-6, atol=1e-9):
            self.flat_viewer.reset_view()  # the user has not moved it: fit the new size

    def show_controller(self, ctl) -> None:
        """Make ``ctl`` the flat view the toolbar acts on; its overlays follow the toggles."""
        self.controller = ctl
        for name, shown in self.toolbar.overlay_states().items():
            ctl.set_overlay(name, shown)

    def close_canvas(self) -> None:
        """Close the embedded QtViewer (its canvas and layer list)."""
        if self._closed:
            return
        self._closed = True
        self.flat_viewer.layers.clear()
        qt_viewer, self.qt_viewer = self.qt_viewer, None
        qt_viewer.close()
        qt_viewer.setParent(None)
        qt_viewer.deleteLater()
        # destroy it now, not at the next event-loop turn: the main window may be closing
        QCoreApplication.sendPostedEvents(qt_viewer, QEvent.Type.DeferredDelete)

    def closeEvent(self, event):
        self.close_canvas()
        super().closeEvent(event)


@contextlib.contextmanager
def _shortcuts_as_bound():
    """Make a second ``QtViewer`` without binding napari's shortcuts again.

    A new QtViewer unbinds and binds every shortcut of the settings in napari's global
    action manager, and each change refreshes every welcome screen and tooltip of the
    window: here about a quarter of the new canvas's UI-thread time. The main window's
    QtViewer bound them already (the same global bindings), so the second one skips it.
    """

    from napari._qt.qt_viewer import QtViewer

    bind = QtViewer.__dict__.get("_bind_shortcuts")
    if bind is None:  # another napari: make it as it is
        yield
        return
    QtViewer._bind_shortcuts = lambda self: None
    try:
        yield
    finally:
        QtViewer._bind_shortcuts = bind
