"""Surfaces from labels and images in a shown viewer (methods §10.1): layers and values."""

import numpy as np
import pytest
from _plugin_refs import threads_of_calls

from napari_curved_sections import sample
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin._qt import sheet_widgets as sw

SCALE = (2.0, 0.5, 0.5)
SHAPE = (24, 48, 56)


def h(y, x):
    return 20.0 + 4.0 * np.sin(y / 10.0) * np.cos(x / 12.0)


@pytest.fixture
def env(make_napari_viewer):
    viewer = make_napari_viewer(show=True)
    z = np.arange(SHAPE[0])[:, None, None] * SCALE[0]
    y = np.arange(SHAPE[1])[None, :, None] * SCALE[1]
    x = np.arange(SHAPE[2])[None, None, :] * SCALE[2]
    sheet = np.exp(-0.5 * ((z - h(y, x)) / 3.0) ** 2)
    rng = np.random.default_rng(0)
    img = (sheet + 0.05 * rng.normal(size=SHAPE)).astype(np.float32)
    vol = viewer.add_image(img, scale=SCALE, name="tissue", units="µm")
    labels = np.where(z >= h(y, x), 2, 0).astype(np.int32)
    labels[:, 20:26, 30:36] = 0  # a hole
    lab = viewer.add_labels(labels, scale=SCALE, name="seg", units="µm")
    lab.features = {"index": [0, 2], "name": ["background", "epithelium"]}
    return viewer, vol, lab


def test_surface_from_labels_is_textured_and_flattens(env):
    viewer, vol, lab = env
    link = sw.add_surface_from_labels(viewer, lab, "epithelium", vol, side="low")
    layer = link.layer
    assert layer in viewer.layers and type(layer).__name__ == "Surface"
    assert layer.units[0] == "µm" or str(layer.units[0]) in ("micrometer", "µm")
    verts, faces, values = layer.data
    # the vertices lie on the sheet (within half a z voxel) and carry the volume's values
    used = np.unique(faces)
    err = (verts[used, 0] - h(verts[used, 1], verts[used, 2])) / SCALE[0]
    assert np.abs(err).max() <= 0.5 + 1e-4  # a clean staircase: at most half a voxel
    ref, _ = sample(vol.data, verts[used], order=1, scale=SCALE)
    np.testing.assert_allclose(values[used], ref, rtol=1e-5, atol=1e-6)
    # no face over the hole
    c = verts[faces].mean(axis=1)
    hole = (c[:, 1] > 21 * SCALE[1]) & (c[:, 1] < 25 * SCALE[1]) & (c[:, 2] > 31 * SCALE[2])
    hole &= c[:, 2] < 35 * SCALE[2]
    assert not hole.any()
    rec = layer.metadata[sw.SHEET_KEY]
    assert rec["kind"] == "labels" and rec["label"] == 2 and rec["source_layer"] == "seg"
    # flattens like any other surface: flat pixels on the sheet, holes masked
    ctl = fa.flatten_surface(viewer, layer, method="parallel", normal=[0, 0, 1], pixel_size=0.5)
    img = ctl.result.image
    assert ctl.layers["image"].data.shape == img.shape
    pts = img.coords[img.mask]
    assert np.abs((pts[:, 0] - h(pts[:, 1], pts[:, 2])) / SCALE[0]).max() <= 0.5 + 1e-4
    assert ctl.result.flat.info["n_hole_faces"] > 0
    # rebuilt from its record (a session)
    again = sw.rebuild_sheet(viewer, layer)
    np.testing.assert_allclose(again.layer.data[0], verts)


def test_the_height_field_is_built_in_a_worker_thread(env, monkeypatch):
    import threading

    from napari_curved_sections import geometry

    viewer, vol, _ = env
    threads = threads_of_calls(monkeypatch, geometry, "height_field_from_image")
    link = sw.add_surface_from_image(viewer, vol, asynchronous=True)
    assert link.wait()
    assert threads and threads[0] is not threading.main_thread()
    ref = sw.add_surface_from_image(viewer, vol)  # the synchronous form: the same surface
    np.testing.assert_array_equal(link.layer.data[0], ref.layer.data[0])
    np.testing.assert_array_equal(link.layer.data[1], ref.layer.data[1])


def test_surface_from_image_and_widgets(env, notifications):
    viewer, vol, lab = env
    w = sw.make_image_surface_widget()
    viewer.window.add_dock_widget(w)
    w.layer.value = vol
    link = w()  # returned at once: built in a worker, the layer added when done
    assert link.busy and link.layer is None
    assert link.wait()
    layer = viewer.layers[-1]
    assert link.layer is layer
    assert layer.name == "tissue sheet"
    verts = layer.data[0]
    assert np.median(np.abs(verts[:, 0] - h(verts[:, 1], verts[:, 2])) / SCALE[0]) < 0.5
    wl = sw.make_labels_surface_widget()
    viewer.window.add_dock_widget(wl)
    wl.layer.value = lab
    wl["label"].reset_choices()
    assert "epithelium" in wl["label"].choices
    wl["label"].value = "epithelium"
    wl.volume.value = vol
    n = len(viewer.layers)
    assert wl().wait()
    assert len(viewer.layers) == n + 1
    # bad input: one error, nothing added
    wl.side.value = sw.Side.high  # labelled to the last z voxel: never entered from there
    failed = wl()
    assert not failed.wait() and "never entered" in failed.error
    assert len(viewer.layers) == n + 1
    assert notifications["error"] and "never entered" in notifications["error"][-1]
