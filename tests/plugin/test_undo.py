"""Undo / redo of curve edits with Ctrl+Z / Ctrl+Shift+Z on the main canvas."""

import numpy as np
from qtpy.QtCore import Qt

from napari_curved_sections.plugin import viewer_api as api


def _keys(viewer, qtbot, shift=False):
    mods = Qt.KeyboardModifier.ControlModifier
    if shift:
        mods |= Qt.KeyboardModifier.ShiftModifier
    canvas = viewer.window._qt_viewer.canvas.native
    canvas.setFocus()
    qtbot.keyClick(canvas, Qt.Key.Key_Z, mods)
    qtbot.wait(20)


def test_ctrl_z_undoes_add_move_delete_and_the_surface_follows(
    viewer, volume_layer, curve_points, qtbot
):
    curve = api.add_marker_curve(viewer, curve_points, name="c")
    link = api.add_ruled_surface(viewer, curve, volume_layer, width=8.0)
    original = np.array(curve.data)
    verts0 = np.array(link.layer.data[0])
    curve.add(curve_points[-1] + [0.0, 4.0, 6.0])  # add
    added = np.array(curve.data)
    moved = added.copy()
    moved[1] += [0.0, 3.0, -2.0]
    curve.data = moved  # move
    curve.selected_data = {0}
    curve.remove_selected()  # delete
    assert len(curve.data) == 3
    _keys(viewer, qtbot)
    np.testing.assert_array_equal(curve.data, moved)
    _keys(viewer, qtbot)
    np.testing.assert_array_equal(curve.data, added)
    _keys(viewer, qtbot)
    np.testing.assert_array_equal(curve.data, original)
    qtbot.waitUntil(lambda: not link.busy, timeout=20000)
    np.testing.assert_allclose(link.layer.data[0], verts0)  # the surface followed back
    _keys(viewer, qtbot, shift=True)
    np.testing.assert_array_equal(curve.data, added)
    qtbot.waitUntil(lambda: not link.busy, timeout=20000)
    assert len(link.layer.data[0]) != len(verts0) or not np.allclose(link.layer.data[0], verts0)
