"""Vessels from the image alone, in napari: two clicks → a centerline curve, "Segment lumen"
→ a Labels layer, "Find stenosis" → the narrowest section marked — driven through the
docked widgets, checked against the scene's closed-form axis, radius and narrowing."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from napari_curved_sections.plugin import vessel_image as vi
from napari_curved_sections.plugin._qt.vessel_image_widgets import (
    make_centerline_between_widget,
    make_segment_lumen_widget,
    make_stenosis_widget,
)
from napari_curved_sections.plugin.viewer_api import marker_curve_layers

SCALE = np.array([1.0, 0.8, 0.8])
R_BEND, R_TUBE, R_STEN = 14.0, 2.5, 1.25
CENTRE = np.array([8.0, 2.0, 2.0])
SPAN = np.pi / 2
S_STEN = 0.5 * R_BEND * SPAN


def _axis(theta):
    th = np.asarray(theta, float)
    return np.stack(
        [
            np.full_like(th, CENTRE[0]),
            CENTRE[1] + R_BEND * np.sin(th),
            CENTRE[2] + R_BEND * np.cos(th),
        ],
        -1,
    )


@pytest.fixture(scope="module")
def scene():
    shape = (16, 26, 26)
    theta = np.linspace(0.0, SPAN, 3000)
    axis = _axis(theta)
    grid = np.stack(
        np.meshgrid(*[np.arange(n) * h for n, h in zip(shape, SCALE, strict=True)], indexing="ij"),
        -1,
    ).reshape(-1, 3)
    d, i = cKDTree(axis).query(grid)
    x = np.clip((theta[i] * R_BEND - S_STEN) / 2.5, -1.0, 1.0)
    r = R_TUBE - (R_TUBE - R_STEN) * np.cos(0.5 * np.pi * x) ** 2
    frac = np.clip(r - d + 0.5, 0.0, 1.0).reshape(shape)
    rng = np.random.default_rng(3)
    image = (40.0 + 260.0 * frac + rng.normal(0.0, 10.0, shape)).astype(np.float32)
    return image, cKDTree(axis), theta


def _dock(viewer, factory):
    w = factory()
    viewer.window.add_dock_widget(w)
    w.reset_choices()
    return w


def _wait_for_layer(qtbot, viewer, name, notifications):
    """Wait for the layer a form's worker adds (a worker can finish before a waitSignal on
    its ``finished`` connects, on a busy machine: the signal is then lost)."""
    qtbot.waitUntil(lambda: name in viewer.layers or bool(notifications["error"]), timeout=120_000)
    assert not notifications["error"], notifications["error"]


def test_two_clicks_segment_and_stenosis(viewer, scene, qtbot, notifications):
    image, tree, _ = scene
    img = viewer.add_image(image, scale=SCALE, name="scan")
    ends = viewer.add_points(_axis([0.12, SPAN - 0.12]) + [0.0, 0.5, -0.4], name="ends")
    cw = _dock(viewer, make_centerline_between_widget)
    cw.image.value, cw.points.value = img, ends
    cw()
    _wait_for_layer(qtbot, viewer, "scan centerline", notifications)
    curve_layer = viewer.layers["scan centerline"]
    assert curve_layer in marker_curve_layers(viewer)
    from napari_curved_sections.plugin.curves import curve_from_layer

    curve = curve_from_layer(curve_layer)
    off, _ = tree.query(curve(np.linspace(0, 1, 500)))
    assert off.mean() < 0.6, off.mean()

    sw = _dock(viewer, make_segment_lumen_widget)
    sw.curve.value, sw.image.value = curve_layer, img
    sw()
    _wait_for_layer(qtbot, viewer, "scan centerline lumen", notifications)
    lumen = viewer.layers["scan centerline lumen"]
    assert type(lumen).__name__ == "Labels" and lumen.data.shape == image.shape
    np.testing.assert_allclose(lumen.scale, SCALE)

    tw = _dock(viewer, make_stenosis_widget)
    tw.curve.value, tw.lumen.value = curve_layer, lumen
    report = tw()
    assert report is not None, notifications["error"]
    assert abs(report["d_min"] - 2 * R_STEN) < 0.8, report
    _, i = tree.query(report["point"])
    s_true = np.linspace(0.0, SPAN, 3000)[i] * R_BEND
    assert abs(s_true - S_STEN) < 3.0, (s_true, S_STEN)
    mark = viewer.layers["scan centerline narrowest"]
    np.testing.assert_allclose(mark.data[0], report["point"])
    assert notifications["info"] and "reduction" in notifications["info"][-1]
    assert vi.describe(report).startswith("narrowest at s =")


def test_bad_clicks_notify_and_add_nothing(viewer, scene, notifications):
    image, _, _ = scene
    img = viewer.add_image(image, scale=SCALE, name="scan")
    one = viewer.add_points(_axis([0.2]), name="one click")
    cw = _dock(viewer, make_centerline_between_widget)
    cw.image.value, cw.points.value = img, one
    before = list(viewer.layers)
    assert cw() is None
    assert list(viewer.layers) == before
    assert notifications["error"] and "at least 2" in notifications["error"][-1]
    tw = _dock(viewer, make_stenosis_widget)
    tw.curve.value = None
    assert tw() is None
    assert "curve" in notifications["error"][-1]


def test_the_tools_sit_in_the_vessels_tab(viewer, scene, qtbot):
    image, _, _ = scene
    viewer.add_image(image, scale=SCALE, name="scan")
    _, panel = viewer.window.add_plugin_dock_widget(
        "napari-curved-sections", "Centerline from labels"
    )
    titles = [panel.vessel_tabs.tabText(i) for i in range(panel.vessel_tabs.count())]
    assert titles == ["CPR", "Cross-sections", "Centerline", "Lumen"]
    assert titles[panel.vessel_tabs.currentIndex()] == "Centerline"
    for page in (panel.between, panel.segment, panel.stenosis):
        assert page.call_button.tooltip
    assert panel.between.image.value is viewer.layers["scan"]
