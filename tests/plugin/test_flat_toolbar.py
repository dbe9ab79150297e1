"""The flat canvas's toolbar, fit on every new view / method / pixel size, orientation."""

import numpy as np
import pytest
from _plugin_refs import SCALE, TRANSLATE, make_volume

from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin._util import text_overlay

R_CYL = 15.0


@pytest.fixture
def cyl(make_napari_viewer):
    """A ruled surface on a circular arc in the plane z = 30: a cylinder with axis z."""
    viewer = make_napari_viewer(show=True)
    viewer.window.resize(1600, 1000)
    vol = viewer.add_image(make_volume(), scale=SCALE, translate=TRANSLATE, name="vol")
    t = np.deg2rad(np.linspace(-60.0, 60.0, 13))
    pts = np.stack([np.full_like(t, 30.0), 20 + R_CYL * np.sin(t), 32 + R_CYL * np.cos(t)], 1)
    curve = api.add_marker_curve(viewer, pts, name="arc")
    link = api.add_ruled_surface(viewer, curve, vol, width=20.0, theta=0.0, name="cyl")
    yield viewer, link
    fa.close_flat_views(viewer)


def _fits(ctl, qtbot):
    """The whole flat image is inside the visible part of the flat canvas."""
    qtbot.wait(30)
    fv, img = ctl.flat_viewer, ctl.result.image
    size = np.asarray(img.shape, float) * img.pixel_size
    lo = ctl.anchor + np.asarray(img.origin) - 0.5 * img.pixel_size
    camera = fv.scene.camera
    canvas = np.asarray(fv.canvas.size, float)
    half = 0.5 * canvas / camera.zoom  # world extent seen on each side of the centre
    centre = np.asarray(camera.center)[-2:]
    assert np.all(lo >= centre - half - 1e-6) and np.all(lo + size <= centre + half + 1e-6)
    assert np.max(size / (2 * half)) > 0.8  # and fills the canvas (not a dot)


def test_fit_after_new_view_method_and_pixel_size(cyl, qtbot):
    viewer, link = cyl
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")
    _fits(ctl, qtbot)
    ctl.flat_viewer.scene.camera.zoom *= 7.0  # the user zooms in
    fa.flatten_surface(viewer, link.layer, method="radial")
    _fits(ctl, qtbot)
    ctl.flat_viewer.scene.camera.center = (500.0, 500.0)
    fa.flatten_surface(viewer, link.layer, method="radial", pixel_size=0.5)
    _fits(ctl, qtbot)


def test_toolbar_tools_overlays_export_and_screenshot(cyl, qtbot, tmp_path):
    viewer, link = cyl
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")
    bar = fa.flat_canvas(viewer).toolbar
    # overlays: off except the boundary
    assert ctl.overlay_shown == {"directions": False, "lines": False, "boundary": True}
    overlays = ctl.layers["overlays"]
    n_edge = len(overlays.data)
    assert n_edge >= 1  # the boundary loop
    bar.actions_by_name["lines"].trigger()
    assert ctl.overlay_shown["lines"] and len(overlays.data) > n_edge
    bar.actions_by_name["lines"].trigger()
    assert len(overlays.data) == n_edge
    for tool, (kind, mode) in {
        "line": ("measure", "add_line"),
        "ellipse": ("measure", "add_ellipse"),
        "ROI": ("roi", "add_polygon"),
    }.items():
        bar.actions_by_name[tool].trigger()
        assert ctl.flat_viewer.layers.selection.active is ctl.layers[kind]
        assert ctl.layers[kind].mode == mode
    files = bar.export("tiff", tmp_path / "t")
    assert files["image"].exists()
    files = bar.export("mesh", tmp_path / "m")
    assert files["ply"].exists() and files["obj"].exists()
    png = bar.screenshot(tmp_path / "flat.png")
    from PIL import Image

    shot = np.asarray(Image.open(png).convert("L"), float)
    assert shot.std() > 5


def test_orientation_of_the_cylinder_view(cyl):
    viewer, link = cyl
    ctl = fa.flatten_surface(viewer, link.layer, method="ruled")
    o = ctl.orientation
    row, col = np.asarray(o["row"]), np.asarray(o["col"])
    np.testing.assert_allclose([np.linalg.norm(row), np.linalg.norm(col)], 1.0, atol=1e-9)
    assert abs(row @ col) < 1e-6  # the unroll is isometric: orthogonal axes
    # one axis is the cylinder axis (world z: S or I), the other is tangent to the arc
    axis_dot = np.abs([row[0], col[0]])
    assert axis_dot.max() == pytest.approx(1.0, abs=1e-6)
    along = (row, col)[int(np.argmax(axis_dot))]
    assert o["labels"][int(np.argmax(axis_dot))] == ("S" if along[0] > 0 else "I")
    text = text_overlay(ctl.flat_viewer).text
    assert text_overlay(ctl.flat_viewer).visible
    assert o["labels"][0] in text and o["labels"][1] in text


def test_at_most_six_layers_per_flat_view(cyl, qtbot):
    viewer, link = cyl
    n_main = len(viewer.layers)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")
    fv = ctl.flat_viewer
    assert len(fv.layers) <= 6 and set(ctl.layers.values()) == set(fv.layers)
    ctl.pick_flat(ctl.anchor + np.asarray(ctl.result.flat.focus_xy) + 0.5)
    assert len(fv.layers) <= 6  # the pick is drawn with the focus
    assert len(ctl.layers["focus"].data) == 2
    for name in ("directions", "lines"):
        fa.flat_canvas(viewer).toolbar.actions_by_name[name].trigger()
    assert len(fv.layers) <= 6
    kinds = {tuple(np.round(c, 2)) for c in np.asarray(ctl.layers["overlays"].edge_color)}
    assert len(kinds) >= 3  # boundary, directions and lines in one layer, own colours
    assert len(viewer.layers) == n_main + 1  # the 3D pick marker only
