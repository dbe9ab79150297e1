"""Render docs/flat_cortex.png: the MNI grey-matter map opened with the NIfTI reader, a
Coons surface over the cortex (benchmarks/_cortex.py) in 3D and its flat view docked.

Usage (headless: under ``xvfb-run -a``)::

    PYTHONPATH=src:. python scripts/cortex_figure.py [docs/flat_cortex.png]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import napari
from qtpy.QtWidgets import QApplication

from benchmarks._cortex import MNI, cortex_document
from napari_curved_sections.io import open_volume, save_document
from napari_curved_sections.plugin.persistence import open_session


def main(out: str = "docs/flat_cortex.png") -> None:
    viewer = napari.Viewer(title="napari-curved-sections — MNI grey matter", show=True)
    viewer.window.resize(1600, 1000)
    (gm,) = viewer.open(MNI, plugin="napari-curved-sections")
    doc = cortex_document(open_volume(MNI), source=MNI)
    path = Path(tempfile.mkdtemp()) / "cortex.curved.json"
    save_document(doc, path)
    session = open_session(viewer, path, volume_layer=gm)
    link = session.surfaces["cortex"]
    link.wait(60.0)
    viewer.dims.ndisplay = 3
    gm.depiction = "plane"
    gm.plane.normal = (1.0, 0.0, 0.0)
    gm.plane.position = (100.0, 116.0, 98.0)  # axial plane, 28 mm above the AC
    gm.opacity = 0.8
    for layer in session.curves.values():
        layer.size = 2.0
    camera = viewer.scene.camera if hasattr(viewer, "scene") else viewer.camera
    # from above, behind and to the left; superior up on the screen
    camera.set_view_direction((-0.9, 0.8, 0.45), (1.0, 0.0, 0.0))
    camera.zoom *= 0.8
    app = QApplication.instance()
    for _ in range(20):
        app.processEvents()
    viewer.screenshot(out, canvas_only=False, flash=False)
    print(f"written {out}")
    viewer.close()


if __name__ == "__main__":
    main(*sys.argv[1:])
