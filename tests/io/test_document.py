"""The *.curved.json document: bit-exact round trips, conversions, precise rejections."""

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import napari_curved_sections as ncs
from napari_curved_sections.io import (
    CoonsSpec,
    CurveSpec,
    Document,
    DocumentError,
    FlattenSpec,
    RuledSpec,
    document_for_phantom,
    document_from_objects,
    load_document,
    save_document,
)
from napari_curved_sections.io.document import MAX_BYTES

finite = st.floats(min_value=-1e9, max_value=1e9, allow_nan=False, allow_infinity=False)
positive = st.floats(min_value=1e-300, max_value=1e9, allow_nan=False, exclude_min=False)


@st.composite
def documents(draw):
    n_curves = draw(st.integers(2, 4))
    curves = []
    for i in range(n_curves):
        pts = draw(st.lists(st.lists(finite, min_size=3, max_size=3), min_size=2, max_size=6))
        for j in range(1, len(pts)):
            if pts[j] == pts[j - 1]:
                pts[j] = [pts[j][0] + (1.0 if pts[j][0] < 0 else -1.0), *pts[j][1:]]
        color = draw(st.none() | st.sampled_from(["#ff0000", "#00ff0080"]))
        curves.append(CurveSpec(name=f"c{i}", points=pts, color=color))
    width = draw(positive)
    ruled = RuledSpec(
        name="r",
        type="ruled",
        curves=["c0"],
        width=width,
        theta=draw(st.floats(-360, 360)),
        steps=draw(st.none() | st.lists(positive, min_size=2, max_size=2)),
        flatten=FlattenSpec(
            method="ruled", pixel_size=draw(positive), offset=draw(finite), order=0
        ),
    )
    coons = CoonsSpec(
        name="k",
        type="coons",
        curves=[c.name for c in curves[: draw(st.integers(2, n_curves))]],
        flatten=FlattenSpec(
            method="parallel",
            pixel_size=draw(positive),
            focus=[draw(st.floats(0, 1)), 0.0],
            normal=draw(st.none() | st.just([0.0, 0.0, 1.0])),
            thickness=draw(st.floats(0, 1e9)),
            slab=draw(st.sampled_from(["mean", "max", "min"])),
        ),
    )
    return Document(
        units=draw(st.sampled_from(["mm", "µm", ""])), curves=curves, surfaces=[ruled, coons]
    )


@given(documents())
def test_round_trip_is_bit_exact(doc):
    text = doc.to_json()
    back = Document.from_json(text)
    assert back == doc
    assert back.to_json() == text
    for a, b in zip(doc.curves, back.curves, strict=True):
        np.testing.assert_array_equal(
            np.asarray(a.points).view(np.uint64), np.asarray(b.points).view(np.uint64)
        )


def test_save_load_file(tmp_path):
    doc = document_for_phantom()
    path = tmp_path / "s.curved.json"
    save_document(doc, path)
    assert load_document(path) == doc
    assert json.loads(path.read_text())["format"] == "napari-curved-sections"
    assert not list(tmp_path.glob("*.tmp-*"))


def test_objects_round_trip_through_document():
    doc = document_for_phantom()
    curves, surfaces = doc.build_curves(), doc.build_surfaces()
    assert isinstance(surfaces["aorta_cpr"], ncs.RuledSurface)
    assert isinstance(surfaces["chest_wall"], ncs.CoonsSurface)
    flat = {n: doc.surface(n).flatten for n in surfaces}
    again = document_from_objects(curves, surfaces, flatten=flat)
    assert again == doc
    # the rebuilt surfaces evaluate identically
    rebuilt = again.build_surfaces()
    u, v = np.linspace(0, 1, 7), np.linspace(0, 3, 5)
    np.testing.assert_array_equal(
        rebuilt["chest_wall"](u[:, None], v[None, :]),
        surfaces["chest_wall"](u[:, None], v[None, :]),
    )


def test_from_objects_matches_reversed_coons_curves_and_adds_missing():
    a = ncs.MarkerCurve([[0, 0, 0], [0, 5, 10.0]])
    b = ncs.MarkerCurve([[10, 5, 10], [10, 0, 0.0]])  # reversed by the Coons surface
    coons = ncs.CoonsSurface([a, b])
    assert coons.reversed[1]
    ruled = ncs.RuledSurface([[0, 0, 0], [1, 2, 3.0], [2, 0, 5.0]], 3.0, 10.0)
    doc = document_from_objects({"a": a, "b": b}, {"k": coons, "r": ruled})
    assert doc.surface("k").curves == ["a", "b"]
    assert doc.surface("r").curves == ["r/curve0"]
    assert doc.surface("r").theta == 10.0
    back = doc.build_surfaces()
    np.testing.assert_array_equal(back["k"](0.3, 0.7), coons(0.3, 0.7))
    np.testing.assert_array_equal(back["r"].ruling, ruled.ruling)


def test_parametric_surface_is_refused():
    surf = ncs.ParametricSurface(lambda u, v: np.stack([u, v, u * v], -1), (0, 1), (0, 1))
    with pytest.raises(DocumentError, match="wraps code"):
        document_from_objects({}, {"p": surf})


def _valid() -> dict:
    return json.loads(document_for_phantom().to_json())


def _expect(data, *fragments):
    text = data if isinstance(data, (str, bytes)) else json.dumps(data)
    with pytest.raises(DocumentError) as info:
        Document.from_json(text)
    msg = str(info.value)
    assert "\n" not in msg
    for f in fragments:
        assert f in msg, msg
    return info.value


def _with(path, value):
    data = _valid()
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "fragments"),
    [
        (("version",), 3, ["version", "unsupported", "3"]),
        (("version",), "1", ["version"]),
        (("version",), True, ["version"]),
        (("format",), "other", ["format"]),
        (("units",), "m" * 33, ["units"]),
        (("extra",), 1, ["extra", "Extra inputs"]),
        (("curves", 0, "points"), [[0, 0, 0]], ["curves[0].points"]),
        (("curves", 0, "points", 1), [0, 0], ["curves[0].points[1]"]),
        (("curves", 0, "points", 1, 2), "3", ["curves[0].points[1][2]"]),
        (("curves", 0, "points", 1, 2), True, ["curves[0].points[1][2]"]),
        (("curves", 0, "points", 1, 2), 1e300, ["curves[0].points[1][2]"]),
        (("curves", 0, "points", 1), [280.732421875, 182.224609375, 226.6767578125], ["coincide"]),
        (("curves", 0, "color"), "red", ["curves[0].color"]),
        (("curves", 0, "name"), "", ["curves[0].name"]),
        (("curves", 0, "name"), "a\nb", ["curves[0].name"]),
        (("curves", 1, "name"), "aorta", ["duplicate", "aorta"]),
        (("surfaces", 1, "name"), "aorta_cpr", ["duplicate"]),
        (("surfaces", 0, "curves"), ["nope"], ["surfaces[0].curves[0]", "unknown curve"]),
        (("surfaces", 0, "curves"), ["aorta", "coons_1"], ["surfaces[0].curves"]),
        (("surfaces", 1, "curves"), ["coons_1"], ["surfaces[1].curves"]),
        (("surfaces", 1, "curves"), ["coons_1", "coons_2", "coons_1"], ["repeat"]),
        (("surfaces", 0, "width"), -1.0, ["surfaces[0].width"]),
        (("surfaces", 0, "width"), KeyError, ["surfaces[0].width", "Field required"]),
        (("surfaces", 0, "type"), "parametric", ["surfaces[0]", "type"]),
        (("surfaces", 0, "theta"), 1e6, ["surfaces[0].theta"]),
        (("surfaces", 0, "flatten", "pixel_size"), 0, ["surfaces[0].flatten.pixel_size"]),
        (("surfaces", 0, "flatten", "method"), "arap", ["surfaces[0].flatten.method"]),
        (("surfaces", 0, "flatten", "focus"), [0.5, 0.0], ["focus applies to"]),
        (("surfaces", 1, "flatten", "focus"), [0.5, 3.5], ["focus", "outside"]),
        (("surfaces", 1, "flatten", "focus"), [0.5], ["surfaces[1].flatten.focus"]),
        (("surfaces", 1, "flatten"), {"method": "ruled", "pixel_size": 1.0}, ["needs a ruled"]),
        (("surfaces", 1, "flatten", "normal"), [0.0, 0.0, 0.0], ["non-zero"]),
        (("surfaces", 1, "flatten", "dtheta"), 1.0, ["dtheta applies to"]),
        (("surfaces", 1, "flatten", "order"), 3, ["surfaces[1].flatten.order"]),
        (("surfaces", 1, "flatten", "order"), True, ["surfaces[1].flatten.order"]),
        (("surfaces", 0, "order"), 1.0, ["surfaces[0].order"]),
        (("surfaces", 1, "flatten", "slab"), "sum", ["surfaces[1].flatten.slab"]),
        (("surfaces", 1, "flatten", "steps"), [0.1, -0.1], ["surfaces[1].flatten.steps[1]"]),
        (("surfaces",), {"a": 1}, ["surfaces"]),
    ],
)
def test_bad_fields_are_named(path, value, fragments):
    err = _expect(_with(path, value), *fragments)
    assert err.errors and all(isinstance(loc, str) for loc, _ in err.errors)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ('{"format": "napari-curved-sections", "version": 1, "units": NaN}', "NaN"),
        ('{"format": "napari-curved-sections", "version": 1, "x": -Infinity}', "Infinity"),
        ('{"format": "napari-curved-sections", "format": "x", "version": 1}', "duplicate key"),
        ('{"format": "napari-curved-sections", "version": 1, "units": 1e999}', "units"),
        ('{"format": "napari-curved-sections", "version": ' + "9" * 5000 + "}", "JSON"),
        ("[" * 100_000 + "]" * 100_000, "nested"),
        ('{"a": ' * 50 + "1" + "}" * 50, "nested"),
        ("", "not valid JSON"),
        ("[]", "JSON object"),
        ("null", "JSON object"),
        (b"\xff\xfe{}", "not valid JSON"),
        ('{"format": "napari-curved-sections", "version": 1, "curves": [', "not valid JSON"),
    ],
)
def test_hostile_text_is_rejected(text, fragment):
    _expect(text, fragment)


def test_huge_file_is_rejected_without_parsing(tmp_path):
    path = tmp_path / "big.curved.json"
    with open(path, "wb") as fh:
        fh.write(b" " * (MAX_BYTES + 10))
    with pytest.raises(DocumentError, match="larger than"):
        load_document(path)


def test_missing_file_is_a_document_error(tmp_path):
    with pytest.raises(DocumentError, match="cannot read"):
        load_document(tmp_path / "absent.curved.json")


def test_many_errors_are_summarised_on_one_line():
    data = _valid()
    for c in data["curves"]:
        c["points"][0][0] = "x"
    err = _expect(data, "curves[0].points[0][0]", "more error")
    assert len(err.errors) == 5


def test_build_surfaces_wraps_geometry_errors():
    data = _valid()
    # two Coons curves sharing both end points: valid fields, no surface
    data["curves"][2]["points"] = [
        data["curves"][1]["points"][0],
        [1.0, 2.0, 3.0],
        data["curves"][1]["points"][-1],
    ]
    doc = Document.from_json(json.dumps(data))
    with pytest.raises(DocumentError, match=r"surfaces\[1\]"):
        doc.build_surfaces()


def test_document_is_console_api():
    assert ncs.load_document is load_document
    for name in ("Document", "DocumentError", "save_document"):
        assert name in ncs.__all__
