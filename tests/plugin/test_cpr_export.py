"""The straightened volume written to OME-Zarr from the Vessels ▸ CPR tab (issue 24), in a
shown viewer: a thread worker with a napari progress bar, errors as notifications. The file
is checked against scipy: its image equals ``map_coordinates`` of the volume at its own
stored voxel positions, and those lie on the curve's frames (the centre voxel of every row
on the curve)."""

import numpy as np
import pytest
import zarr
from _plugin_refs import SCALE, TRANSLATE, make_volume
from scipy import ndimage as ndi

from napari_curved_sections import MarkerCurve
from napari_curved_sections.plugin import vessel
from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin._qt.vessel_widgets import make_straightened_volume_widget

POINTS = np.array([[25.0, 5.0, 12.0], [35.0, 15.0, 30.0], [45.0, 20.0, 45.0]])


@pytest.fixture
def scene(viewer):
    vol = viewer.add_image(make_volume(), scale=SCALE, translate=TRANSLATE, name="vol")
    curve = api.add_marker_curve(viewer, POINTS, name="c")
    return viewer, vol, curve


def _form(viewer, vol, curve, path):
    w = make_straightened_volume_widget()
    viewer.window.add_dock_widget(w)
    w.reset_choices()
    w["curve"].value, w["volume"].value = curve, vol
    w["width"].value, w["depth"].value, w["pixel_size"].value = 8.0, 4.0, 1.0
    w["path"].value = path
    return w


def test_export_writes_the_straightened_volume_in_a_worker(scene, qtbot, tmp_path, notifications):
    viewer, vol, curve = scene
    path = tmp_path / "c.ome.zarr"
    w = _form(viewer, vol, curve, path)
    worker = w()
    assert worker is not None, notifications["error"]
    assert worker.pbar.total >= 1  # napari's progress bar, one step per row block
    with qtbot.waitSignal(worker.finished, timeout=60_000):
        pass
    assert notifications["error"] == []
    assert notifications["info"] and str(path) in notifications["info"][-1]
    root = zarr.open_group(str(path), mode="r")
    image = np.asarray(root["image/0"])
    coords = np.moveaxis(np.asarray(root["coords/0"]), 0, -1)
    h, wd, d = image.shape
    assert (wd, d) == (9, 5)
    # scipy at the file's own voxel positions (world → data: (w - translate) / scale)
    idx = (coords.reshape(-1, 3) - TRANSLATE) / SCALE
    ref = ndi.map_coordinates(vol.data.astype(np.float64), idx.T, order=1, mode="constant")
    inside = np.all((idx >= 0) & (idx <= np.array(vol.data.shape) - 1), axis=1)
    np.testing.assert_allclose(image.reshape(-1)[inside], ref[inside], rtol=1e-5, atol=1e-3)
    # the centre voxel of each row is on the curve: first and last rows at its ends
    centre = coords[:, wd // 2, d // 2]
    np.testing.assert_allclose(centre[[0, -1]], POINTS[[0, -1]], atol=1e-6)
    curve_pts = MarkerCurve(POINTS)(np.linspace(0, 1, 4000))
    gap = np.min(np.linalg.norm(centre[:, None] - curve_pts[None], axis=-1), axis=1)
    assert gap.max() < 0.05
    meta = root.attrs["napari-curved-sections"]
    assert meta["curve_layer"] == "c" and meta["pixel_size"] == pytest.approx(
        MarkerCurve(POINTS).length / (h - 1)
    )


def test_bad_export_input_notifies_and_writes_nothing(scene, tmp_path, notifications):
    viewer, vol, curve = scene
    other = tmp_path / "notes"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    for path, match in (
        (other, "is not an OME-Zarr"),
        (tmp_path / "missing" / "c.ome.zarr", "does not exist"),
    ):
        w = _form(viewer, vol, curve, path)
        assert w() is None
        assert match in notifications["error"][-1]
    assert (other / "keep.txt").read_text() == "mine"
    w = _form(viewer, vol, curve, tmp_path / "c.ome.zarr")
    w["width"].value = 0.1
    w["pixel_size"].value = 5.0
    assert w() is None  # a band under one pixel: refused by the core
    assert "width" in notifications["error"][-1]
    assert not (tmp_path / "c.ome.zarr").exists()


def test_console_export_and_the_form_in_the_cpr_tab(scene, tmp_path):
    viewer, vol, curve = scene
    out = vessel.export_straightened_volume_layer(
        viewer, curve, vol, tmp_path / "a.ome.zarr", width=6.0, depth=2.0, pixel_size=1.0
    )
    assert (out / "zarr.json").is_file()
    _, panel = viewer.window.add_plugin_dock_widget(
        "napari-curved-sections", "Centerline from labels"
    )
    tab = [panel.vessel_tabs.tabText(i) for i in range(panel.vessel_tabs.count())].index("CPR")
    assert panel.cpr_export.native.isAncestorOf(panel.cpr.native) is False
    assert panel.vessel_tabs.widget(tab).isAncestorOf(panel.cpr_export.native)
    assert panel.cpr_export.call_button.tooltip
