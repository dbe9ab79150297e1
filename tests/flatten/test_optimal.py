"""Optimal plane (methods §4.5), Table 6-1 relations and ROI (methods §4.6)."""

import numpy as np
import pytest
from _flatten_surfaces import bump, centre, coons, height_field, hemisphere, mix, saddle
from hypothesis import given, settings
from hypothesis import strategies as st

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
            plane = optimal_plane(table[name], objective="curvedness", weighted=weighted)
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
    plane = optimal_plane(s, objective="curvedness")
    np.testing.assert_allclose(plane.eigenvalues, np.sort(sv**2), rtol=1e-9)
    assert abs(np.dot(plane.normal, vt[-1])) == pytest.approx(1.0, abs=1e-9)
    unit = optimal_plane(s, objective="curvedness", weighted=False, area_weighted=False)
    a = s.normals.reshape(-1, 3)
    np.testing.assert_allclose(unit.eigenvalues, np.linalg.eigvalsh(a.T @ a), rtol=1e-9)


def _d(flat):
    return distortion(flat).mean


def test_curvedness_weighting_lowers_distortion_on_the_mix(table):
    s = table["mix"]
    heuristic = {"objective": "curvedness"}
    weighted = flatten_parallel(s, centre(s.surface), normal=optimal_plane(s, **heuristic))
    unit = flatten_parallel(
        s, centre(s.surface), normal=optimal_plane(s, weighted=False, **heuristic)
    )
    assert _d(weighted) < _d(unit)


@pytest.mark.parametrize("name", ["bump", "saddle", "mix"])
def test_optimal_parallel_planes_beat_bennis(table, name):
    s = table[name]
    ours = flatten_parallel(s, centre(s.surface))
    theirs = flatten_bennis(s, centre(s.surface))
    assert _d(ours) < _d(theirs)
    assert ours.info["n_flipped"] == 0


def test_flat_surface_falls_back_to_unit_weights():
    plane = optimal_plane(
        height_field(lambda x, y: 0 * x, (0, 10), (0, 5)), objective="curvedness"
    )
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


_ROIS = [  # (centre, semi-axes) in (u, v) of the mix surface: bump, saddle, both, edges
    ((-45.0, 0.0), (45.0, 22.5)),  # the former counter-example (curvedness: 1.169 -> 1.277)
    ((50.0, 10.0), (25.0, 20.0)),
    ((0.0, 0.0), (25.0, 20.0)),
    ((-60.0, 20.0), (20.0, 15.0)),
    ((40.0, -20.0), (30.0, 15.0)),
    ((-20.0, -25.0), (35.0, 12.0)),
    ((70.0, 25.0), (15.0, 15.0)),
    ((-75.0, -30.0), (12.0, 10.0)),
    ((10.0, 30.0), (60.0, 10.0)),
    ((25.0, 0.0), (10.0, 40.0)),
    ((-30.0, 15.0), (50.0, 25.0)),
    ((0.0, 0.0), (85.0, 42.0)),
]


@pytest.fixture(scope="module")
def mix_whole(table):
    s = table["mix"]
    return s, flatten_parallel(s, centre(s.surface))


@pytest.mark.parametrize("c, axes", _ROIS)
def test_roi_plane_never_raises_the_roi_distortion(mix_whole, c, axes):
    """The ROI tool never gives the ROI a higher mean D than the whole-surface plane does.

    With the measured objective the ROI's plane minimizes D over the ROI's faces, and the
    plane that the whole surface's flattening uses is one of its candidates (at the ROI's
    focus, where the ROI tool lays the flattening out).
    """
    s, whole = mix_whole
    roi = _ellipse(c, *axes)
    flat = flatten_roi(s, roi)
    after = distortion(flat).region(roi_face_mask(flat, roi))
    # the whole surface's plane, laid out from the ROI's focus (the ROI tool's focus) ...
    there = flatten_parallel(s, flat.focus, normal=whole.normal)
    assert after <= distortion(there).region(roi_face_mask(there, roi)) + 1e-12
    # ... and from its own focus: moving the focus changes D by a little at most (seen:
    # 1.3e-4 on a small ROI; the ROI tool's own guarantee is the exact one above)
    before = distortion(whole).region(roi_face_mask(whole, roi))
    assert after <= before + 1e-3
    plane = flat.info["plane"]
    assert after == pytest.approx(plane.mean_distortion, rel=1e-12)  # what the search reached
    assert plane.mean_distortion <= plane.info["heuristic_distortion"]
    # the ROI's faces cover at least what the heuristic's (curvedness) plane covers there
    heur = flatten_roi(s, roi, objective="curvedness")
    np.testing.assert_allclose(heur.normal, plane.info["heuristic_normal"], atol=1e-15)
    area = distortion(flat).area_3d[roi_face_mask(flat, roi)].sum()
    # (to 2 %: which faces straddling the ROI's boundary count moves with the plane)
    assert area >= (1 - 0.021) * distortion(heur).area_3d[roi_face_mask(heur, roi)].sum()


@settings(max_examples=12, deadline=None)
@given(
    st.floats(-80, 80),
    st.floats(-40, 40),
    st.floats(8, 60),
    st.floats(6, 30),
    st.floats(0, np.pi),
)
def test_random_roi_planes_never_raise_the_roi_distortion(mix_whole, cu, cv, a, b, rot):
    s, whole = mix_whole
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    x, y = a * np.cos(t), b * np.sin(t)
    roi = np.stack(
        [cu + x * np.cos(rot) - y * np.sin(rot), cv + x * np.sin(rot) + y * np.cos(rot)], 1
    )
    flat = flatten_roi(s, roi)
    after = distortion(flat).region(roi_face_mask(flat, roi))
    there = flatten_parallel(s, flat.focus, normal=whole.normal)
    assert after <= distortion(there).region(roi_face_mask(there, roi)) + 1e-12
    assert after <= distortion(whole).region(roi_face_mask(whole, roi)) + 1e-3


def _surfaces():
    return {
        "bump": bump(),
        "saddle": saddle(),
        "mix": mix(),
        "hemisphere": hemisphere(),
        "coons": coons(),
    }


@pytest.mark.parametrize("name", ["bump", "saddle", "mix", "hemisphere", "coons"])
def test_measured_plane_reaches_its_reported_distortion_and_beats_the_heuristic(name):
    s = SurfaceSamples(_surfaces()[name])
    focus = centre(s.surface)
    plane = optimal_plane(s)
    assert plane.info["objective"] == "distortion" and plane.info["evaluations"] > 10
    assert plane.focus == pytest.approx(focus)
    heur = optimal_plane(s, objective="curvedness")
    assert heur.mean_distortion is None and heur.info["evaluations"] == 0
    np.testing.assert_allclose(plane.eigenvalues, heur.eigenvalues, rtol=1e-12)
    np.testing.assert_allclose(plane.info["heuristic_normal"], heur.normal, atol=1e-15)
    ours = distortion(flatten_parallel(s, focus, normal=plane))
    theirs = distortion(flatten_parallel(s, focus, normal=heur))
    # the search's own measurement is the public one (same faces, same D)
    assert plane.mean_distortion == pytest.approx(ours.mean, rel=1e-12)
    assert plane.info["heuristic_distortion"] == pytest.approx(theirs.mean, rel=1e-12)
    assert ours.mean <= theirs.mean
    assert ours.area_3d.sum() >= (1 - 3e-3) * theirs.area_3d.sum()
    assert np.linalg.norm(plane.normal) == pytest.approx(1.0, abs=1e-12)


def test_measured_plane_beats_a_phi_sweep_on_the_symmetric_bump(table):
    """On the bump the two smallest eigenvalues nearly tie and the heuristic's φ is the worst
    of the admissible ones; the search must do at least as well as a plain 5° φ sweep."""
    s = table["bump"]
    focus = centre(s.surface)
    heur = optimal_plane(s, objective="curvedness")
    ref = distortion(flatten_parallel(s, focus, normal=heur))
    best = ref.mean
    for phi in np.arange(5.0, 180.0, 5.0):
        d = distortion(flatten_parallel(s, focus, normal=heur, angle=phi))
        if d.area_3d.sum() >= ref.area_3d.sum():
            best = min(best, d.mean)
    assert best < ref.mean - 0.02  # the sweep finds a clearly better plane (φ = 90°)
    assert optimal_plane(s).mean_distortion <= best + 1e-4


def test_focus_and_objective_are_checked(table):
    s = table["bump"]
    with pytest.raises(ValueError, match="objective"):
        optimal_plane(s, objective="thesis")
    with pytest.raises(ValueError, match="focus u"):
        optimal_plane(s, focus=(500.0, 0.0))
    off = optimal_plane(s, focus=(20.0, 10.0))
    assert off.focus == (20.0, 10.0)
    d = distortion(flatten_parallel(s, (20.0, 10.0), normal=off)).mean
    assert d == pytest.approx(off.mean_distortion, rel=1e-12)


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


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(3, 300))
def test_slab_point_in_polygon_matches_matplotlib(seed, m):
    """The ROI test of the search (edges binned in slabs) against matplotlib's Path."""
    from matplotlib.path import Path

    from napari_curved_sections.flatten import _kernels

    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 2 * np.pi, m))
    r = rng.uniform(0.3, 1.0, m)  # a star-shaped, generally non-convex polygon
    poly = np.ascontiguousarray(np.stack([r * np.cos(t), r * np.sin(t)], 1))
    slabs = _kernels.polygon_slabs(poly, max(m // 2, 1))
    pts = rng.uniform(-1.1, 1.1, (500, 2))
    got = np.array([_kernels._in_polygon(x, y, poly, *slabs) for x, y in pts])
    np.testing.assert_array_equal(got, Path(poly).contains_points(pts))
