"""The workspace at 1600x1000 with a flat view, a straightened CPR and a cross-section docked.

Usage (headless): ``xvfb-run -a python scripts/workspace_shots.py PREFIX`` writes
``docs/workspace/PREFIX_window.png`` (the whole window) and ``PREFIX_panel.png`` (the panel
at its Vessels tab), and prints the measured sizes of the panel, the main canvas, the flat
toolbar, the measurement table and the lumen plot.
"""

import sys
from pathlib import Path

import napari
import numpy as np
from qtpy.QtWidgets import QApplication, QDockWidget, QToolBar, QToolButton

PLUGIN = "napari-curved-sections"
OUT = Path(__file__).resolve().parents[1] / "docs" / "workspace"


def _settle(n=30):
    for _ in range(n):
        QApplication.processEvents()


def main(prefix: str) -> None:
    from napari_curved_sections.plugin import app
    from napari_curved_sections.plugin.viewer_api_flat import flat_views

    viewer = napari.Viewer(show=True)
    viewer.window.resize(1600, 1000)
    app.build_demo(viewer)
    ct = viewer.layers["phantom CT"]
    (ctl,) = flat_views(viewer)
    img = ctl.result.image
    c = ctl.anchor + img.origin + 0.5 * np.asarray(img.shape) * img.pixel_size
    m = ctl.layers["measure"]
    m.add_lines(np.array([c - [0, 30], c + [0, 30]]) - np.asarray(m.translate))
    _, panel = viewer.window.add_plugin_dock_widget(PLUGIN, "Straightened CPR")
    panel.wait()  # docking fills the panel in over a few event-loop turns
    aorta = viewer.layers["aorta curve"]
    labels = next((ly for ly in viewer.layers if ly._type_string == "labels"), None)
    panel.cpr["curve"].value, panel.cpr["volume"].value = aorta, ct
    panel.cpr()  # the Vessels tab's buttons, as a person clicks them
    _settle()
    sections = panel.sections
    sections["curve"].value, sections["volume"].value = aorta, ct
    sections["labels"].value, sections["label"].value = labels, 6
    view = sections()  # returned at once: prepared in a worker, docked when ready
    if view is not None:
        view.wait(120)
    _settle(60)
    win = viewer.window._qt_window
    canvas = viewer.window._qt_viewer.canvas.native
    print(f"window {win.width()}x{win.height()} min height {win.minimumSizeHint().height()}")
    print(f"main canvas {canvas.width()}x{canvas.height()}")
    print(f"panel {panel.width()}x{panel.height()}")
    for dock in win.findChildren(QDockWidget):
        if dock.isVisible():
            hint = dock.minimumSizeHint()
            print(
                f"dock {dock.windowTitle()[:40]!r}: area {win.dockWidgetArea(dock).name} "
                f"{dock.width()}x{dock.height()} at {dock.x()},{dock.y()} "
                f"min {hint.width()}x{hint.height()}"
            )
    for bar in win.findChildren(QToolBar):
        if bar.isVisible() and bar.windowTitle() == "flat view":
            ext = bar.findChild(QToolButton, "qt_toolbar_ext_button")
            print(
                f"flat toolbar {bar.width()}x{bar.height()} needs {bar.sizeHint().width()} "
                f"chevron {'shown' if ext is not None and ext.isVisible() else 'hidden'}"
            )
    from napari_curved_sections.plugin._qt.section_panel import ProfilePlot

    for plot in win.findChildren(ProfilePlot):
        print(f"lumen plot {plot.width()}x{plot.height()}")
    viewer.screenshot(str(OUT / f"{prefix}_window.png"), canvas_only=False, flash=False)
    panel.grab().save(str(OUT / f"{prefix}_panel.png"))
    panel.show_entry("Cross-sections")
    _settle()
    panel.grab().save(str(OUT / f"{prefix}_panel_sections.png"))
    panel.show_entry("Flat measurements")
    _settle()
    panel.grab().save(str(OUT / f"{prefix}_panel_measure.png"))
    viewer.close()


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "shot")
