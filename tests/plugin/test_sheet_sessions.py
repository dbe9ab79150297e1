"""Sessions of surfaces from labels, images and meshes: saved, reopened, the same pixels."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from napari_curved_sections.io import load_document
from napari_curved_sections.plugin import sheets
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin.persistence import open_session, save_session

SCALE = (2.0, 0.5, 0.5)
SHAPE = (24, 48, 56)


def h(y, x):
    return 20.0 + 4.0 * np.sin(y / 10.0) * np.cos(x / 12.0)


def _data():
    z = np.arange(SHAPE[0])[:, None, None] * SCALE[0]
    y = np.arange(SHAPE[1])[None, :, None] * SCALE[1]
    x = np.arange(SHAPE[2])[None, None, :] * SCALE[2]
    sheet = np.exp(-0.5 * ((z - h(y, x)) / 3.0) ** 2)
    rng = np.random.default_rng(0)
    img = (sheet + 0.05 * rng.normal(size=SHAPE)).astype(np.float32)
    labels = np.where(z >= h(y, x), 2, 0).astype(np.int32)
    return img, labels


def _hemisphere():
    path = Path(__file__).parents[1] / "flatten" / "_meshes.py"
    spec = importlib.util.spec_from_file_location("_flatten_meshes", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    v, f = mod.hemisphere_mesh(24, radius=8.0)
    return v + [24.0, 12.0, 6.0], f  # the cap faces +x, inside the volume


def _pixels(ctl):
    img = ctl.result.image
    return np.asarray(img.data, float).copy(), np.asarray(img.mask).copy()


def _same_pixels(a, b):
    (da, ma), (db, mb) = a, b
    np.testing.assert_array_equal(ma, mb)
    np.testing.assert_array_equal(da, db)


@pytest.fixture
def env(make_napari_viewer):
    viewer = make_napari_viewer(show=True)
    img, labels = _data()
    vol = viewer.add_image(img, scale=SCALE, name="tissue", units="µm")
    lab = viewer.add_labels(labels, scale=SCALE, name="seg", units="µm")
    return viewer, vol, lab


def test_labels_and_image_sheets_reopen_with_the_same_flat_pixels(env, tmp_path):
    viewer, vol, lab = env
    a = sheets.add_surface_from_labels(viewer, lab, 2, vol, side="low", smoothing=3.0)
    ca = fa.flatten_surface(viewer, a.layer, method="parallel", normal=[0, 0, 1], pixel_size=0.5)
    before_a = _pixels(ca)
    b = sheets.add_surface_from_image(viewer, vol, axis=0, method="max")
    cb = fa.flatten_surface(viewer, b.layer, method="radial", dtheta=2.0, pixel_size=0.5)
    before_b = _pixels(cb)
    path = save_session(viewer, tmp_path / "sheets")
    doc = load_document(path)
    by_name = {s.name: s for s in doc.sheets}
    sa, sb = by_name[a.layer.name], by_name[b.layer.name]
    assert (sa.type, sa.source, sa.label, sa.axis, sa.side, sa.smoothing) == (
        "labels",
        "seg",
        2,
        0,
        "low",
        3.0,
    )
    assert (sb.type, sb.source, sb.method, sb.volume) == ("image", "tissue", "max", "tissue")
    assert sa.flatten.method == "parallel" and sb.flatten.method == "radial"
    assert json.loads(Path(path).read_text())["sheets"][0]["volume"] == "tissue"

    names = (a.layer.name, b.layer.name)
    fa.close_flat_views(viewer)
    for n in names:
        viewer.layers.remove(n)
    session = open_session(viewer, path)
    assert session.warnings == []
    assert set(names) <= set(session.surfaces)
    _same_pixels(_pixels(session.flat_views[names[0]]), before_a)
    _same_pixels(_pixels(session.flat_views[names[1]]), before_b)
    assert session.flat_views[names[1]].spec.method == "radial"


def test_mesh_session_reopens_in_a_viewer_without_the_mesh_layer(
    env, tmp_path, make_napari_viewer
):
    viewer, vol, _ = env
    v, f = _hemisphere()
    cap = viewer.add_surface((v / SCALE, f), scale=SCALE, name="cap", units="µm")
    link = sheets.add_surface_from_mesh(viewer, cap, vol)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel", normal=[1, 0, 0])
    before = _pixels(ctl)
    path = save_session(viewer, tmp_path / "mesh.curved.json")
    spec = load_document(path).sheets[0]
    assert spec.type == "mesh" and spec.source == "cap" and len(spec.faces) == len(f)
    # the session's triangles are the mesh's, in world units
    np.testing.assert_allclose(
        np.linalg.norm(np.asarray(spec.vertices) - [24.0, 12.0, 6.0], axis=1), 8.0, rtol=1e-12
    )

    other = make_napari_viewer(show=True)
    img, _ = _data()
    other.add_image(img, scale=SCALE, name="tissue", units="µm")
    session = open_session(other, path)
    assert session.warnings == []
    name = link.layer.name
    again = session.flat_views[name]
    assert not other.layers["cap"].visible  # the session's mesh, kept hidden
    _same_pixels(_pixels(again), before)
    assert again.result.distortion.mean == ctl.result.distortion.mean

    # reopened where the mesh layer is open and unchanged: that layer is used
    fa.close_flat_views(viewer)
    viewer.layers.remove(name)
    session = open_session(viewer, path)
    assert session.warnings == []
    # the mesh layer once, the surface and its flat view's (empty) pick marker
    names = [ly.name for ly in viewer.layers if ly.name.startswith("cap")]
    assert names == ["cap", name, f"{name} pick"]
    _same_pixels(_pixels(session.flat_views[name]), before)


def test_a_sheet_whose_labels_layer_is_gone_is_skipped_with_one_note(env, tmp_path):
    viewer, vol, lab = env
    a = sheets.add_surface_from_labels(viewer, lab, 2, vol)
    path = save_session(viewer, tmp_path / "gone")
    viewer.layers.remove(a.layer)
    viewer.layers.remove(lab)
    n = len(viewer.layers)
    session = open_session(viewer, path)
    assert len(viewer.layers) == n
    assert len(session.warnings) == 1 and "'seg' is not open" in session.warnings[0]
