"""Editing a curve from its straightened CPR (issue 24), in a shown viewer.

The curve: five control points equally spaced on a circular arc in an oblique plane, with
the CPR's start normal ``up`` = the plane's normal ``n``. The rotation-minimizing normal of
a planar curve started perpendicular to its plane stays ``n``, and by the mirror symmetry
of the five points the spline's tangent at the middle one is the circle's tangent ``T``;
so the CPR's lateral direction there is ``cos φ n + sin φ (T × n)`` by plain geometry.
"""

import numpy as np
import pytest
from _plugin_refs import SCALE, TRANSLATE, make_volume
from qtpy.QtCore import Qt

from napari_curved_sections import MarkerCurve
from napari_curved_sections.plugin import vessel
from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin.curves import world_points
from napari_curved_sections.vessel import cross_section, straighten

CENTRE = np.array([35.0, 17.0, 32.0])
RADIUS = 12.0
ANGLE = 30.0
NORMAL = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
E1 = np.cross(NORMAL, [0.0, 0.0, 1.0])
E1 /= np.linalg.norm(E1)
E2 = np.cross(NORMAL, E1)
THETA = np.radians(np.linspace(-60.0, 60.0, 5))


def _arc_points():
    return CENTRE + RADIUS * (np.cos(THETA)[:, None] * E1 + np.sin(THETA)[:, None] * E2)


def _lateral_at_middle(angle=ANGLE):
    th = THETA[2]
    t = -np.sin(th) * E1 + np.cos(th) * E2
    a = np.radians(angle)
    return np.cos(a) * NORMAL + np.sin(a) * np.cross(t, NORMAL)


@pytest.fixture
def cpr_env(viewer):
    vol = viewer.add_image(make_volume(), scale=SCALE, translate=TRANSLATE, name="vol")
    curve = api.add_marker_curve(viewer, _arc_points(), name="arc")
    cpr = vessel.add_straightened_cpr(
        viewer, curve, vol, width=5.0, pixel_size=0.5, angle=ANGLE, up=NORMAL
    )
    yield viewer, vol, curve, cpr
    fa.close_flat_views(viewer)


def _differs(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape != b.shape or not np.allclose(a, b)


def _ctrl_z(canvas, qtbot, shift=False):
    mods = Qt.KeyboardModifier.ControlModifier
    if shift:
        mods |= Qt.KeyboardModifier.ShiftModifier
    canvas.setFocus()
    qtbot.keyClick(canvas, Qt.Key.Key_Z, mods)
    qtbot.wait(20)


def test_handles_sit_on_the_control_points_of_the_cpr(cpr_env):
    cpr = cpr_env[-1]
    h = np.asarray(cpr.handles_layer.data)
    assert h.shape == (5, 2)
    np.testing.assert_array_equal(h[:, 1], 0.0)  # the centre column
    # each handle's 3D point (the CPR's flat → world map) is its control point
    world = np.array([cpr.image._locate(p[None])[0] for p in h])
    np.testing.assert_allclose(world, _arc_points(), atol=1e-6)
    assert cpr.handles_layer in cpr.view_layers()
    assert cpr.canvas.flat_viewer.layers.selection.active is cpr.layer


def test_move_control_point_moves_along_the_lateral_direction_and_undo_restores(cpr_env, qtbot):
    viewer, vol, curve, cpr = cpr_env
    xs = vessel.add_cross_sections(viewer, curve, vol, size=10.0, pixel_size=0.5, cpr=cpr)
    xs.set_position(10.0)
    link = api.add_ruled_surface(viewer, curve, vol, width=6.0)
    qtbot.waitUntil(lambda: not link.busy, timeout=20000)
    before_data = np.array(curve.data)
    before_cpr = np.array(cpr.layer.data)
    before_surface = np.array(link.layer.data[0])
    old = _arc_points()

    new = cpr.move_control_point(2, 3.0)

    expected = old[2] + 3.0 * _lateral_at_middle()
    np.testing.assert_allclose(new, expected, atol=1e-9)
    pts = world_points(curve)
    np.testing.assert_allclose(pts[2], expected, atol=1e-9)
    np.testing.assert_array_equal(np.asarray(curve.data)[[0, 1, 3, 4]], before_data[[0, 1, 3, 4]])
    # the CPR follows: it changed and is the core's CPR of the moved curve
    moved = MarkerCurve(pts)
    ref = straighten(moved, vol.data, width=5.0, pixel_size=0.5, angle=ANGLE, up=NORMAL,
                     scale=SCALE, translate=TRANSLATE)  # fmt: skip
    assert _differs(cpr.layer.data, before_cpr)
    np.testing.assert_allclose(cpr.layer.data, ref.data)
    # the handle of the moved point is back on the centre column, at its new arc length
    np.testing.assert_allclose(cpr.image._locate(np.asarray(cpr.handles_layer.data)[2:3])[0],
                               expected, atol=1e-6)  # fmt: skip
    # the cross-section follows (computed in its worker)
    assert xs.wait()
    sec = cross_section(moved, vol.data, 10.0, size=10.0, pixel_size=0.5, scale=SCALE, up=NORMAL,
                        angle=ANGLE, translate=TRANSLATE)  # fmt: skip
    np.testing.assert_allclose(xs.layer.data, sec.data)
    # the surface follows
    qtbot.waitUntil(lambda: not link.busy, timeout=20000)
    assert _differs(link.layer.data[0], before_surface)

    # Ctrl+Z in the CPR's canvas undoes it, exactly
    _ctrl_z(cpr.canvas.qt_viewer.canvas.native, qtbot)
    np.testing.assert_array_equal(curve.data, before_data)
    np.testing.assert_allclose(cpr.layer.data, before_cpr)
    _ctrl_z(cpr.canvas.qt_viewer.canvas.native, qtbot, shift=True)  # and redoes it
    np.testing.assert_allclose(world_points(curve)[2], expected, atol=1e-9)
    qtbot.waitUntil(lambda: not link.busy, timeout=20000)
    xs.close()


def test_dragging_a_handle_sideways_moves_the_point(cpr_env):
    _, _, curve, cpr = cpr_env
    handles = cpr.handles_layer
    start = np.asarray(handles.data)[2].copy()
    handles.selected_data = {2}
    # what napari's select-mode drag does on release: one "changed" data event
    handles._set_drag_start({2}, start)
    handles._move({2}, start + [4.0, -2.5])  # 4 mm along the curve (dropped), 2.5 across
    expected = _arc_points()[2] - 2.5 * _lateral_at_middle()
    np.testing.assert_allclose(world_points(curve)[2], expected, atol=1e-9)
    np.testing.assert_allclose(world_points(curve)[[0, 1, 3, 4]], _arc_points()[[0, 1, 3, 4]])
    assert np.asarray(handles.data)[2, 1] == 0.0  # back on the centre column


def test_bad_moves_are_refused_and_nothing_changes(cpr_env):
    _, _, curve, cpr = cpr_env
    before = np.array(curve.data)
    for index, lateral, match in (
        (5, 1.0, "not a control point"),
        (-6, 1.0, "not a control point"),
        (1.5, 1.0, "must be an int"),
        (True, 1.0, "must be an int"),
        (1, np.nan, "lateral must be finite"),
        (1, "far", "lateral must be a number"),
    ):
        with pytest.raises(ValueError, match=match):
            cpr.move_control_point(index, lateral)
    np.testing.assert_array_equal(curve.data, before)
    # a handle added or deleted in the canvas is put back (they are the curve's points)
    cpr.handles_layer.add([[5.0, 3.0]])
    assert len(cpr.handles_layer.data) == 5
    np.testing.assert_array_equal(curve.data, before)
