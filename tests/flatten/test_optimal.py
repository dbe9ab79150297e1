"""Optimal plane (SPEC §4.5), Table 6-1 relations and ROI (SPEC §4.6)."""

import numpy as np
import pytest
from _flatten_surfaces import bump, centre, height_field, mix, saddle

from napari_curved_sections import (
    RuledSurface,
    SurfaceSamples,
    distortion,
    flatten_bennis,
    flatten_parallel,
    flatten_roi,
    optimal_plane,
    roi_to_uv,
)
from napari_curved_sections.flatten import polygon_centroid, roi_face_mask

Y, X = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])  # world (z, y, x)


@pytest.fixture(scope="module")
def table():
    """Samples of the three Table 6-1 surfaces, shared by the tests below."""
    return {
        name: SurfaceSamples(f()) for name, f in (("bump", bump), ("saddle", saddle), ("mix", mix))
    }


def test_ruled_surface_has_a_null_eigenvalue_and_flattens_without_distortion():
    t = np.linspace(0, 3, 9)
    helix = np.stack([5 * t, 20 * np.sin(t), 20 * np.cos(t)], 1)  # non-planar directrix
    ruled = RuledSurface(helix, 40.0, theta=15.0)
    plane = optimal_plane(ruled)
    assert plane.eigenvalues[0] <= 1e-12 * plane.eigenvalues[2]
    assert abs(np.dot(plane.normal, ruled.ruling)) == pytest.approx(1.0, abs=1e-9)
    flat = flatten_parallel(ruled, (0.5, 0.0))  # normal=None: the optimal plane
    d = distortion(flat)
    assert d.mean == pytest.approx(1.0, abs=1e-9)
    assert np.abs(d.per_face - 1).max() < 1e-6


def test_bump_and_saddle_planes_are_along_the_thesis_axes(table):
    # thesis §6.4.1: Gaussian surface u_1 ≈ (0, −1, 0) (y axis), saddle u_1 ≈ (−1, 0, 0) (x)
    for name, axis in (("bump", Y), ("saddle", X)):
        for weighted in (True, False):
            plane = optimal_plane(table[name], weighted=weighted)
            assert abs(np.dot(plane.normal, axis)) == pytest.approx(1.0, abs=1e-9), name
            assert np.all(np.diff(plane.eigenvalues) >= 0)
            np.testing.assert_allclose(
                plane.eigenvectors @ plane.eigenvectors.T, np.eye(3), atol=1e-12
            )
            np.testing.assert_allclose(np.linalg.det(plane.eigenvectors), 1.0)


def test_eigen_decomposition_matches_an_svd_of_a(table):
    s = table["mix"]
    rows = (s.curvedness * np.sqrt(s.area_weights))[..., None] * s.normals
    _, sv, vt = np.linalg.svd(rows.reshape(-1, 3), full_matrices=False)
    plane = optimal_plane(s)
    np.testing.assert_allclose(plane.eigenvalues, np.sort(sv**2), rtol=1e-9)
    assert abs(np.dot(plane.normal, vt[-1])) == pytest.approx(1.0, abs=1e-9)
    unit = optimal_plane(s, weighted=False, area_weighted=False)
    a = s.normals.reshape(-1, 3)
    np.testing.assert_allclose(unit.eigenvalues, np.linalg.eigvalsh(a.T @ a), rtol=1e-9)


def _d(flat):
    return distortion(flat).mean


def test_curvedness_weighting_lowers_distortion_on_the_mix(table):
    s = table["mix"]
    weighted = flatten_parallel(s, centre(s.surface), normal=optimal_plane(s))
    unit = flatten_parallel(s, centre(s.surface), normal=optimal_plane(s, weighted=False))
    assert _d(weighted) < _d(unit)


@pytest.mark.parametrize("name", ["bump", "saddle", "mix"])
def test_optimal_parallel_planes_beat_bennis(table, name):
    s = table[name]
    ours = flatten_parallel(s, centre(s.surface))
    theirs = flatten_bennis(s, centre(s.surface))
    assert _d(ours) < _d(theirs)
    assert ours.info["n_flipped"] == 0


def test_flat_surface_falls_back_to_unit_weights():
    plane = optimal_plane(height_field(lambda x, y: 0 * x, (0, 10), (0, 5)))
    assert plane.info["weight_fallback"] and not plane.weighted
    assert plane.eigenvalues[1] <= 1e-12 * plane.eigenvalues[2]
    assert abs(plane.normal[0]) < 1e-12  # in the surface's plane (⟂ its normal z)


def _ellipse(c, a, b, n=48):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([c[0] + a * np.cos(t), c[1] + b * np.sin(t)], 1)


def test_polygon_centroid():
    # L-shape: two rectangles [0,2]x[0,1] (area 2, centroid (1, .5)) and [0,1]x[1,3]
    # (area 2, centroid (.5, 2)) → ((1 + .5)/2, (.5 + 2)/2)
    poly = [(0, 0), (2, 0), (2, 1), (1, 1), (1, 3), (0, 3)]
    assert polygon_centroid(poly) == pytest.approx((0.75, 1.25))
    assert polygon_centroid(poly[::-1]) == pytest.approx((0.75, 1.25))
    with pytest.raises(ValueError, match="no area"):
        polygon_centroid([(0, 0), (1, 1), (2, 2)])


def test_roi_lowers_its_distortion_and_moves_the_focus(table):
    s = table["mix"]
    whole = flatten_parallel(s, centre(s.surface))
    for c in [(50.0, 10.0), (0.0, 0.0)]:
        roi = _ellipse(c, 25, 20)
        flat = flatten_roi(s, roi)
        assert flat.focus == pytest.approx(c, abs=1e-9)  # centroid of a symmetric ellipse
        plane = flat.info["plane"]
        assert plane.n_samples < s.points.shape[0] * s.points.shape[1]
        before = distortion(whole).region(roi_face_mask(whole, roi))
        after = distortion(flat).region(roi_face_mask(flat, roi))
        assert after < before


def test_roi_plane_does_not_always_lower_the_roi_distortion(table):
    """A documented counter-example to "the ROI-optimal plane lowers the ROI's mean D".

    The optimal N_p minimises the curvedness-weighted sum of (n · N_p)² over the surface
    normals n (SPEC §4.5), a proxy for D, not D itself: on the bump half of the mix surface
    the ROI's own plane is worse for the ROI than the whole surface's plane.
    """
    s = table["mix"]
    whole = flatten_parallel(s, centre(s.surface))
    roi = _ellipse((-45.0, 0.0), 45.0, 22.5)
    flat = flatten_roi(s, roi)
    before = distortion(whole).region(roi_face_mask(whole, roi))
    after = distortion(flat).region(roi_face_mask(flat, roi))
    assert after > before + 0.05  # measured 1.1691 -> 1.2769


def test_roi_from_a_flat_polygon():
    # a plane z = 0 with (u, v) = (x, y): parallel flattening is an isometry, so the
    # (u, v) polygon is the flat polygon moved rigidly (focus → origin)
    plane = height_field(lambda x, y: 0 * x, (0, 40), (0, 30))
    flat = flatten_parallel(plane, (20, 15), normal=(0, 0.3, 1.0))
    poly = _ellipse((1.0, -2.0), 8, 5)
    uv = roi_to_uv(flat, poly)
    back, inside = flat.to_uv(poly)
    assert inside.all()

    # an isometry moves the polygon rigidly: same enclosed area, same distances to the focus
    def area(p):
        return 0.5 * abs(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))

    assert area(uv) == pytest.approx(area(poly), rel=1e-9)
    np.testing.assert_allclose(
        np.linalg.norm(back - [20, 15], axis=1), np.linalg.norm(poly, axis=1), rtol=1e-9
    )
    assert len(uv) >= len(poly)
    with pytest.raises(ValueError, match="fewer than 3"):
        roi_to_uv(flat, _ellipse((500.0, 500.0), 3, 3))


@pytest.mark.parametrize(
    "roi, match",
    [
        ([(0, 0), (1, 1)], "m >= 3"),
        ([(0, 0), (1, np.nan), (2, 0)], "NaN"),
        ([(0, 0), (1, 1), (2, 2)], "no area"),
        (_ellipse((1000.0, 1000.0), 1, 1), "no surface sample"),
    ],
)
def test_bad_roi(table, roi, match):
    with pytest.raises(ValueError, match=match):
        optimal_plane(table["bump"], roi=roi)
