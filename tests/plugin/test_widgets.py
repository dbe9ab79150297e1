"""Widgets through the npe2 manifest: they build, follow θ, and refuse bad input cleanly."""

import numpy as np
import pytest

from napari_curved_sections.plugin import viewer_api as api

PLUGIN = "napari-curved-sections"
WIDGETS = ("New marker curve", "Curve from path", "Ruled surface", "Coons surface")


def _snapshot(viewer):
    return [
        (
            ly.name,
            type(ly).__name__,
            np.asarray(ly.data[0] if type(ly).__name__ == "Surface" else ly.data).copy(),
        )
        for ly in viewer.layers
    ]


def _assert_intact(viewer, before):
    after = _snapshot(viewer)
    assert [a[:2] for a in after] == [b[:2] for b in before]
    for (_, _, a), (_, _, b) in zip(after, before, strict=True):
        np.testing.assert_array_equal(a, b)


def test_all_widgets_load_via_manifest(viewer):
    for name in WIDGETS:
        dock, widget = viewer.window.add_plugin_dock_widget(PLUGIN, name)
        assert dock is not None and widget is not None


def test_ruled_widget_builds_and_follows_theta(viewer, volume_layer, curve_points, qtbot):
    curve = api.add_marker_curve(viewer, curve_points, name="c")
    _, w = viewer.window.add_plugin_dock_widget(PLUGIN, "Ruled surface")
    w["curve"].value = curve
    w["volume"].value = volume_layer
    w["width"].value = 8.0
    w()
    (link,) = api.links(viewer)
    qtbot.waitUntil(lambda: not link.busy, timeout=20000)
    assert link.layer.name == "c ruled"
    ruling0 = link.result.surface.ruling.copy()
    w["theta"].value = 90.0
    qtbot.waitUntil(lambda: not link.busy and link.result.surface.theta == 90.0, timeout=20000)
    assert abs(np.dot(ruling0, link.result.surface.ruling)) < 1e-9


def test_coons_widget_reports_auto_orientation(
    viewer, volume_layer, curve_points, notifications, qtbot
):
    a = api.add_marker_curve(viewer, curve_points, name="a")
    b = api.add_marker_curve(viewer, (curve_points + [6, 0, 0])[::-1], name="b")
    c = api.add_marker_curve(viewer, curve_points + [12, 1, 0], name="c")
    _, w = viewer.window.add_plugin_dock_widget(PLUGIN, "Coons surface")
    w["curves"].value = [a, b, c]
    w["volume"].value = volume_layer
    report = w()
    assert "reversed b" in report
    assert any("reversed b" in m for m in notifications["info"])
    (link,) = api.links(viewer)
    qtbot.waitUntil(lambda: not link.busy, timeout=20000)
    assert link.result.surface.reversed.tolist() == [False, True, False]
    assert link.result.surface.n_patches == 2


@pytest.mark.parametrize("case", ["one_point", "two_d_volume", "coincident"])
def test_ruled_widget_bad_input(viewer, volume_layer, curve_points, notifications, case):
    curve = api.add_marker_curve(
        viewer, curve_points[:1] if case == "one_point" else curve_points, name="c"
    )
    flat = viewer.add_image(np.zeros((20, 20)), name="flat")
    _, w = viewer.window.add_plugin_dock_widget(PLUGIN, "Ruled surface")
    if case == "coincident":
        curve.data = np.repeat(curve_points[:1], 2, axis=0)
    w["curve"].value = curve
    w["volume"].value = flat if case == "two_d_volume" else volume_layer
    before = _snapshot(viewer)
    w()
    expected = {
        "one_point": "at least 2",
        "two_d_volume": "2 spatial dimension",
        "coincident": "all marker points coincide",
    }[case]
    assert len(notifications["error"]) == 1 and expected in notifications["error"][0]
    _assert_intact(viewer, before)
    assert api.links(viewer) == []


@pytest.mark.parametrize("case", ["one_curve", "same_curve_twice", "coincident_ends"])
def test_coons_widget_bad_input(viewer, volume_layer, curve_points, notifications, case):
    a = api.add_marker_curve(viewer, curve_points, name="a")
    b = api.add_marker_curve(viewer, curve_points[[0, 1, 2]] * [1, 1, 1] + [0, 3, 0], name="b")
    if case == "coincident_ends":
        b.data = np.array([curve_points[0], curve_points[1] + [0, 4, 0], curve_points[2]])
    _, w = viewer.window.add_plugin_dock_widget(PLUGIN, "Coons surface")
    w["curves"].value = {"one_curve": [a], "same_curve_twice": [a, a], "coincident_ends": [a, b]}[
        case
    ]
    w["volume"].value = volume_layer
    before = _snapshot(viewer)
    report = w()
    expected = {
        "one_curve": "at least 2 curves",
        "same_curve_twice": "listed twice",
        "coincident_ends": "share both end points",
    }[case]
    assert len(notifications["error"]) == 1 and expected in notifications["error"][0]
    assert report.startswith("error:")
    _assert_intact(viewer, before)


def test_curve_widgets_and_their_bad_input(viewer, notifications):
    _, w = viewer.window.add_plugin_dock_widget(PLUGIN, "New marker curve")
    w["name"].value = "mine"
    w()
    layer = viewer.layers["mine"]
    assert layer.mode == "add" and len(layer.data) == 0
    before = _snapshot(viewer)
    w["color"].value = "not-a-colour"
    w()
    assert len(notifications["error"]) == 1
    _assert_intact(viewer, before)

    shapes = viewer.add_shapes(
        [np.array([[0, 0, 0], [0, 0, 5], [0, 5, 5], [0, 5, 0]])], shape_type="rectangle", ndim=3
    )
    _, p = viewer.window.add_plugin_dock_widget(PLUGIN, "Curve from path")
    p["shapes"].value = shapes
    before = _snapshot(viewer)
    p()
    assert len(notifications["error"]) == 2 and "draw a path" in notifications["error"][1]
    _assert_intact(viewer, before)
    shapes.add_paths([np.array([[0, 1, 1], [0, 4, 9], [0, 8, 12]])])
    p()
    assert len(viewer.layers["Shapes path"].data) == 3
    # the spline displays are not offered
    assert [c for c in p["shapes"].choices if c is not None] == [shapes]
