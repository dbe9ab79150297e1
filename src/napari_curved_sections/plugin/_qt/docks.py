"""Where the plugin's docks go in the main window: the panel and the flat canvas."""

from __future__ import annotations

import weakref

from qtpy.QtCore import QEvent, QObject, Qt
from qtpy.QtWidgets import QApplication, QDockWidget

from .._util import unwrap
from ..state import state_of

__all__ = ["arrange", "dock_of", "settle_layout", "when_closed"]


def dock_of(widget):
    """The QDockWidget holding ``widget`` (None when it is not docked)."""
    w = widget
    while w is not None and not isinstance(w, QDockWidget):
        w = w.parent()
    return w


def arrange(viewer) -> None:
    """The panel on the left, tabbed with napari's layer controls; the flat canvas alone
    on the right, beside the main canvas.

    Stacked in one column, the docks' minimum heights add up and the window grows past
    the screen; side by side on the right, three columns leave the main canvas too
    narrow. Tabbed on the left, the panel costs no width of its own.
    """
    viewer = unwrap(viewer)
    panel = state_of(viewer).panel
    pdock = None if panel is None else dock_of(panel)
    win = viewer.window._qt_window
    if pdock is not None and win.dockWidgetArea(pdock) != Qt.DockWidgetArea.LeftDockWidgetArea:
        controls = viewer.window._qt_viewer.dockLayerControls
        win.addDockWidget(Qt.DockWidgetArea.LeftDockWidgetArea, pdock)
        win.tabifyDockWidget(controls, pdock)
        pdock.show()
        pdock.raise_()
        QApplication.processEvents()
        win.resizeDocks([pdock], [340], Qt.Orientation.Horizontal)
    canvas = state_of(viewer).live_canvas
    cdock = None if canvas is None else dock_of(canvas)
    if cdock is not None:
        QApplication.processEvents()
        main = viewer.window._qt_viewer.canvas.native
        share = (main.width() + cdock.width()) // 2  # the main and flat canvases share
        win.resizeDocks([cdock], [max(share, 380)], Qt.Orientation.Horizontal)


def settle_layout() -> None:
    """Let Qt lay out what was just docked (sizes are known afterwards)."""
    QApplication.processEvents()


def when_closed(viewer, callback) -> None:
    """Call ``callback(viewer)`` once the viewer's main canvas closes (installed once)."""
    qt_viewer = viewer.window._qt_viewer
    if getattr(qt_viewer, "_flat_close_filter", None) is not None:
        return
    ref = weakref.ref(viewer)

    class _Filter(QObject):
        def eventFilter(self, obj, event):
            if event.type() == QEvent.Type.Close and ref() is not None:
                callback(ref())
            return False

    filt = _Filter(qt_viewer)
    qt_viewer.installEventFilter(filt)
    qt_viewer._flat_close_filter = filt
