"""Screenshots of the README tutorial steps, driven through the Plugins-menu entries.

Usage (headless): ``xvfb-run -a python scripts/tutorial_shots.py PREFIX`` writes
``docs/workspace/PREFIX_<n>_<step>.png`` from a 1600x1000 window.
"""

import sys
from pathlib import Path

import napari
import numpy as np
from qtpy.QtWidgets import QApplication

from napari_curved_sections.plugin.samples import wait_for_sample

PLUGIN = "napari-curved-sections"
OUT = Path(__file__).resolve().parents[1] / "docs" / "workspace"


def _settle(n=20):
    for _ in range(n):
        QApplication.processEvents()


def _shot(viewer, prefix, name):
    from napari_curved_sections.plugin._qt.panel import panel_of

    if panel_of(viewer) is not None:
        panel_of(viewer).wait()  # docking fills the panel in over a few event-loop turns
    _settle()
    path = OUT / f"{prefix}_{name}.png"
    viewer.screenshot(str(path), canvas_only=False, flash=False)
    win = viewer.window._qt_window
    print(
        f"{path.name}: window {win.width()}x{win.height()}, "
        f"canvas {viewer.window._qt_viewer.canvas.native.width()} px wide"
    )


def main(prefix: str) -> None:
    from napari_curved_sections.plugin import viewer_api as api
    from napari_curved_sections.plugin.viewer_api_flat import flat_views

    viewer = napari.Viewer(show=True)
    viewer.window.resize(1600, 1000)
    viewer.open_sample(PLUGIN, "phantom_small")
    wait_for_sample(viewer)
    _shot(viewer, prefix, "1_sample")
    viewer.window.add_plugin_dock_widget(PLUGIN, "New marker curve")
    _shot(viewer, prefix, "2_curves")
    _, coons = viewer.window.add_plugin_dock_widget(PLUGIN, "Coons surface")
    names = ("coons_1 curve", "coons_2 curve", "coons_3 curve", "coons_4 curve")
    coons["curves"].value = [viewer.layers[n] for n in names]
    coons["volume"].value = viewer.layers["phantom CT"]
    coons()
    (link,) = api.links(viewer)
    link.wait(60)
    viewer.dims.ndisplay = 3
    _shot(viewer, prefix, "3_coons")
    _, fw = viewer.window.add_plugin_dock_widget(PLUGIN, "Flatten surface")
    fw.surface.reset_choices()
    fw.surface.value = link.layer
    fw.flatten()  # returns at once: the flat view is rendered in a worker
    (ctl,) = flat_views(viewer)
    ctl.wait(120)
    _shot(viewer, prefix, "4_flatten")
    viewer.window.add_plugin_dock_widget(PLUGIN, "Flat measurements")
    img = ctl.result.image
    c = ctl.anchor + img.origin + 0.5 * np.asarray(img.shape) * img.pixel_size
    m = ctl.layers["measure"]
    m.add_lines(np.array([c - [0, 30], c + [0, 30]]) - np.asarray(m.translate))
    _shot(viewer, prefix, "5_measure")
    viewer.close()


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "shot")
