"""Where the plugin's docks go in the main window: the panel and the flat canvas."""

from __future__ import annotations

import weakref

from qtpy.QtCore import QEvent, QObject, Qt
from qtpy.QtWidgets import QApplication, QDockWidget

from .._util import unwrap, window_open
from ..state import state_of

__all__ = [
    "FLAT_SHARE",
    "PANEL_SHARE",
    "arrange",
    "arrange_soon",
    "dock_of",
    "settle_layout",
    "when_closed",
]


def dock_of(widget):
    """The QDockWidget holding ``widget`` (None when it is not docked)."""
    w = widget
    while w is not None and not isinstance(w, QDockWidget):
        w = w.parent()
    return w


#: the panel's share of the left column's height (the layer list has the rest)
PANEL_SHARE = 0.6
#: the flat canvas's share of the right column when other docks (cross-sections) sit under it
FLAT_SHARE = 0.45


def arrange(viewer) -> None:
    """The panel on the left, tabbed with napari's layer controls; the flat canvas on the
    right, beside the main canvas.

    Stacked in one column, the docks' minimum heights add up and the window grows past
    the screen; side by side on the right, three columns leave the main canvas too
    narrow. Tabbed on the left, the panel costs no width of its own, and it keeps most of
    the column's height (:data:`PANEL_SHARE`; the layer list scrolls). On the right, the
    flat canvas and the docks under it (cross-sections) share the height.
    """
    viewer = unwrap(viewer)
    # the main canvas repaints once, after the docks are placed, not at each step
    # (a software-OpenGL repaint of the canvas costs a few hundred ms)
    canvas = viewer.window._qt_viewer.canvas.native
    frozen = canvas.updatesEnabled()
    canvas.setUpdatesEnabled(False)
    try:
        _arrange(viewer)
    finally:
        if frozen:
            canvas.setUpdatesEnabled(True)


def arrange_soon(viewer, *, queue=None):
    """:func:`arrange` over several event-loop turns, for the panel just docked.

    Each step lays the window out again (with the main canvas's repaint, a few hundred ms
    on a busy machine with software OpenGL); Qt lays it out between two steps, where
    :func:`arrange` runs a nested ``processEvents`` (which also ran every other pending
    event in the same turn). The steps go to ``queue`` (a :class:`~.turns.Turns`; a new
    one if None), which is returned.
    """
    from .turns import Turns

    ref = weakref.ref(unwrap(viewer))
    queue = Turns() if queue is None else queue

    def run(step):
        def one():
            viewer = ref()
            if viewer is not None and window_open(viewer):
                step(viewer)

        return one

    for step in (_tab_panel, _panel_width, _panel_height, _flat_column):
        queue.add(run(step))
    return queue


def _arrange(viewer) -> None:
    if _tab_panel(viewer):
        QApplication.processEvents()
        _panel_width(viewer)
    pdock = _panel_dock(viewer)
    if pdock is not None and not pdock.isFloating():
        QApplication.processEvents()
        _panel_height(viewer)
    _flat_column(viewer, settle=True)


def _panel_dock(viewer):
    panel = state_of(viewer).panel
    return None if panel is None else dock_of(panel)


def _tab_panel(viewer) -> bool:
    """The panel's dock on the left, tabbed with napari's layer controls (napari may dock
    it anywhere, the left column included, under the layer list); True if it moved."""
    pdock = _panel_dock(viewer)
    if pdock is None:
        return False
    win = viewer.window._qt_window
    left = Qt.DockWidgetArea.LeftDockWidgetArea
    controls = viewer.window._qt_viewer.dockLayerControls
    if win.dockWidgetArea(pdock) != left or controls not in win.tabifiedDockWidgets(pdock):
        if win.dockWidgetArea(pdock) != left:
            win.addDockWidget(left, pdock)
        win.tabifyDockWidget(controls, pdock)
        pdock.show()
        pdock.raise_()
        pdock._curved_tabbed = True  # the next step gives it its width
        return True
    return False


def _panel_width(viewer) -> None:
    pdock = _panel_dock(viewer)
    if pdock is not None and getattr(pdock, "_curved_tabbed", False):
        pdock._curved_tabbed = False
        win = viewer.window._qt_window
        win.resizeDocks([pdock], [340], Qt.Orientation.Horizontal)


def _panel_height(viewer) -> None:
    """The panel keeps :data:`PANEL_SHARE` of the left column's height."""
    pdock = _panel_dock(viewer)
    if pdock is None or pdock.isFloating():
        return
    win = viewer.window._qt_window
    layer_list = viewer.window._qt_viewer.dockLayerList
    left = Qt.DockWidgetArea.LeftDockWidgetArea
    if win.dockWidgetArea(layer_list) == left and layer_list.isVisible():
        column = pdock.height() + layer_list.height()
        share = int(column * PANEL_SHARE)
        win.resizeDocks([pdock, layer_list], [share, column - share], Qt.Orientation.Vertical)


def _flat_column(viewer, settle: bool = False) -> None:
    """The flat canvas and the main canvas share the width (``settle``: let Qt lay the
    window out first)."""
    canvas = state_of(viewer).live_canvas
    cdock = None if canvas is None else dock_of(canvas)
    if cdock is None:
        return
    if settle:
        QApplication.processEvents()
    win = viewer.window._qt_window
    main = viewer.window._qt_viewer.canvas.native
    share = (main.width() + cdock.width()) // 2  # the main and flat canvases share
    win.resizeDocks([cdock], [max(share, 380)], Qt.Orientation.Horizontal)
    _share_right_column(win, cdock)


def _share_right_column(win, cdock) -> None:
    """Give the flat canvas :data:`FLAT_SHARE` of the right column, the docks under it the
    rest (their minimum heights permitting)."""
    right = win.dockWidgetArea(cdock)
    others = [
        d
        for d in win.findChildren(QDockWidget)
        if d is not cdock
        and d.isVisible()
        and not d.isFloating()
        and win.dockWidgetArea(d) == right
        and abs(d.x() - cdock.x()) < 5  # the same column, not tabbed away
    ]
    if not others:
        return
    QApplication.processEvents()
    column = cdock.height() + sum(d.height() for d in others)
    flat = int(column * FLAT_SHARE)
    rest = (column - flat) // len(others)
    win.resizeDocks([cdock, *others], [flat] + [rest] * len(others), Qt.Orientation.Vertical)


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
