"""Sessions (``*.curved.json``) through napari's own File ▸ Save / Open paths, in real
(shown, Xvfb) viewers: curves, live ruled and Coons surfaces and their flat views round-trip
bit-exactly; bad files are one notification and leave the viewer as it was."""

import json
from pathlib import Path

import napari
import numpy as np
import pytest
from _plugin_refs import SCALE, SLICE_Z, TRANSLATE, make_volume

from napari_curved_sections.io import DocumentError, load_document
from napari_curved_sections.plugin import persistence
from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin.curves import world_points

PLUGIN = "napari-curved-sections"
# a plain Points layer with its own transform, adopted as a Coons curve: data -> world
CURVE_SCALE = (1.0, 2.0, 0.5)
CURVE_TRANSLATE = (1.5, -2.0, 4.0)


def _bits(a):
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64)).view(np.uint64)


@pytest.fixture
def make_viewer(make_napari_viewer):
    made = []

    def make(volume=True, name="vol"):
        viewer = make_napari_viewer(show=True)
        made.append(viewer)
        if volume:
            viewer.add_image(make_volume(), scale=SCALE, translate=TRANSLATE, name=name)
        return viewer

    yield make
    for viewer in made:
        fa.close_flat_views(viewer)


def _build_session(viewer):
    """A ruled surface (with a double-clicked point) + a Coons surface, each flattened."""
    vol = viewer.layers["vol"]
    arc = np.array(
        [[SLICE_Z, 5.0, 6.0], [SLICE_Z, 20.0, 25.0], [SLICE_Z, 20.0, 25.0], [SLICE_Z, 28.0, 45.0]]
    )
    directrix = api.add_marker_curve(viewer, arc, name="arc", color="#ff8000")
    ruled = api.add_ruled_surface(
        viewer, directrix, vol, width=17.5, theta=33.0, resolution=0.75, order=0, name="cpr"
    )
    rims = []
    for i, z in enumerate((15.0, 27.0, 39.0)):
        x = np.linspace(10.0, 50.0, 6)
        pts = np.stack([np.full_like(x, z), 15.0 + 5.0 * np.sin(x / 8.0 + i), x], 1)
        if i == 1:  # a plain Points layer with its own transform, adopted as a curve
            data = (pts - CURVE_TRANSLATE) / CURVE_SCALE
            rims.append(
                viewer.add_points(data, name="rim1", scale=CURVE_SCALE, translate=CURVE_TRANSLATE)
            )
        else:
            rims.append(api.add_marker_curve(viewer, pts, name=f"rim{i}", color="cyan"))
    coons = api.add_coons_surface(viewer, rims, vol, resolution=1.25, name="sheet")
    flat_coons = fa.flatten_surface(
        viewer, coons.layer, method="parallel", focus=(0.4, 1.1), phi=20.0, pixel_size=1.5
    )
    flat_ruled = fa.flatten_surface(viewer, ruled.layer, method="ruled", pixel_size=1.25)
    return {"arc": directrix, "rims": rims, "cpr": ruled, "sheet": coons}, {
        "sheet": flat_coons,
        "cpr": flat_ruled,
    }


def test_save_open_round_trip_is_bit_exact(make_viewer, notifications, tmp_path):
    v1 = make_viewer()
    built, flats = _build_session(v1)
    path = str(tmp_path / "session.curved.json")
    v1.layers.select_all()  # volume, curve displays and crossings are ignored
    assert v1.layers.save(path, selected=True, plugin=PLUGIN) == [path]

    doc = load_document(path)
    assert doc.volume == "vol"
    assert [c.name for c in doc.curves] == ["arc", "rim0", "rim1", "rim2"]
    # world coordinates: the transformed layer's data mapped independently (numpy)
    rim1 = np.asarray(built["rims"][1].data) * CURVE_SCALE + CURVE_TRANSLATE
    np.testing.assert_allclose(doc.curve("rim1").points, rim1, rtol=0, atol=1e-12)
    for c in doc.curves:  # bit-exact with what the live surfaces were built from
        layer = built["arc"] if c.name == "arc" else v1.layers[c.name]
        expected = world_points(layer)
        if c.name == "arc":
            expected = np.delete(expected, 2, axis=0)  # the double click, merged
        assert _bits(c.points).tolist() == _bits(expected).tolist()
    assert doc.curve("arc").color == "#ff8000"
    cpr, sheet = doc.surface("cpr"), doc.surface("sheet")
    assert (cpr.type, cpr.curves, cpr.width, cpr.theta, cpr.resolution, cpr.order) == (
        "ruled",
        ["arc"],
        17.5,
        33.0,
        0.75,
        0,
    )
    assert (sheet.type, sheet.curves, sheet.resolution, sheet.order) == (
        "coons",
        ["rim0", "rim1", "rim2"],
        1.25,
        1,
    )
    assert (cpr.flatten.method, cpr.flatten.pixel_size, cpr.flatten.focus) == ("ruled", 1.25, None)
    f = sheet.flatten
    assert (f.method, f.focus, f.phi, f.pixel_size, f.order, f.slab) == (
        "parallel",
        [0.4, 1.1],
        20.0,
        1.5,
        1,
        "mean",
    )

    v2 = make_viewer()
    assert v2.open(path, plugin=PLUGIN) == []  # the reader added the layers itself
    assert notifications["error"] == []
    assert [ly.name for ly in api.marker_curve_layers(v2)] == ["arc", "rim0", "rim1", "rim2"]
    for c in doc.curves:
        assert _bits(world_points(v2.layers[c.name])).tolist() == _bits(c.points).tolist()
    for name in ("cpr", "sheet"):
        old, new = built[name], api.get_link(v2.layers[name])
        assert new.volume_layer is v2.layers["vol"]
        assert new.params == old.params
        np.testing.assert_array_equal(new.result.vertices, old.result.vertices)
        np.testing.assert_array_equal(new.result.faces, old.result.faces)
        np.testing.assert_array_equal(new.result.values, old.result.values)
    new_flats = {ctl.surface_layer.name: ctl for ctl in fa.flat_views(v2)}
    assert set(new_flats) == {"cpr", "sheet"}
    for name, old in flats.items():
        new = new_flats[name]
        assert new.spec == old.spec
        assert new.view.focus() == old.view.focus()
        np.testing.assert_array_equal(new.result.image.data, old.result.image.data)
        np.testing.assert_array_equal(new.result.image.origin, old.result.image.origin)

    # and back: the second save is the same document, byte for byte
    again = str(tmp_path / "again.curved.json")
    assert persistence.save_session(v2, again) == again
    assert Path(again).read_text() == Path(path).read_text()
    # the same session, given a region of interest and a radial view with a vector
    # reference (built once: most of this test's time)
    _roi_and_reference_vector_round_trip(v1, built, flats, make_viewer, notifications, tmp_path)


HOSTILE = {
    "not json": b'{"format": ',
    "binary": b"\x00\xff\xfe" * 10,
    "wrong version": {"format": "napari-curved-sections", "version": 99},
    "nan": b'{"format": "napari-curved-sections", "version": 1, "curves": '
    b'[{"name": "c", "points": [[NaN, 0, 0], [1, 1, 1]]}]}',
    "negative width": {
        "format": "napari-curved-sections",
        "version": 1,
        "curves": [{"name": "c", "points": [[0, 0, 0], [0, 0, 9.0]]}],
        "surfaces": [{"name": "s", "type": "ruled", "curves": ["c"], "width": -4.0}],
    },
    "unknown curve": {
        "format": "napari-curved-sections",
        "version": 1,
        "surfaces": [{"name": "s", "type": "coons", "curves": ["a", "b"]}],
    },
    "code": {"format": "napari-curved-sections", "version": 1, "__reduce__": "os.system"},
    "deep": b"[" * 5000 + b"]" * 5000,
}
FIELD = {
    "wrong version": "version",
    "nan": "NaN",
    "negative width": "surfaces[0].width",
    "unknown curve": "surfaces[0].curves[0]",
    "code": "__reduce__",
}


def test_bad_files_are_one_notification_and_change_nothing(make_viewer, notifications, tmp_path):
    viewer = make_viewer()
    api.add_marker_curve(viewer, [[10.0, 1.0, 2.0], [10.0, 8.0, 9.0]], name="mine")
    before = [(ly.name, type(ly).__name__) for ly in viewer.layers]
    for case, content in HOSTILE.items():
        notifications["error"].clear()
        path = tmp_path / f"{case.replace(' ', '_')}.curved.json"
        path.write_bytes(content if isinstance(content, bytes) else json.dumps(content).encode())
        assert viewer.open(str(path), plugin=PLUGIN) == [], case
        assert [(ly.name, type(ly).__name__) for ly in viewer.layers] == before, case
        assert len(notifications["error"]) == 1, (case, notifications)
        assert path.name in notifications["error"][0], case
        assert FIELD.get(case, "") in notifications["error"][0], (case, notifications["error"][0])
        with pytest.raises(DocumentError):
            persistence.open_session(viewer, path)
    assert [(ly.name, type(ly).__name__) for ly in viewer.layers] == before

    # valid fields whose surface cannot be built: rejected before any layer is added
    degenerate = {
        "format": "napari-curved-sections",
        "version": 1,
        "curves": [
            {"name": "a", "points": [[10, 0, 0], [10, 0, 10.0]]},
            {"name": "b", "points": [[10, 0, 10.0], [10, 0, 0]]},  # the same ends as "a"
        ],
        "surfaces": [{"name": "s", "type": "coons", "curves": ["a", "b"]}],
    }
    path = tmp_path / "degenerate.curved.json"
    path.write_text(json.dumps(degenerate))
    notifications["error"].clear()
    assert viewer.open(str(path), plugin=PLUGIN) == []
    assert [(ly.name, type(ly).__name__) for ly in viewer.layers] == before
    assert len(notifications["error"]) == 1 and "surfaces[0]" in notifications["error"][0], (
        notifications
    )

    # a selection with nothing to save: one error, no file
    notifications["error"].clear()
    viewer.layers.selection = {viewer.layers["vol"]}
    out = tmp_path / "x.curved.json"
    with pytest.warns(UserWarning, match="did not return any written paths"):
        assert viewer.layers.save(str(out), selected=True, plugin=PLUGIN) == []
    assert not out.exists()
    assert len(notifications["error"]) == 1 and "nothing to save" in notifications["error"][0], (
        notifications
    )


def test_no_volume_adds_curves_and_warns(make_viewer, notifications, tmp_path):
    doc = {
        "format": "napari-curved-sections",
        "version": 1,
        "volume": "vol",
        "curves": [
            {
                "name": "c",
                "points": [[SLICE_Z, 5.0, 6.0], [SLICE_Z, 20.0, 25.1], [SLICE_Z, 28, 45]],
            }
        ],
        "surfaces": [
            {"name": "s", "type": "ruled", "curves": ["c"], "width": 9.5, "theta": 12.0},
        ],
    }
    path = tmp_path / "s.curved.json"
    path.write_text(json.dumps(doc))
    viewer = make_viewer(volume=False)
    session = persistence.open_session(viewer, path)
    assert list(session.curves) == ["c"] and session.surfaces == {}
    assert [ly.name for ly in api.marker_curve_layers(viewer)] == ["c"]
    assert any("need a 3D image layer" in w for w in notifications["warning"]), notifications
    # with a volume of another name: the first image layer is used, and the user told
    viewer.add_image(make_volume(), scale=SCALE, translate=TRANSLATE, name="other")
    session = persistence.open_session(viewer, path)
    assert session.curves["c"].name == "c [1]"  # napari made the name unique
    link = session.surfaces["s"]
    assert link.volume_layer is viewer.layers["other"]
    assert (link.params["width"], link.params["theta"], link.params["resolution"]) == (
        9.5,
        12.0,
        1.0,
    )
    assert any("'vol' of the session is not open" in w for w in notifications["warning"]), (
        notifications
    )
    meta = link.metadata()
    assert _bits(meta.control_points[0]).tolist() == _bits(doc["curves"][0]["points"]).tolist()
    # the console save appends the suffix; a curve layer renamed after the build is saved
    # under its new name (the live link knows it; the surface metadata is a snapshot)
    session.curves["c"].name = "renamed"
    again = persistence.save_session(viewer, tmp_path / "again")
    assert again.endswith(".curved.json")
    saved = load_document(again)
    assert [c.name for c in saved.curves] == ["c", "renamed"]
    assert saved.surface("s").curves == ["renamed"] and saved.volume == "other"
    assert saved.curve("renamed").points == doc["curves"][0]["points"]


def test_get_reader_claims_only_session_files(tmp_path):
    (tmp_path / "dir.curved.json").mkdir()
    assert persistence.get_reader(str(tmp_path / "a.curved.json")) is persistence.read_curved_json
    assert persistence.get_reader([str(tmp_path / "A.CURVED.JSON")]) is not None
    assert persistence.get_reader(str(tmp_path / "a.json")) is None
    assert persistence.get_reader(str(tmp_path / "dir.curved.json")) is None
    assert persistence.get_reader(["a.curved.json", "b.curved.json"]) is None
    assert persistence.get_reader(42) is None


def test_manifest_contributions():
    from npe2 import PluginManager, PluginManifest

    pm = PluginManager.instance()
    readers = [r for r in pm.iter_compatible_readers(["x.curved.json"])]
    assert any(r.command == f"{PLUGIN}.get_reader" for r in readers)
    writer, _ = pm.get_writer("x.curved.json", ["points", "surface", "shapes", "image"])
    assert writer is not None and writer.command == f"{PLUGIN}.write_session"
    # what `npe2 validate --imports napari-curved-sections` checks, in process
    manifest = PluginManifest.from_distribution(PLUGIN)
    manifest.validate_imports()


def test_without_a_viewer_the_reader_returns_the_curves(monkeypatch, notifications, tmp_path):
    import napari

    from napari_curved_sections.io import document_for_phantom, save_document

    path = tmp_path / "phantom.curved.json"
    save_document(document_for_phantom(), path)
    monkeypatch.setattr(napari, "current_viewer", lambda: None)
    out = persistence.read_curved_json([str(path)])
    doc = load_document(path)
    assert [meta["name"] for _, meta, _ in out] == [c.name for c in doc.curves]
    assert all(kind == "points" for _, _, kind in out)
    assert _bits(out[0][0]).tolist() == _bits(doc.curves[0].points).tolist()
    assert out[0][1]["metadata"]["napari_curved_sections"]["role"] == "marker_curve"
    assert len(notifications["warning"]) == 1 and "only the curves" in notifications["warning"][0]


def _roi_and_reference_vector_round_trip(v1, built, flats, make_viewer, notifications, tmp_path):
    """Every FlattenSpec field of every flat view survives save → open, ROI and a vector
    radial reference included, and the reopened views have the same distortion."""
    sheet = flats["sheet"]
    roi = [[0.2, 0.5], [0.7, 0.5], [0.7, 1.5], [0.2, 1.5]]
    sheet.render_now(False, roi=roi)
    radial = fa.flatten_surface(
        v1, built["cpr"].layer, method="radial", reference=[1.0, 0.0, 0.0], dtheta=2.0
    )
    assert radial.spec.reference == [1.0, 0.0, 0.0] and sheet.spec.roi == roi
    path = str(tmp_path / "s.curved.json")
    v1.layers.select_all()
    # the reopened viewer, with namesake surfaces and flat views, is napari's current one
    # now: the writer (given layer tuples only) must still save v1's views
    assert napari.current_viewer() is not v1
    assert v1.layers.save(path, selected=True, plugin=PLUGIN) == [path]
    doc = load_document(path)
    assert doc.surface("sheet").flatten == sheet.spec
    assert doc.surface("cpr").flatten == radial.spec

    v2 = make_viewer()
    assert v2.open(path, plugin=PLUGIN) == []
    assert notifications["error"] == []
    reopened = {ctl.surface_layer.name: ctl for ctl in fa.flat_views(v2)}
    for name, old in (("sheet", sheet), ("cpr", radial)):
        new = reopened[name]
        assert new.spec == old.spec
        assert new.result.distortion.mean == old.result.distortion.mean
        assert new.result.distortion.max == old.result.distortion.max


# ---- several volumes, CPRs, sections, channels, display (schema version 2) -----------------
def _two_volume_viewer(make_viewer):
    viewer = make_viewer(volume=False)
    a = viewer.add_image(make_volume(seed=0), scale=SCALE, translate=TRANSLATE, name="A")
    b = viewer.add_image(300.0 - 2 * make_volume(seed=1), scale=SCALE, translate=TRANSLATE,
                         name="B")  # fmt: skip
    return viewer, a, b


def _rims(viewer, tag, z0):
    out = []
    for i, z in enumerate((z0, z0 + 10.0, z0 + 20.0)):
        x = np.linspace(10.0, 50.0, 6)
        pts = np.stack([np.full_like(x, z), 15.0 + 5.0 * np.sin(x / 8.0 + i), x], 1)
        out.append(api.add_marker_curve(viewer, pts, name=f"{tag}{i}"))
    return out


def test_a_surface_on_each_of_two_volumes_reopens_on_its_own(make_viewer, notifications, tmp_path):
    """Issue 22: a Coons surface on volume A and one on volume B, saved and reopened, showed
    both on A (the second flat view's pixels were A's)."""
    v1, a, b = _two_volume_viewer(make_viewer)
    on_a = api.add_coons_surface(v1, _rims(v1, "a", 15.0), a, name="sheet A")
    on_b = api.add_coons_surface(v1, _rims(v1, "b", 20.0), b, name="sheet B")
    flats = {
        "sheet A": fa.flatten_surface(v1, on_a.layer, method="parallel", pixel_size=1.0),
        "sheet B": fa.flatten_surface(v1, on_b.layer, method="parallel", pixel_size=1.0),
    }
    before = {k: np.array(c.result.image.data) for k, c in flats.items()}
    assert not np.allclose(before["sheet B"].mean(), before["sheet A"].mean(), rtol=0.2)
    path = persistence.save_session(v1, tmp_path / "two")
    doc = load_document(path)
    assert doc.version == 2 and [v.name for v in doc.volumes] == ["A", "B"]
    assert [s.volume for s in doc.surfaces] == ["A", "B"]

    v2, a2, b2 = _two_volume_viewer(make_viewer)
    session = persistence.open_session(v2, path)
    assert session.surfaces["sheet A"].volume_layer is a2
    assert session.surfaces["sheet B"].volume_layer is b2
    assert session.volumes == {"A": a2, "B": b2}
    for name, old in before.items():
        new = session.flat_views[name].result.image.data
        np.testing.assert_array_equal(new, old)  # pixels equal, each on its own volume
    # the same session where only A is open: one warning for B, A's surface is made
    _reopening_warns_per_missing_volume(path, make_viewer, notifications)


def test_cpr_sections_channels_and_display_come_back_identical(make_viewer, tmp_path):
    from napari_curved_sections.plugin import vessel

    v1, a, b = _two_volume_viewer(make_viewer)
    sheet = api.add_coons_surface(v1, _rims(v1, "r", 15.0), a, name="sheet")
    ctl = fa.flatten_surface(v1, sheet.layer, method="parallel", pixel_size=1.0, channels=[b])
    ctl.set_display(rotate=270, flip=True)
    axis = np.array([[20.0, 10.0, 12.0], [24.0, 20.0, 30.0], [30.0, 22.0, 44.0]])
    centre = api.add_marker_curve(v1, axis, name="centre")
    cpr = vessel.add_straightened_cpr(v1, centre, b, width=12.0, pixel_size=0.75, angle=30.0,
                                      thickness=2.0, slab="max")  # fmt: skip
    xs = vessel.add_cross_sections(v1, centre, a, size=10.0, pixel_size=0.5, cpr=cpr)
    xs.set_position(7.25)
    saved = {
        "flat": np.array(ctl.result.image.data),
        "channel": np.array(ctl.layers["channel 1"].data),
        "cpr": np.array(cpr.layer.data),
        "section": np.array(xs.layer.data),
    }
    path = persistence.save_session(v1, tmp_path / "views")
    doc = load_document(path)
    (c,) = doc.cprs
    assert (c.curve, c.volume, c.width, c.pixel_size, c.angle, c.thickness, c.slab) == (
        "centre", "B", 12.0, 0.75, 30.0, 2.0, "max"
    )  # fmt: skip
    (s,) = doc.sections
    assert (s.curve, s.volume, s.s, s.size, s.pixel_size, s.cpr) == (
        "centre", "A", 7.25, 10.0, 0.5, 0
    )  # fmt: skip
    surf = doc.surface("sheet")
    assert surf.channels == ["B"] and (surf.display.rotate, surf.display.flip) == (270, True)

    v2, a2, b2 = _two_volume_viewer(make_viewer)
    session = persistence.open_session(v2, path)
    assert session.warnings == []
    new = session.flat_views["sheet"]
    assert new.channel_layers == [b2] and new.display == {"rotate": 270, "flip": True}
    np.testing.assert_array_equal(new.result.image.data, saved["flat"])
    np.testing.assert_array_equal(new.layers["channel 1"].data, saved["channel"])
    (cpr2,) = session.cprs
    assert cpr2.volume_layer is b2
    np.testing.assert_array_equal(cpr2.layer.data, saved["cpr"])
    (xs2,) = session.sections
    assert xs2.s == 7.25 and xs2.cpr is cpr2 and xs2.volume_layer is a2
    np.testing.assert_array_equal(xs2.layer.data, saved["section"])
    # and the second save is the same document
    again = persistence.save_session(v2, tmp_path / "again")
    assert Path(again).read_text() == Path(path).read_text()
    xs2.close()
    xs.close()


def _reopening_warns_per_missing_volume(path, make_viewer, notifications):
    v2 = make_viewer(volume=False)
    a2 = v2.add_image(make_volume(seed=0), scale=SCALE, translate=TRANSLATE, name="A")
    session = persistence.open_session(v2, path)  # B is not open, and was never a file
    assert session.surfaces["sheet A"].volume_layer is a2
    assert "sheet B" not in session.surfaces and "sheet B" not in v2.layers
    (message,) = [w for w in session.warnings if "'B'" in w]
    assert "surface 'sheet B' not made" in message
    assert any("'B'" in w for w in notifications["warning"])


def test_a_version_1_session_still_opens(make_viewer, tmp_path):
    doc = {
        "format": "napari-curved-sections",
        "version": 1,
        "units": "mm",
        "volume": "vol",
        "curves": [
            {"name": "c", "points": [[31.0, 5.0, 6.0], [31.0, 20.0, 25.0], [31.0, 28.0, 45.0]]}
        ],
        "surfaces": [{"name": "s", "type": "ruled", "curves": ["c"], "width": 9.5}],
    }
    path = tmp_path / "old.curved.json"
    path.write_text(json.dumps(doc))
    viewer = make_viewer()
    session = persistence.open_session(viewer, path)
    assert session.surfaces["s"].volume_layer is viewer.layers["vol"]
    migrated = load_document(path)
    assert migrated.version == 2 and migrated.surface("s").volume == "vol"


def test_a_staged_reopen_adds_unused_curves_over_later_event_loop_turns(make_viewer, tmp_path):
    v1 = make_viewer()
    pts = [np.array([[SLICE_Z, 5.0, 5.0 + 10 * k], [SLICE_Z, 25.0, 8.0 + 10 * k]])
           for k in range(3)]  # fmt: skip
    for k, p in enumerate(pts):
        api.add_marker_curve(v1, p, name=f"c{k}")
    api.add_ruled_surface(v1, "c1", "vol", width=10.0, name="s")
    path = persistence.save_session(v1, tmp_path / "staged")
    v2 = make_viewer()
    session = persistence.add_document(v2, load_document(path), document_path=path, staged=True)
    # the curve the surface needs is in at once; the others follow, in document order
    assert list(session.curves) == ["c1"] and not session.done
    assert persistence.reopening(v2)
    assert session.wait() and persistence.wait_for_reopen(v2)
    assert [ly.name for ly in api.marker_curve_layers(v2)] == ["c0", "c1", "c2"]
    for k, p in enumerate(pts):
        np.testing.assert_array_equal(world_points(session.curves[f"c{k}"]), p)


def test_a_sample_session_reopens_the_sample_volume_without_its_curves(make_viewer, tmp_path):
    # the session brings its own curves: reopening its sample volume adds the image and
    # labels only, never a second copy of each curve
    v1 = make_viewer(volume=False)
    v1.open_sample(PLUGIN, "phantom_small")
    from napari_curved_sections.plugin.samples import wait_for_sample

    wait_for_sample(v1)  # the curves come one per event-loop turn
    curve = v1.layers["aorta curve"]
    api.add_ruled_surface(v1, curve, "phantom CT", width=20.0, resolution=2.0, name="cpr")
    path = persistence.save_session(v1, tmp_path / "s")
    v2 = make_viewer(volume=False)
    assert v2.open(path, plugin=PLUGIN) == []
    # File ▸ Open: the curves nothing uses come after the rest, one per event-loop turn
    assert persistence.wait_for_reopen(v2) and not persistence.reopening(v2)
    order = [ly.name for ly in api.marker_curve_layers(v1)]
    assert [ly.name for ly in api.marker_curve_layers(v2)] == order  # the document's order
    for name in order:
        np.testing.assert_array_equal(world_points(v2.layers[name]), world_points(v1.layers[name]))
    names = [ly.name for ly in v2.layers]
    assert not [n for n in names if "[" in n]  # no "aorta curve [1]" and the like
    assert names.count("aorta curve") == 1 and "phantom labels" in names
    kinds = {type(ly).__name__ for ly in v2.layers if ly.name.startswith("phantom")}
    assert kinds == {"Image", "Labels"}
    ct = v2.layers["phantom CT"]
    np.testing.assert_array_equal(ct.scale, v1.layers["phantom CT"].scale)
    assert api.get_link(v2.layers["cpr"]).volume_layer is ct
    # saved again, the session still records the sample as its volume
    doc = load_document(persistence.save_session(v2, tmp_path / "again"))
    assert doc.volume_entry("phantom CT").recorded.source == "sample:phantom_small"
