"""The vessel widgets through the npe2 manifest in a shown viewer, and the CPR linked like a
flat view (hover, click, measurement, export). References: the core run independently on
the same arrays, analytic lengths, and the volume's own scale for voxels."""

from types import SimpleNamespace

import numpy as np
import pytest
import test_vessel
import tifffile
from scipy.spatial import cKDTree
from test_vessel import AXIS, SCALE

from napari_curved_sections import MarkerCurve, napari_api
from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin._qt.events import process_events
from napari_curved_sections.plugin._qt.measure_table import MeasureTable
from napari_curved_sections.plugin.cpr_link import cpr_of, cpr_views
from napari_curved_sections.plugin.metadata import role_of
from napari_curved_sections.plugin.state import state_of
from napari_curved_sections.vessel import cross_section, straighten

PLUGIN = "napari-curved-sections"


env = test_vessel.env  # the tube scene's fixture, shared


def _labels_of(combo) -> list[str]:
    return [combo.native.itemText(i) for i in range(combo.native.count())]


def test_cpr_widget_live_angle_hover_click_measure_export(env, notifications, tmp_path):
    v = env.viewer
    _, w = v.window.add_plugin_dock_widget(PLUGIN, "Straightened CPR")
    w.reset_choices()
    # curves are listed with their length
    # (layers without units are in napari's "pixel": the label says px)
    assert _labels_of(w["curve"])[1:] == [f"axis ({env.curve.length:.1f} px)"]
    process_events()  # the form follows the curves from the next event-loop turn
    env.cl.data = AXIS[:3]  # an edit relabels the list
    assert _labels_of(w["curve"])[1:] == [f"axis ({MarkerCurve(AXIS[:3]).length:.1f} px)"]
    env.cl.data = AXIS
    w["curve"].value, w["volume"].value = env.cl, env.vol
    w["width"].value, w["pixel_size"].value = 16.0, 0.5
    w()
    (cpr,) = cpr_views(v)
    ref = straighten(env.curve, env.image, width=16.0, pixel_size=0.5, scale=SCALE)
    np.testing.assert_allclose(cpr.layer.data, ref.data)
    # the rotation slider updates the CPR live
    w["angle"].value = 30.0
    ref = straighten(env.curve, env.image, width=16.0, pixel_size=0.5, scale=SCALE, angle=30)
    np.testing.assert_allclose(cpr.layer.data, ref.data)
    assert cpr.image.angle == 30.0

    # hover: pixel, world (= core to_world), voxel (= world / scale) and value
    r, c = 20, 10
    pos = (ref.s[r], ref.lateral[c])
    world = ref.to_world(r, c)
    cpr._on_flat_move(cpr.canvas.flat_viewer, SimpleNamespace(position=pos))
    status = v.status if isinstance(v.status, str) else str(v.status)
    voxel = world / SCALE
    assert f"[{r}, {c}]" in status
    assert f"world ({world[0]:.2f}, {world[1]:.2f}, {world[2]:.2f})" in status
    assert f"voxel ({voxel[0]:.1f}, {voxel[1]:.1f}, {voxel[2]:.1f})" in status
    assert f"{ref.data[r, c]:.4g}" in status
    # click: a 3D marker there and the slice moves to it
    info = cpr.pick(pos)
    np.testing.assert_allclose(info["world"], world, atol=1e-9)
    marker = next(ly for ly in v.layers if ly.name == "axis CPR pick")
    np.testing.assert_allclose(marker.data[0], world, atol=1e-9)
    assert abs(v.dims.point[0] - world[0]) <= SCALE[0]
    assert cpr.pick((-5.0, 0.0)) is None  # off the band: nothing marked

    # measurement in 3D: across the band a straight segment of length 8 along N_φ; along
    # the centre column the curve's own arc length
    cpr.measure_layer.add([[5.0, -4.0], [5.0, 4.0]], shape_type="line")
    cpr.measure_layer.add([[2.0, 0.0], [12.0, 0.0]], shape_type="line")
    across, along = cpr.measurements
    assert across["on_surface"] == pytest.approx(8.0, rel=1e-9)
    dense = env.curve(np.linspace(0, 1, 20001))
    seg = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
    arc = np.interp(12.0, seg, seg) - np.interp(2.0, seg, seg)
    assert along["on_surface"] == pytest.approx(arc, rel=2e-3)
    cpr.measure_layer.add([[2.0, 0.0], [2.0, 50.0]], shape_type="line")  # leaves the band
    assert len(cpr.measurements) == 2 and notifications["error"]
    table = MeasureTable(v)  # the flat measurement table lists the CPR's rows
    assert [r["on_surface"] for r in table.rows] == [across["on_surface"], along["on_surface"]]

    # export like a flat view: the coordinate map is the core's pixel -> 3D map
    files = napari_api.export_flat(cpr.layer, tmp_path)
    assert cpr_of(cpr.folded_layer) is cpr
    coords = tifffile.imread(files["coords"])
    np.testing.assert_allclose(coords.reshape(ref.coords.shape), ref.coords, atol=1e-4)
    np.testing.assert_allclose(tifffile.imread(files["image"]), ref.data, atol=1e-4)

    # bad input: a width under one pixel is refused, the CPR on screen stays
    before = np.array(cpr.layer.data)
    n_err = len(notifications["error"])
    w["width"].value = 0.2
    assert len(notifications["error"]) == n_err + 1 and "width" in notifications["error"][-1]
    np.testing.assert_array_equal(cpr.layer.data, before)
    assert cpr.width == 16.0
    # a width that folds: a warning and the folded rows in red
    w["width"].value = 60.0
    assert any("fold" in m for m in notifications["warning"])
    assert cpr.image.folded.any()
    np.testing.assert_array_equal(cpr.folded_layer.data > 0, cpr.image.folded)
    # a curve shorter than a pixel: an error, nothing added
    tiny = api.add_marker_curve(v, AXIS[:1] + [[0, 0, 0], [0, 0.1, 0.1]], name="tiny")
    n_flat = len(cpr.canvas.flat_viewer.layers)
    w.reset_choices()
    w["curve"].value = tiny
    w()
    assert "shorter than one pixel" in notifications["error"][-1]
    assert len(cpr.canvas.flat_viewer.layers) == n_flat
    # the selected curve's length goes to the status bar
    v.layers.selection.active = env.cl
    assert f"{env.curve.length:.1f}" in str(v.status)


def test_cross_sections_and_centerline_widgets(env, notifications):
    v = env.viewer
    _, w = v.window.add_plugin_dock_widget(PLUGIN, "Cross-sections")
    w.reset_choices()
    w["curve"].value, w["volume"].value, w["labels"].value = env.cl, env.vol, env.lab
    w["size"].value, w["pixel_size"].value = 14.0, 0.4
    length = env.curve.length
    assert w["position"].max == pytest.approx(length)
    s = round(0.4 * length)
    w["position"].value = s
    n_docks = len(v.window.dock_widgets)
    w["label"].value = 9  # absent from the labels: refused before a panel is docked
    pending = w()
    assert pending.wait() and not pending.ready
    assert "label 9 does not occur" in notifications["error"][-1]
    sections = state_of(v).sections
    assert len(v.window.dock_widgets) == n_docks and not [
        x for x in sections if x.curve_layer is env.cl
    ]
    w["label"].value = 1
    view = w()  # returned at once; docked once the profile and section are computed
    assert view.wait() and view.ready
    (xs,) = [x for x in state_of(v).sections if x.curve_layer is env.cl]
    assert xs is view and xs.s == pytest.approx(s)
    ref = cross_section(env.curve, env.image, s, size=14.0, pixel_size=0.4, scale=SCALE)
    np.testing.assert_allclose(xs.layer.data, ref.data)
    assert xs.lumen_layer is not None and xs.profile is not None
    w["position"].value = 10.0  # the slider moves the live panel (sampled in a worker)
    assert xs.wait() and xs.s == pytest.approx(10.0)
    # s outside [0, length]: a clear error, the section on screen stays
    before = np.array(xs.layer.data)
    w["position"].max = length + 50
    w["position"].value = length + 20
    assert "must lie in [0, curve.length]" in notifications["error"][-1]
    np.testing.assert_array_equal(xs.layer.data, before)
    assert xs.s == pytest.approx(10.0)
    xs.close()

    _, cw = v.window.add_plugin_dock_widget(PLUGIN, "Centerline from labels")
    cw.reset_choices()
    cw["labels"].value = env.lab
    n = len(v.layers)
    cw["label"].value = 7  # absent: the worker's error is one notification
    job = cw()
    assert job.wait() is None and "label 7 does not occur" in job.error
    assert "label 7 does not occur" in notifications["error"][-1] and len(v.layers) == n
    # a skeleton that does not connect the two points
    cut = env.labels.copy()
    cut[:, :, 25:29] = 0
    gap = v.add_labels(cut, scale=SCALE, name="cut labels")
    ends = v.add_points(AXIS[[0, -1]], name="ends")
    cw.reset_choices()
    cw["labels"].value, cw["label"].value, cw["points"].value = gap, 1, ends
    n = len(v.layers)
    cw().wait()
    assert "does not connect start and end" in notifications["error"][-1]
    assert len(v.layers) == n
    # three points: refused
    ends.add(AXIS[1])
    cw()
    assert "place exactly 2" in notifications["error"][-1] and len(v.layers) == n
    # the good case: a new editable marker curve within a voxel and a half of the axis
    ends.data = AXIS[[0, -1]]
    cw["labels"].value = env.lab
    n_err = len(notifications["error"])
    job = cw()  # returns at once; the curve is added when the worker is done
    new = job.wait()
    assert len(notifications["error"]) == n_err
    assert new is next(ly for ly in v.layers if ly.name == "lumen labels centerline")
    assert role_of(new) == "marker_curve"
    pts = MarkerCurve(new.data)(np.linspace(0, 1, 500))
    d, _ = cKDTree(env.curve(np.linspace(0, 1, 5000))).query(pts)
    assert d.max() <= SCALE.max() * 1.5
