"""A napari Surface layer's mesh as a flattenable surface (methods §10.2), in a shown viewer.

References: the sinusoidal projection's mean distortion (1.2290, as in
tests/flatten/test_mesh.py), the sphere's equation, scipy's trilinear interpolation.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin._qt import sheet_widgets as sw

SCALE = np.array([1.0, 0.5, 0.5])
SHAPE = (48, 96, 96)
CENTRE = np.array([24.0, 24.0, 24.0])  # world
RADIUS = 12.0
POLE = np.array([1.0, 0.0, 0.0])  # world z: the planes' normal (the polar axis)


def _meshes():
    path = Path(__file__).parents[1] / "flatten" / "_meshes.py"
    spec = importlib.util.spec_from_file_location("_flatten_meshes", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _volume():
    z, y, x = np.meshgrid(
        *(np.arange(n) * s for n, s in zip(SHAPE, SCALE, strict=True)), indexing="ij"
    )
    return (np.sin(z / 3.0) + np.cos(y / 4.0) + 0.02 * x).astype(np.float32)


@pytest.fixture
def env(make_napari_viewer):
    viewer = make_napari_viewer(show=True)
    vol = viewer.add_image(_volume(), scale=SCALE, name="tissue", units="µm")
    v, f = _meshes().hemisphere_mesh(40, radius=RADIUS)  # x >= 0 half: the cap faces +x
    cap = viewer.add_surface(((v + CENTRE) / SCALE, f), scale=SCALE, name="cap", units="µm")
    return viewer, vol, cap


def _max_deviation_bound(vertices, faces) -> float:
    """How far inside the sphere a point of these triangles can lie: a chord of length L
    sags L² / (8 R) below the sphere; a triangle's interior, and vertices themselves on
    chords of the source mesh, stay within L² / (2 R) of it (L the longest edge)."""
    e = vertices[faces] - vertices[np.roll(faces, 1, axis=1)]
    longest = float(np.linalg.norm(e, axis=-1).max())
    return longest**2 / (2.0 * RADIUS)


def test_hemisphere_layer_flattens_to_the_sinusoidal_projection(env, notifications):
    viewer, vol, cap = env
    n = len(viewer.layers)
    link = sw.add_surface_from_mesh(viewer, cap, vol)
    layer = link.layer
    assert len(viewer.layers) == n + 1 and type(layer).__name__ == "Surface"
    assert not cap.visible and cap in viewer.layers  # the textured copy lies on it
    assert str(layer.units[0]) in ("µm", "micrometer")
    verts, faces, values = layer.data
    assert len(faces) == len(cap.data[1])
    np.testing.assert_allclose(np.linalg.norm(verts - CENTRE, axis=1), RADIUS, rtol=1e-6)
    ref = ndimage.map_coordinates(vol.data, (verts / SCALE).T, order=1, mode="nearest")
    np.testing.assert_allclose(values, ref, rtol=1e-5, atol=1e-5)
    assert layer.metadata[sw.SHEET_KEY]["kind"] == "mesh"
    assert layer.metadata[sw.SHEET_KEY]["source_layer"] == "cap"

    ctl = fa.flatten_surface(viewer, layer, method="parallel", normal=POLE, pixel_size=0.25)
    r = ctl.result
    # focus: the mesh point nearest the area centroid, the cap's pole on the equator
    # (within an edge, about 0.5: the triangulation is not exactly symmetric)
    np.testing.assert_allclose(r.flat.info["focus_xyz"], CENTRE + [0, 0, RADIUS], atol=0.3)
    assert r.distortion.mean == pytest.approx(1.2290, abs=3e-3)
    assert r.n_flipped == 0
    assert ctl.units == "µm"
    img = r.image
    assert ctl.layers["image"].data.shape == img.shape
    assert np.isfinite(np.asarray(ctl.layers["image"].data, float)).all()

    # flat → 3D: clicked pixels land on the hemisphere, |p - c| = r (within the chords)
    bound = _max_deviation_bound(r.flat.xyz, r.flat.faces)
    rows, cols = np.nonzero(img.mask)
    # the sinusoidal map keeps areas: the flat image covers the hemisphere's 2 π r²
    area = img.mask.sum() * img.pixel_size**2
    assert area == pytest.approx(2 * np.pi * RADIUS**2, rel=0.02)
    picks = []
    for k in (0, len(rows) // 5, len(rows) // 2, (4 * len(rows)) // 5, len(rows) - 1):
        rc = (int(rows[k]), int(cols[k]))
        canvas = ctl.canvas_point(np.asarray(img.origin) + np.asarray(rc) * img.pixel_size)
        info = ctl.pick_flat(canvas)
        assert info is not None and info["pixel"] == rc
        p = info["world"]
        assert RADIUS - bound <= np.linalg.norm(p - CENTRE) <= RADIUS + 1e-9
        assert p[2] >= CENTRE[2] - 1e-9  # on the x >= 0 half
        picks.append((p, canvas))
    np.testing.assert_allclose(viewer.layers[f"{layer.name} pick"].data[0], picks[-1][0])
    # measured on the flat view, in µm: a line along the equator (the section through the
    # focus, laid out by its arc length) is the great-circle arc between its 3D ends
    ab = np.array([[0.0, -0.4 * np.pi * RADIUS], [0.0, 0.35 * np.pi * RADIUS]])
    ab = ab + np.asarray(r.flat.focus_xy)
    ctl.layers["measure"].add_lines(ctl.canvas_point(ab))  # drawn on the canvas
    row = ctl.measurements[-1]
    (pa, pb), inside = r.flat.to_world(ab)
    assert inside.all()
    ua, ub = (pa - CENTRE) / RADIUS, (pb - CENTRE) / RADIUS
    arc = RADIUS * np.arccos(np.clip(ua @ ub / np.linalg.norm(ua) / np.linalg.norm(ub), -1, 1))
    assert row["quantity"] == "length" and row["unit"] == "µm"
    assert row["on_surface"] == pytest.approx(arc, rel=3e-3)
    # 3D → flat: a ray from outside onto the point of a pick lands on that flat point
    viewer.dims.ndisplay = 3
    p, canvas = picks[len(picks) // 2]
    direction = (CENTRE - p) / np.linalg.norm(CENTRE - p)
    xy = ctl.pick_ray(p - 5 * RADIUS * direction, direction)
    assert xy is not None
    np.testing.assert_allclose(xy, ctl.flat_point(canvas), atol=img.pixel_size)


def test_mesh_surface_from_the_widgets_radial_too(env, notifications):
    from napari_curved_sections.plugin._qt.flatten_widget import FlattenWidget

    viewer, vol, cap = env
    w = sw.make_mesh_surface_widget()
    viewer.window.add_dock_widget(w)
    w.layer.value = cap
    w.volume.value = vol
    w()
    assert not notifications["error"], notifications["error"]
    layer = viewer.layers[-1]
    assert layer.name == "cap textured"
    fw = FlattenWidget(viewer)
    viewer.window.add_dock_widget(fw)
    fw.surface.reset_choices()
    fw.surface.value = layer
    fw.method.value = "radial"
    ctl = fw.flatten()
    assert ctl.wait(60)  # the widget returns at once, the render runs in a worker
    assert not notifications["error"], notifications["error"]
    assert ctl.result.spec.method == "radial" and ctl.result.flat.method == "radial"
    assert 1.0 <= ctl.result.distortion.mean < 1.3  # the azimuthal projection's spread
    fw.method.value = "parallel"
    ctl = fw.flatten()
    assert ctl.wait(60)
    assert ctl.result.plane is not None  # the curvedness plane of the mesh
    assert "mean" in fw.report.value
    # a focus drag: drag frames from the Tutte-disk atlas, the exact frame on release
    start = ctl.canvas_point(ctl.result.flat.focus_xy)
    assert ctl.drag_to(start + [1.5, 2.0], preview=True, sync=True)
    assert ctl.result.preview
    assert ctl.drag_to(start + [2.0, 2.5], preview=False, sync=True)
    assert not ctl.result.preview and ctl.result.spec.focus is not None
    moved = ctl.result.flat.info["focus_xyz"]
    assert np.linalg.norm(moved - (CENTRE + [0, 0, RADIUS])) > 1.0
    assert np.linalg.norm(moved - CENTRE) == pytest.approx(RADIUS, abs=0.05)
    # an ROI drawn on it: re-flattened about the ROI (its focus inside it)
    f = np.asarray(ctl.result.flat.focus_xy)
    corners = np.array([f + [-3.0, -3.0], f + [3.0, 3.0]])
    ctl.layers["roi"].add_rectangles(ctl.canvas_point(corners))
    assert ctl.wait(60)
    assert ctl.result.spec.roi is not None and ctl.roi_report is not None
    assert not notifications["error"], notifications["error"]
    assert 0 < ctl.roi_report["after"]["roi"] < 1.5


def _closed_sphere(n=12):
    th, ph = np.meshgrid(np.linspace(0.3, np.pi - 0.3, n), np.linspace(0, 2 * np.pi, n))
    pts = np.stack([np.cos(th), np.sin(th) * np.sin(ph), np.sin(th) * np.cos(ph)], -1)
    from scipy.spatial import ConvexHull

    pts = np.concatenate([pts.reshape(-1, 3), [[1, 0, 0], [-1, 0, 0]]])
    pts = np.unique(np.round(pts, 9), axis=0)
    return RADIUS * pts + CENTRE, ConvexHull(pts).simplices


@pytest.mark.parametrize("case", ["closed", "non-manifold", "no faces", "two pieces"])
def test_bad_meshes_one_notification_nothing_lost(env, notifications, case):
    viewer, vol, cap = env
    v, f = (cap.data[0] * SCALE, cap.data[1])
    if case == "closed":
        v, f = _closed_sphere()
    elif case == "non-manifold":
        e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        edges, counts = np.unique(e, axis=0, return_counts=True)
        a, b = edges[counts == 2][0]  # an interior edge gets a third face
        v = np.concatenate([v, [CENTRE]])
        f = np.concatenate([f, [[a, b, len(v) - 1]]])
    elif case == "no faces":
        f = np.zeros((0, 3), dtype=int)
    else:
        f = np.concatenate([f, f + len(v)])
        v = np.concatenate([v, v + [0, 0, 30.0]])
    bad = viewer.add_surface((v / SCALE, f), scale=SCALE, name="bad", units="µm")
    before = [(ly.name, ly.visible) for ly in viewer.layers]
    w = sw.make_mesh_surface_widget()
    viewer.window.add_dock_widget(w)
    w.layer.value = bad
    w.volume.value = vol
    w()
    assert [(ly.name, ly.visible) for ly in viewer.layers] == before
    assert len(notifications["error"]) == 1
    msg = notifications["error"][0]
    assert "bad" in msg
    expect = {"closed": "closed", "non-manifold": "not manifold", "no faces": "no faces"}
    assert expect.get(case, "pieces") in msg
