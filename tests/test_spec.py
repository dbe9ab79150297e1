"""FlattenSpec (the one definition of a flat view) and flatten() (the one dispatcher)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from napari_curved_sections import (
    CoonsSurface,
    FlattenSpec,
    MarkerCurve,
    RuledSurface,
    SurfaceSamples,
    flatten,
    flatten_bennis,
    flatten_parallel,
    flatten_radial,
    flatten_ruled,
    optimal_plane,
)
from napari_curved_sections.io import Document
from napari_curved_sections.io import FlattenSpec as DocumentFlattenSpec


def _coons():
    rows = [
        np.array([[z, 20 + 4 * np.sin(x / 9 + z / 20), x] for x in np.linspace(0, 50, 6)])
        for z in (0.0, 12.0, 24.0, 36.0)
    ]
    return CoonsSurface(rows)


def _same(a, b):
    for name in ("xy", "xyz", "uv", "faces"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_the_document_model_is_the_spec():
    assert DocumentFlattenSpec is FlattenSpec


def test_dispatch_gives_the_building_blocks_meshes():
    surf = _coons()
    samples = SurfaceSamples(surf)
    focus = (0.4, 1.3)
    plane = optimal_plane(samples, objective="curvedness")
    _same(
        flatten(samples, FlattenSpec(focus=focus, objective="curvedness", phi=12.0)),
        flatten_parallel(samples, focus, normal=plane, angle=12.0),
    )
    _same(
        flatten(surf, FlattenSpec(method="radial", focus=focus, dtheta=3.0, reference=20.0)),
        flatten_radial(surf, focus, dtheta=3.0, reference=20.0),
    )
    _same(flatten(samples, FlattenSpec(method="bennis")), flatten_bennis(samples, (0.5, 1.5)))
    ruled = RuledSurface(MarkerCurve([[0, 0, 0], [0, 10, 20.0], [3, 30, 40]]), 12.0)
    _same(flatten(ruled, FlattenSpec(method="ruled")), flatten_ruled(ruled))
    with pytest.raises(ValueError, match="ruled surface"):
        flatten(surf, FlattenSpec(method="ruled"))


def test_the_default_plane_is_the_measured_one():
    samples = SurfaceSamples(_coons())
    measured = flatten(samples, FlattenSpec())
    heuristic = flatten(samples, FlattenSpec(objective="curvedness"))
    plane = optimal_plane(samples)
    np.testing.assert_allclose(measured.normal, plane.normal)
    from napari_curved_sections import distortion

    assert distortion(measured).mean <= distortion(heuristic).mean + 1e-12


def test_replace_validates_and_drops_what_no_longer_applies():
    spec = FlattenSpec(method="parallel", phi=30.0, normal=[0, 0, 1.0], focus=[0.2, 0.3])
    radial = spec.replace(method="radial", dtheta=2.0)
    assert (radial.phi, radial.normal, radial.focus, radial.dtheta) == (
        None,
        None,
        [0.2, 0.3],
        2.0,
    )
    assert spec.replace(method="ruled").focus is None
    with pytest.raises(ValueError, match="dtheta"):
        spec.replace(dtheta=1.0)  # radial only
    with pytest.raises(ValueError, match="pixel_size"):
        spec.replace(pixel_size=-1.0)
    with pytest.raises(ValueError, match="roi"):
        spec.replace(roi=[[0, 0], [1, 1]])  # fewer than 3 vertices


@settings(max_examples=50, deadline=None)
@given(
    method=st.sampled_from(["parallel", "radial", "bennis"]),
    pixel=st.floats(1e-3, 1e3),
    focus=st.tuples(st.floats(0, 1), st.floats(0, 3)),
    roi=st.lists(st.tuples(st.floats(0, 1), st.floats(0, 3)), min_size=3, max_size=12),
)
def test_json_round_trip_is_exact(method, pixel, focus, roi):
    spec = FlattenSpec(method=method, pixel_size=pixel, focus=focus, roi=roi)
    assert FlattenSpec.model_validate_json(spec.model_dump_json()) == spec
    doc = {
        "curves": [{"name": "c", "points": [[0.0, 0.0, 0.0], [0.0, 0.0, 10.0]]}],
        "surfaces": [{"name": "s", "type": "ruled", "curves": ["c"], "width": 4.0, "flatten": {}}],
    }
    doc["surfaces"][0]["flatten"] = spec.model_dump(mode="json", exclude_none=True)
    doc["surfaces"][0]["flatten"]["focus"] = [min(focus[0], 1.0), 0.0]
    back = Document.from_json(Document.model_validate(doc).to_json())
    assert back.surfaces[0].flatten.roi == spec.roi
