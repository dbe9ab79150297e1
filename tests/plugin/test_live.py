"""Live links in a real viewer: mouse edits, texture = core sample, transforms, failures."""

import numpy as np
import pytest
from _plugin_refs import SLICE_Z, make_volume
from napari.utils._test_utils import read_only_mouse_event
from napari.utils.interactions import (
    mouse_move_callbacks,
    mouse_press_callbacks,
    mouse_release_callbacks,
)

from napari_curved_sections import MarkerCurve, sample
from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin.curves import world_points


def _texture_matches_core(link, volume_layer):
    """The Surface layer's vertex values are the core ``sample`` at its vertices."""
    layer = link.layer
    vol = volume_layer.data
    expected, _ = sample(
        vol,
        layer.vertices,
        order=link.params["order"],
        scale=volume_layer.scale,
        translate=volume_layer.translate,
        affine=None
        if np.allclose(volume_layer.affine.affine_matrix, np.eye(4))
        else volume_layer.affine.affine_matrix,
        fill_value=volume_layer.contrast_limits[0],
    )
    np.testing.assert_allclose(layer.vertex_values, expected, rtol=1e-6, atol=1e-4)


def _wait(qtbot, link, points_layer):
    def done():
        assert not link.busy
        np.testing.assert_allclose(link.result.inputs.curves[0], world_points(points_layer))

    qtbot.waitUntil(done, timeout=20000)


def _click(layer, position, *, move_to=None):
    """Press (and optionally drag) and release in the 2D view, as napari's canvas does."""
    kw = {"dims_displayed": [1, 2], "view_direction": None}
    mouse_press_callbacks(
        layer, read_only_mouse_event(type="mouse_press", position=position, pos=np.zeros(2), **kw)
    )
    end = position
    if move_to is not None:
        for f in np.linspace(0.25, 1.0, 4):
            end = tuple(np.asarray(position) + f * (np.asarray(move_to) - position))
            ev = read_only_mouse_event(
                type="mouse_move", is_dragging=True, position=end, pos=np.full(2, 50.0), **kw
            )
            mouse_move_callbacks(layer, ev)
    mouse_release_callbacks(
        layer, read_only_mouse_event(type="mouse_release", position=end, pos=np.zeros(2), **kw)
    )


def test_mouse_add_and_drag_update_spline_surface_texture(
    viewer, volume_layer, curve_points, qtbot
):
    curve = api.add_marker_curve(viewer, curve_points, name="c")
    link = api.add_ruled_surface(viewer, curve, volume_layer, width=8.0)
    viewer.dims.ndisplay = 2
    viewer.dims.set_point(0, SLICE_Z)
    mgr = api.curve_manager(viewer)
    spline0 = mgr.display_layer(curve).data[0].copy()
    verts0, values0 = link.layer.vertices.copy(), link.layer.vertex_values.copy()

    # add a point in the slice view (add mode): it goes between points 0 and 1
    curve.mode = "add"
    new = (SLICE_Z, 15.0, 12.0)
    _click(curve, new)
    assert len(curve.data) == 4
    np.testing.assert_allclose(curve.data[1], new)
    _wait(qtbot, link, curve)
    spline1 = mgr.display_layer(curve).data[0]
    expected = MarkerCurve(world_points(curve)).polyline(0.2).points
    np.testing.assert_allclose(spline1, expected)
    assert spline1.shape != spline0.shape or not np.allclose(spline1, spline0)
    assert link.layer.vertices.shape != verts0.shape or not np.allclose(
        link.layer.vertices, verts0
    )
    _texture_matches_core(link, volume_layer)

    # drag the last point in select mode
    curve.mode = "select"
    verts1, values1 = link.layer.vertices.copy(), link.layer.vertex_values.copy()
    start = tuple(curve.data[3])
    target = (SLICE_Z, 33.0, 40.0)
    _click(curve, start, move_to=target)
    np.testing.assert_allclose(curve.data[3], target, atol=1e-6)
    _wait(qtbot, link, curve)
    np.testing.assert_allclose(link.result.surface.curve.points[-1], target)
    assert not np.allclose(link.layer.vertices[-1], verts1[-1])
    assert not np.array_equal(link.layer.vertex_values, values1)
    _texture_matches_core(link, volume_layer)
    # the spline display followed and the metadata snapshot too
    assert np.allclose(mgr.display_layer(curve).data[0][-1], target)
    assert link.layer.metadata["napari_curved_sections"]["control_points"][0][-1] == list(target)
    del values0


@pytest.mark.parametrize("order", [0, 1])
def test_texture_equals_core_sample_with_affine(viewer, curve_points, order):
    affine = np.eye(4)
    affine[:3, :3] = [[1, 0, 0], [0, np.cos(0.3), -np.sin(0.3)], [0, np.sin(0.3), np.cos(0.3)]]
    affine[:3, 3] = [1.0, 4.0, -2.0]
    vol = viewer.add_image(
        make_volume(), scale=(2.0, 1.0, 1.25), translate=(5.0, -3.0, 2.0), affine=affine
    )
    curve = api.add_marker_curve(viewer, curve_points, name="c")
    link = api.add_coons_surface(
        viewer,
        [curve, api.add_marker_curve(viewer, curve_points + [8.0, 2.0, 0.0], name="d")],
        vol,
        order=order,
    )
    assert link.layer.vertices.shape[0] == np.prod(link.result.shape)
    _texture_matches_core(link, vol)
    # the atlas is the per-vertex texture on the (u, v) grid
    np.testing.assert_array_equal(link.result.atlas.ravel(), link.layer.vertex_values)
    # colormap and contrast follow the volume layer
    vol.contrast_limits = (10.0, 60.0)
    vol.colormap = "viridis"
    assert tuple(link.layer.contrast_limits) == (10.0, 60.0)
    assert link.layer.colormap.name == "viridis"


def test_theta_and_stale_results(viewer, volume_layer, curve_points, qtbot):
    curve = api.add_marker_curve(viewer, curve_points, name="c")
    link = api.add_ruled_surface(viewer, curve, volume_layer, width=8.0)
    old = link.result
    for theta in (10.0, 20.0, 30.0, 40.0):  # coalesced: the last one wins
        link.set_params(theta=theta)
    qtbot.waitUntil(lambda: not link.busy, timeout=20000)
    assert link.result.surface.theta == 40.0
    _texture_matches_core(link, volume_layer)
    # an older result arriving late is dropped
    link._apply(old)
    assert link.result.surface.theta == 40.0


def test_live_failure_keeps_the_surface(viewer, volume_layer, curve_points, qtbot, notifications):
    curve = api.add_marker_curve(viewer, curve_points, name="c")
    link = api.add_ruled_surface(viewer, curve, volume_layer, width=8.0)
    verts = link.layer.vertices.copy()
    curve.data = curve.data[:1]  # the user deletes all but one point
    qtbot.waitUntil(lambda: not link.busy, timeout=20000)
    assert any("at least 2" in m for m in notifications["warning"])
    np.testing.assert_array_equal(link.layer.vertices, verts)
    assert link.layer in viewer.layers


def test_shapes_path_becomes_planar_curve_and_crossings(viewer, volume_layer):
    viewer.dims.set_point(0, SLICE_Z)
    shapes = viewer.add_shapes(
        [np.array([[SLICE_Z, 2, 5], [SLICE_Z, 12, 20], [SLICE_Z, 8, 40]])],
        shape_type="path",
        ndim=3,
    )
    curve = api.marker_curve_from_shape(viewer, shapes, name="drawn")
    assert np.allclose(world_points(curve)[:, 0], SLICE_Z)
    link = api.add_ruled_surface(viewer, curve, volume_layer, width=6.0)
    # planar directrix: the ruling is the slice normal at theta = 0
    np.testing.assert_allclose(np.abs(link.result.surface.ruling), [1, 0, 0], atol=1e-9)
    # a curve crossing the current slice is marked there (2D view)
    tilted = api.add_marker_curve(
        viewer, [[SLICE_Z - 6, 10, 10], [SLICE_Z + 6, 12, 30]], name="tilted"
    )
    crossings = api.curve_manager(viewer).crossings
    assert len(crossings.data) == 1
    np.testing.assert_allclose(crossings.data[0], [SLICE_Z, 11, 20])
    viewer.dims.set_point(0, SLICE_Z + 4)
    np.testing.assert_allclose(crossings.data[0][0], viewer.dims.point[0])
    tilted.data = tilted.data[:, ::1] + [0, 0, 2]
    assert crossings.data[0][2] == pytest.approx(20 + 2 + 20 * 4 / 12)


def test_an_edit_and_its_surface_land_in_one_frame(
    viewer, volume_layer, curve_points, qtbot, monkeypatch
):
    """An isolated edit draws its rebuilt surface before returning to the event loop."""
    from napari_curved_sections.plugin import surfaces

    curve = api.add_marker_curve(viewer, curve_points, name="c")
    link = api.add_ruled_surface(viewer, curve, volume_layer, width=8.0)
    qtbot.waitUntil(lambda: not link.busy, timeout=20000)
    qtbot.wait(surfaces.REBUILD_DEBOUNCE_MS + 10)  # past the throttle window
    monkeypatch.setattr(surfaces, "SETTLE_WAIT_MS", 20_000)  # never time out in CI
    data = np.asarray(curve.data).copy()
    data[1, 1] += 3.0
    curve.data = data  # no Qt event is processed before the asserts
    np.testing.assert_allclose(link.result.inputs.curves[0], world_points(curve))
    np.testing.assert_allclose(link.layer.vertices, link.result.vertices)
    _texture_matches_core(link, volume_layer)
    # a second edit inside the throttle window is not waited for: it is drawn later
    monkeypatch.setattr(surfaces, "REBUILD_DEBOUNCE_MS", 2_000)
    before = link.result
    data[1, 1] += 3.0
    curve.data = data
    assert link.result is before
    link.wait()
    np.testing.assert_allclose(link.result.inputs.curves[0], world_points(curve))
    np.testing.assert_allclose(link.layer.vertices, link.result.vertices)
    # a surface whose rebuilds take longer than the wait is never waited for
    monkeypatch.setattr(surfaces, "REBUILD_DEBOUNCE_MS", 0)
    monkeypatch.setattr(surfaces, "SETTLE_WAIT_MS", 1_000)
    link._jobs.last_ms = 5_000.0  # as if the last rebuild had taken 5 s
    before = link.result
    data[1, 1] += 3.0
    curve.data = data
    assert link.result is before
    link.wait()
    assert link.result is not before
