"""Layer metadata models: round trips, the sample's entries, precise errors."""

import numpy as np
import pytest

from napari_curved_sections._constants import METADATA_KEY
from napari_curved_sections.plugin.metadata import (
    CurveDisplayMeta,
    MarkerCurveMeta,
    SurfaceMeta,
    VolumeMeta,
    from_layer,
    validate_layer,
)
from napari_curved_sections.sample_data._contrib import small_phantom


def _surface_meta(**kw):
    base = dict(
        kind="ruled",
        curve_layers=["c"],
        volume_layer="v",
        control_points=[[[0, 0, 0], [0, 1, 1], [0, 0, 2]]],
        width=4.0,
        theta=10.0,
        spacing=0.5,
        mesh_shape=(10, 5),
    )
    base.update(kw)
    return SurfaceMeta(**base)


def test_round_trip_and_rebuild():
    meta = _surface_meta()
    back = from_layer({METADATA_KEY: meta.to_metadata()})
    assert back == meta
    surf = back.to_surface()
    np.testing.assert_allclose(surf.curve.points, meta.control_points[0])
    assert surf.width == 4.0 and surf.theta == 10.0


def test_sample_data_entries_parse():
    for _data, kw, kind in small_phantom():
        if METADATA_KEY in kw.get("metadata", {}):
            model = from_layer(kw["metadata"])
            by_kind = {"points": MarkerCurveMeta, "shapes": CurveDisplayMeta}
            expected = by_kind.get(kind, VolumeMeta)
            assert isinstance(model, expected)


@pytest.mark.parametrize(
    ("entry", "match"),
    [
        (None, "has no 'napari_curved_sections' metadata"),
        ("text", "must be a dict"),
        ({"role": "marker_curve", "version": 99}, "version 99 is not supported"),
        ({"role": "teapot"}, "unknown metadata role 'teapot'"),
        ({"role": "marker_curve", "insert": "sideways"}, r"insert: .*'nearest' or 'append'"),
        ({"role": "marker_curve", "colour": "red"}, "colour: Extra inputs"),
        ({"role": "surface", "kind": "ruled"}, "curve_layers: Field required"),
    ],
)
def test_errors_name_the_problem(entry, match):
    meta = {} if entry is None else {METADATA_KEY: entry}
    with pytest.raises(ValueError, match=match):
        from_layer(meta)


def test_validate_layer_checks_type_and_role():
    class Points:  # stands in for a napari layer
        def __init__(self):
            self.name = "p"
            self.metadata = {METADATA_KEY: {"role": "marker_curve"}}

    assert isinstance(
        validate_layer(Points(), "marker_curve", layer_type="Points"), MarkerCurveMeta
    )
    with pytest.raises(ValueError, match="is a Points layer; a Shapes layer is needed"):
        validate_layer(Points(), layer_type="Shapes")
    with pytest.raises(ValueError, match="has role 'marker_curve', expected 'surface'"):
        validate_layer(Points(), "surface")
    with pytest.raises(ValueError, match="width"):
        _surface_meta(width=-1.0)
