"""A docked flat canvas keeps its view fitted when the dock is resized, until the user
zooms or pans (issue 22: with a CPR and a cross-section docked, nothing is cut off)."""

import numpy as np
from _plugin_refs import SCALE, TRANSLATE, coons_sheet, make_volume

from napari_curved_sections.plugin import viewer_api_flat as fa


def _fits(canvas) -> bool:
    """The flat image's whole extent is inside the canvas at the current zoom."""
    fv = canvas.flat_viewer
    extent = np.asarray(fv.layers.extent.world)[:, -2:]
    size = (extent[1] - extent[0]) * fv.scene.camera.zoom  # world -> canvas pixels
    h, w = fv.canvas.size
    return bool(size[0] <= h + 1 and size[1] <= w + 1)


def test_the_view_refits_after_a_resize_until_the_user_zooms(viewer, qtbot):
    vol = viewer.add_image(make_volume(), scale=SCALE, translate=TRANSLATE, name="vol")
    link = coons_sheet(viewer, vol)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel", pixel_size=1.0)
    ctl.wait()
    canvas = fa.flat_canvas(viewer)
    qtbot.waitUntil(lambda: _fits(canvas), timeout=5000)
    zoom0 = canvas.flat_viewer.scene.camera.zoom
    canvas.resize(canvas.width(), max(canvas.minimumHeight(), canvas.height() // 3))
    qtbot.waitUntil(lambda: canvas.flat_viewer.scene.camera.zoom < zoom0, timeout=5000)
    qtbot.waitUntil(lambda: _fits(canvas), timeout=5000)
    # the user zooms in: a resize keeps their zoom
    canvas.flat_viewer.scene.camera.zoom *= 3.0
    zoomed = canvas.flat_viewer.scene.camera.zoom
    canvas.resize(canvas.width(), canvas.height() + 200)
    qtbot.wait(300)
    assert canvas.flat_viewer.scene.camera.zoom == zoomed
