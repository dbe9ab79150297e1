"""The flat view's display orientation (``set_display``): the canvas turns, flat coordinates,
picks, measurements and exports do not. The displayed pixel under a canvas position is read
from napari's own layer transform (``world_to_data``), the turn written out by hand."""

import json

import numpy as np
import pytest
import tifffile
from _plugin_refs import SCALE, TRANSLATE, coons_sheet, make_volume

from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin._util import text_overlay

# the screen turns by hand, on canvas (row, col) = (down, right): counter-clockwise
TURNS = {
    (0, False): lambda r, c: (r, c),
    (90, False): lambda r, c: (-c, r),
    (180, False): lambda r, c: (-r, -c),
    (270, False): lambda r, c: (c, -r),
    (90, True): lambda r, c: (-c, -r),
    (0, True): lambda r, c: (r, -c),
}
OPPOSITE = {"S": "I", "I": "S", "A": "P", "P": "A", "R": "L", "L": "R"}


@pytest.fixture
def sheet(make_napari_viewer):
    viewer = make_napari_viewer(show=True)
    vol = viewer.add_image(make_volume(), scale=SCALE, translate=TRANSLATE, name="vol")
    link = coons_sheet(viewer, vol)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel", pixel_size=1.0)
    yield viewer, ctl
    fa.close_flat_views(viewer)


def _flat_points(ctl):
    """A few flat points well inside the image (pixel centres)."""
    img = ctl.result.image
    rows, cols = np.nonzero(img.mask)
    pick = np.linspace(0, len(rows) - 1, 7).astype(int)[1:-1]
    return np.asarray(img.origin) + np.stack([rows[pick], cols[pick]], 1) * img.pixel_size


def test_a_pick_on_a_displayed_pixel_is_the_same_3d_point(sheet):
    viewer, ctl = sheet
    flats = _flat_points(ctl)
    before = [ctl.inspect(ctl.anchor + p) for p in flats]
    # every turn, one after the other on the same view, as a user turns it
    for rotate, flip in TURNS:
        _check_pick_after_turn(viewer, ctl, flats, before, rotate, flip)


def _check_pick_after_turn(viewer, ctl, flats, before, rotate, flip):
    assert ctl.set_display(rotate=rotate, flip=flip) == {"rotate": rotate, "flip": flip}
    image = ctl.layers["image"]
    img = ctl.result.image
    for p, old in zip(flats, before, strict=True):
        canvas = np.array(TURNS[rotate, flip](*(ctl.anchor + p)))  # where it is shown now
        # napari shows that pixel there (its own transform of the image layer)
        shown = np.round(np.asarray(image.world_to_data(canvas), float)[-2:]).astype(int)
        assert tuple(shown) == old["pixel"], (rotate, flip)
        new = ctl.inspect(canvas)
        assert new["pixel"] == old["pixel"]
        np.testing.assert_array_equal(new["world"], old["world"])
        np.testing.assert_array_equal(new["world"], img.to_world(*old["pixel"]))
        np.testing.assert_allclose(ctl.flat_point(canvas), p, atol=1e-9)
    # a click there marks the same 3D point
    canvas = np.array(TURNS[rotate, flip](*(ctl.anchor + flats[0])))
    info = ctl.pick_flat(canvas)
    np.testing.assert_array_equal(viewer.layers["sheet pick"].data[0], before[0]["world"])
    assert info["pixel"] == before[0]["pixel"], (rotate, flip)


def test_measurements_orientation_letters_and_export_do_not_turn(sheet, tmp_path):
    _viewer, ctl = sheet
    p, q = _flat_points(ctl)[[0, -1]]
    layer = ctl.layers["measure"]
    layer.add_lines(np.array([p, q]))  # data = flat (the layer is translated by the anchor)
    before = ctl.measurements[-1]
    letters = ctl.screen_axes()["labels"]
    assert letters == ctl.orientation["labels"]
    ctl.set_display(rotate=180)
    # drawn on screen after the turn: the user's canvas points, mapped to the layer's data
    ends = [np.array(TURNS[180, False](*(ctl.anchor + x))) for x in (p, q)]
    data = np.array([np.asarray(layer.world_to_data(e), float)[-2:] for e in ends])
    layer.add_lines(data)
    after = ctl.measurements[-1]
    assert after["on_surface"] == pytest.approx(before["on_surface"], rel=1e-12)
    assert after["flat"] == pytest.approx(before["flat"], rel=1e-12)
    # upside down: screen down and right now show the opposite directions
    assert ctl.screen_axes()["labels"] == tuple(OPPOSITE[x] for x in letters)
    text = text_overlay(ctl.flat_viewer).text
    assert f"↓ {OPPOSITE[letters[0]]}" in text and f"→ {OPPOSITE[letters[1]]}" in text
    # the layers record the turn; an export keeps flat (row, col) order and says so
    assert layer.metadata["napari_curved_sections"]["rotate"] == 180
    out = ctl.export(tmp_path, formats=("tiff",), meshes=())
    np.testing.assert_array_equal(tifffile.imread(out["image"]), ctl.result.image.data)
    info = json.loads((tmp_path / "flat.json").read_text())
    assert info["display"] == {"rotate": 180, "flip": False}


def test_put_a_direction_up(sheet):
    _viewer, ctl = sheet
    for letter in ("S", "I", "A", "P"):  # one after the other on the same view
        _check_up(ctl, letter)


def _check_up(ctl, letter):
    flip = letter in ("A", "P")
    d = ctl.set_display(up=letter, flip=flip)
    assert d["flip"] == flip and d["rotate"] in (0, 90, 180, 270)
    # screen up (the opposite of down) is the direction closest to the letter's
    axes = ctl.screen_axes()
    up = -axes["down"]
    o = ctl.orientation
    world = {"S": [1, 0, 0], "I": [-1, 0, 0], "A": [0, 1, 0], "P": [0, -1, 0]}[letter]
    scores = []
    for r in (0, 90, 180, 270):
        m = {0: np.eye(2), 90: [[0, -1], [1, 0]], 180: -np.eye(2), 270: [[0, 1], [-1, 0]]}[r]
        m = (np.diag([1, -1]) if flip else np.eye(2)) @ np.asarray(m, float)
        f = m.T @ [-1.0, 0.0]
        v = f[0] * np.asarray(o["row"]) + f[1] * np.asarray(o["col"])
        scores.append(v @ world / np.linalg.norm(v))
    assert up @ world / np.linalg.norm(up) == pytest.approx(max(scores), abs=1e-12), letter


def test_bad_display_values_are_refused_and_change_nothing(sheet):
    _viewer, ctl = sheet
    ctl.set_display(rotate=90)
    for kwargs, words in (
        ({"rotate": 45}, "rotate must be 0, 90, 180 or 270"),
        ({"rotate": True}, "rotate must be"),
        ({"flip": "yes"}, "flip must be True or False"),
        ({"up": "X"}, "up must be one of S, I, A, P, R, L"),
        ({"up": [0, 0, 0]}, "non-zero"),
    ):
        with pytest.raises(ValueError, match=words):
            ctl.set_display(**kwargs)
        assert ctl.display == {"rotate": 90, "flip": False}


def test_the_toolbar_turns_the_view(sheet):
    viewer, _ctl = sheet
    bar = fa.flat_canvas(viewer).toolbar
    assert bar.turn_button.menu().actions()
    assert bar.turn(by=90) == {"rotate": 90, "flip": False}
    assert bar.turn(by=270) == {"rotate": 0, "flip": False}
    assert bar.turn(mirror=True) == {"rotate": 0, "flip": True}
    assert bar.turn(up="S")["flip"] is True
    assert bar.turn() == {"rotate": 0, "flip": False}
    assert api.links(viewer)  # nothing else changed
