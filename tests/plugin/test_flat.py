"""Flat views linked to 3D, in a real (shown, Xvfb) viewer: picking, drag, orientation,
ROI, measurement, bad input. Answers come from the core run independently, or from the
geometry (a ruled surface on a circular arc is a cylinder)."""

import numpy as np
import pytest
from _plugin_refs import coons_sheet

from napari_curved_sections import (
    extract_texture,
    flatten_parallel,
    optimal_plane,
    sample,
)
from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin.metadata import FlatViewMeta

SCALE = (2.0, 1.0, 1.25)
TRANSLATE = (5.0, -3.0, 2.0)
R_CYL = 15.0  # radius of the cylinder (ruled surface on a circular arc)
CYL_AXIS = (20.0, 32.0)  # (y, x) of its axis


def _volume(shape=(30, 40, 48)):
    rng = np.random.default_rng(0)
    z, y, x = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    return (50 * np.sin(z / 5.0) + 2.0 * y + 0.5 * x + rng.normal(0, 5, shape)).astype(np.float32)


@pytest.fixture
def env(make_napari_viewer):
    viewer = make_napari_viewer(show=True)
    vol = viewer.add_image(_volume(), scale=SCALE, translate=TRANSLATE, name="vol")
    yield viewer, vol
    fa.close_flat_views(viewer)


def _cylinder(viewer, vol):
    t = np.deg2rad(np.linspace(-60.0, 60.0, 13))
    pts = np.stack(
        [np.full_like(t, 30.0), CYL_AXIS[0] + R_CYL * np.sin(t), CYL_AXIS[1] + R_CYL * np.cos(t)],
        1,
    )
    curve = api.add_marker_curve(viewer, pts, name="arc")
    return api.add_ruled_surface(viewer, curve, vol, width=20.0, theta=0.0, name="cyl")


def _inner_point(flat, fr=(0.5, 0.5)):
    lo, hi = flat.bounds()
    return lo + np.asarray(fr) * (hi - lo)


def test_pick_is_to_world_and_sample_and_links_both_ways(env):
    viewer, vol = env
    link = coons_sheet(viewer, vol)
    labels = np.zeros(vol.data.shape, np.int32)
    labels[:, :, 20:] = 3
    lab = viewer.add_labels(labels, scale=SCALE, translate=TRANSLATE, name="labs")
    lab.features = {"index": [0, 3], "structure": ["background", "aorta"]}
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")
    r = ctl.result
    img = r.image
    # layers: calibrated, one validated metadata model each, found back from the layer
    assert tuple(ctl.layers["image"].scale) == (img.pixel_size, img.pixel_size)
    for kind, layer in ctl.layers.items():
        meta = FlatViewMeta.from_layer(layer)
        assert meta.kind == kind and meta.surface_layer == "sheet"
        assert fa.flat_view_of(layer) is ctl
    meta = FlatViewMeta.from_layer(ctl.layers["image"])
    assert meta.spec.method == "parallel"
    np.testing.assert_allclose(meta.origin, img.origin)
    rows, cols = np.nonzero(img.mask)
    for k in (0, len(rows) // 3, len(rows) // 2, len(rows) - 1):
        rc = (int(rows[k]), int(cols[k]))
        canvas = ctl.anchor + img.origin + np.asarray(rc) * img.pixel_size
        info = ctl.inspect(canvas)
        assert info["pixel"] == rc
        np.testing.assert_array_equal(info["world"], img.to_world(*rc))
        ref, _ = sample(vol.data, info["world"][None], order=1, scale=SCALE, translate=TRANSLATE)
        assert info["value"] == ref[0]
        assert info["value"] == pytest.approx(img.data[rc], rel=1e-12, abs=1e-9)
        assert info["D"] == r.distortion.per_face[img.face[rc]]
        np.testing.assert_allclose(info["voxel"], (info["world"] - TRANSLATE) / SCALE)
    text = ctl.status_at(canvas)
    assert "labs" in text and "D " in text and "surface mean" in text
    assert any(name in text for name in ("aorta", "background"))
    # click on the flat view: the 3D point is marked and the slice moves there
    info = ctl.pick_flat(canvas)
    step = np.array([rg[2] for rg in viewer.dims.range])[-3:]  # the slider snaps to steps
    assert np.all(np.abs(np.asarray(viewer.dims.point[-3:]) - info["world"]) <= step / 2 + 1e-9)
    np.testing.assert_allclose(viewer.layers["sheet pick"].data[0], info["world"])
    # click on the surface in 3D (a ray onto that point): it is marked on the flat view
    viewer.dims.ndisplay = 3
    direction = np.array([0.0, 1.0, 0.0])
    xy = ctl.pick_ray(info["world"] - 30 * direction, direction)
    np.testing.assert_allclose(xy, ctl.flat_point(canvas), atol=0.05 * img.pixel_size + 0.05)
    np.testing.assert_allclose(ctl.layers["focus"].data[1], xy)  # the pick, after the focus


def test_drag_replay_final_equals_fresh_flatten(env):
    viewer, vol = env
    link = coons_sheet(viewer, vol)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel", pixel_size=0.8)
    frames = []
    ctl.events.rendered.connect(lambda e: frames.append(e.value.preview))
    start = ctl.anchor + ctl.result.flat.focus_xy
    for k in range(1, 7):  # a drag: moves while a worker may still be busy
        assert ctl.drag_to(start + np.array([0.8 * k, 1.2 * k]), preview=True)
    ctl.drag_to(start + np.array([6.0, 8.0]), preview=False)
    assert ctl.wait(60)
    final = ctl.result
    assert not final.preview and frames[-1] is False
    assert len(frames) <= 7  # merged requests: no frame per stale move
    # the new focus is under the cursor
    np.testing.assert_allclose(ctl.anchor + final.flat.focus_xy, start + [6.0, 8.0])
    surf = link.result.surface
    fresh = flatten_parallel(surf, final.spec.focus, normal=optimal_plane(surf))
    ref = extract_texture(
        fresh,
        vol.data,
        pixel_size=0.8,
        scale=SCALE,
        translate=TRANSLATE,
        fill_value=ctl.view.fill_value,
    )
    np.testing.assert_array_equal(final.image.mask, ref.mask)
    np.testing.assert_allclose(final.image.data, ref.data, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ctl.layers["image"].data, ref.data.astype(np.float32))


def test_orientation_ruled_surface_optimal_and_rotated(env):
    viewer, vol = env
    link = _cylinder(viewer, vol)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")
    lam = ctl.result.plane.eigenvalues
    assert lam[0] <= 1e-6 * lam[2]  # a ruled surface: λ_1 = 0 (methods §4.5)
    assert ctl.result.distortion.mean == pytest.approx(1.0, abs=2e-3)
    ctl.set_angle(40.0)  # slider: preview frame now, exact frame when it settles
    assert ctl.wait(60)
    rot = ctl.result
    assert not rot.preview and rot.spec.phi == 40.0
    assert rot.distortion.mean > ctl.result.distortion.mean - 1e-12
    surf = link.result.surface
    fresh = flatten_parallel(
        ctl.view.samples, ctl.view.focus(), normal=optimal_plane(ctl.view.samples), angle=40.0
    )
    np.testing.assert_allclose(rot.flat.xy, fresh.xy, atol=1e-9)
    assert rot.distortion.mean > 1.0 + 1e-3  # off the optimal plane: distortion appears
    assert surf is ctl.view.surface


def test_measure_cylinder_ruled_two_points_and_area(env):
    viewer, vol = env
    link = _cylinder(viewer, vol)
    ctl = fa.flatten_surface(viewer, link.layer, method="ruled")
    flat = ctl.result.flat
    a, b = _inner_point(flat, (0.2, 0.15)), _inner_point(flat, (0.8, 0.85))
    layer = ctl.layers["measure"]
    layer.add_lines(np.array([a, b]))  # "added" event -> measured
    row = ctl.measurements[-1]
    # on-surface (geodesic) distance on the cylinder, from the 3D images of the points
    (pa, pb), _ = flat.to_world(np.array([a, b]))
    ta, tb = (np.arctan2(p[1] - CYL_AXIS[0], p[2] - CYL_AXIS[1]) for p in (pa, pb))
    geodesic = np.hypot(R_CYL * (tb - ta), pb[0] - pa[0])
    assert row["quantity"] == "length"
    assert row["on_surface"] == pytest.approx(geodesic, rel=2e-3)
    assert row["on_surface"] == pytest.approx(row["flat"], rel=1e-9)  # isometric unroll
    # a rectangle: its area on the cylinder is R Δθ Δz
    lo, hi = _inner_point(flat, (0.3, 0.3)), _inner_point(flat, (0.7, 0.7))
    layer.add_rectangles(np.array([lo, hi]))
    row = ctl.measurements[-1]
    corners = np.array([lo, [lo[0], hi[1]], hi, [hi[0], lo[1]]])
    pc, _ = flat.to_world(corners)
    theta = np.arctan2(pc[:, 1] - CYL_AXIS[0], pc[:, 2] - CYL_AXIS[1])
    analytic = R_CYL * np.ptp(theta) * np.ptp(pc[:, 0])
    assert row["quantity"] == "area"
    assert row["on_surface"] == pytest.approx(analytic, rel=3e-3)
    # the table shows the rows and exports them
    from napari_curved_sections.plugin._qt.measure_table import MeasureTable

    table = MeasureTable(viewer)
    assert table.table.rowCount() == 2
    assert table.copy().splitlines()[0].startswith("on_surface,unit")  # 3D value first


def test_radial_circle_radius_is_on_surface_distance(env, tmp_path):
    viewer, vol = env
    link = coons_sheet(viewer, vol)
    ctl = fa.flatten_surface(viewer, link.layer, method="radial", dtheta=2.0)
    flat = ctl.result.flat
    f = np.asarray(flat.focus_xy)
    rad = 6.0
    ctl.layers["measure"].add_ellipses(np.array([f, [rad, rad]]))
    row = ctl.measurements[-1]
    assert row["radius"] == pytest.approx(rad, rel=1e-9)
    # independently: the 3D length of the flat radial segment focus → circle point
    for ang in (0.3, 2.0, 4.0):
        end = f + rad * np.array([np.cos(ang), np.sin(ang)])
        seg = f + np.linspace(0, 1, 2001)[:, None] * (end - f)
        p3, inside = flat.to_world(seg)
        assert inside.all()
        assert np.linalg.norm(np.diff(p3, axis=0), axis=1).sum() == pytest.approx(rad, rel=2e-3)
    from napari_curved_sections.plugin._qt.measure_table import MeasureTable

    table = MeasureTable(viewer)
    path = table.export_csv(tmp_path / "m.csv")
    assert "radius" in open(path).read().splitlines()[0]


def test_roi_reflattens_with_roi_plane_and_reports(env):
    viewer, vol = env
    link = coons_sheet(viewer, vol)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")
    flat = ctl.result.flat
    c = _inner_point(flat, (0.3, 0.35))
    ctl.layers["roi"].add_ellipses(np.array([c, [6.0, 8.0]]))  # "added" -> apply_roi
    assert ctl.wait(60)
    rep = ctl.roi_report
    assert rep is not None and ctl.result.spec.roi is not None
    assert rep["after"]["roi"] <= rep["before"]["roi"] + 1e-9  # ROI mean D falls
    assert rep["after"]["surface"] == pytest.approx(ctl.result.distortion.mean)
    roi_uv = np.asarray(ctl.result.spec.roi)
    ref = optimal_plane(ctl.view.samples, roi=roi_uv)
    np.testing.assert_allclose(ctl.result.plane.eigenvalues, ref.eigenvalues)
    np.testing.assert_allclose(ctl.view.focus(), ref.focus)


def test_bad_input_notifies_and_keeps_everything(env, notifications):
    viewer, vol = env
    link = coons_sheet(viewer, vol)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")
    before = ctl.result
    far = ctl.result.flat.xy.max(axis=0) + 500.0
    roi = ctl.layers["roi"]
    roi.add_ellipses(np.array([far, [5.0, 5.0]]))  # ROI outside the surface
    assert ctl.wait(30)
    assert notifications["error"] and "ROI" in notifications["error"][-1]
    assert ctl.result is before and len(roi.data) == 1
    measure = ctl.layers["measure"]
    c = _inner_point(before.flat)
    measure.add_rectangles(np.array([c, c]))  # zero-area shape
    assert "no area" in notifications["error"][-1] or "encloses" in notifications["error"][-1]
    measure.add_lines(np.array([c, far]))  # leaves the surface
    assert "outside" in notifications["error"][-1] or "leaves" in notifications["error"][-1]
    assert ctl.measurements == [] and len(measure.data) == 0  # unmeasurable: removed
    plain = viewer.add_shapes(np.array([[0, 0], [5, 5]]), shape_type="line", name="plain")
    assert fa.measure_layer(plain) is None
    assert "not a flat-view layer" in notifications["error"][-1]
    with pytest.raises(ValueError, match="not a flat-view layer"):
        fa.measure_layer(plain, notify=False)
    with pytest.raises(ValueError, match="no live surface link"):
        fa.flatten_surface(viewer, vol)
    assert ctl.result is before


def test_flatten_widget(env, notifications):
    viewer, vol = env
    from napari_curved_sections.plugin._qt.flatten_widget import FlattenWidget

    w = FlattenWidget(viewer)
    w.flatten()  # no surface yet
    assert notifications["error"] and "no surface" in notifications["error"][-1]
    link = _cylinder(viewer, vol)
    w.surface.reset_choices()
    w.surface.value = link.layer
    w.method.value = "ruled"
    w.pixel_size.value = 0.5
    ctl = w.flatten()
    assert ctl.wait(60)  # the widget returns at once, the render runs in a worker
    assert ctl.result.spec.method == "ruled" and ctl.result.image.pixel_size == 0.5
    assert "mean 1.0000" in w.report.value
    w.method.value = "parallel"
    ctl = w.flatten()
    assert ctl.wait(60)
    assert "," in w.eigen.value  # three eigenvalues shown
    w.orient.value = "φ-rotated"
    w.phi.value = 25.0
    assert ctl.wait(60)
    assert ctl.result.spec.phi == 25.0 and not ctl.result.preview
