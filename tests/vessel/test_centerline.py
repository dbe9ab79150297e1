"""Centerlines from labels: within a voxel of the true axis, paths through trees, errors."""

from __future__ import annotations

import numpy as np
import pytest
from _vessel_refs import world_grid
from scipy.spatial import cKDTree

from napari_curved_sections import MarkerCurve
from napari_curved_sections.vessel import centerline_from_labels


def _dist_to(curve_pts, ref_pts):
    return cKDTree(ref_pts).query(curve_pts)[0]


def test_helical_tube_centerline_is_within_a_voxel_of_the_axis(tube):
    cl = centerline_from_labels(tube.labels, 1, scale=tube.scale)
    assert isinstance(cl, MarkerCurve)
    axis = tube.curve(np.linspace(0, 1, 20000))
    pts = cl(np.linspace(0, 1, 5000))
    assert _dist_to(pts, axis).max() <= tube.scale.max()
    # it covers the axis up to the rounded ends (thinning stops within r of a cap)
    ends = cl(np.array([0.0, 1.0]))
    far = [_dist_to(axis[[0, -1]], e[None]).min() for e in ends]
    assert max(far) <= tube.r + tube.scale.max()
    assert cl.length >= tube.curve.length - 2 * (tube.r + tube.scale.max())


def test_start_and_end_orient_the_curve_and_spacing_sets_the_points(tube):
    a, b = tube.curve(np.array([0.2, 0.8]))
    cl = centerline_from_labels(tube.labels, 1, scale=tube.scale, start=a, end=b, spacing=2.0)
    np.testing.assert_allclose(cl.points[0], a, atol=tube.scale.max())
    np.testing.assert_allclose(cl.points[-1], b, atol=tube.scale.max())
    chords = np.linalg.norm(np.diff(cl.points, axis=0), axis=1)
    np.testing.assert_allclose(chords, 2.0, rtol=0.1)
    back = centerline_from_labels(tube.labels, 1, scale=tube.scale, start=b, end=a, spacing=2.0)
    np.testing.assert_allclose(back.points[0], b, atol=tube.scale.max())


def test_translate_moves_the_centerline(tube):
    shift = np.array([5.0, -3.0, 2.0])
    ref = centerline_from_labels(tube.labels, 1, scale=tube.scale)
    got = centerline_from_labels(tube.labels, 1, scale=tube.scale, translate=shift)
    np.testing.assert_allclose(got.points, ref.points + shift, atol=1e-9)


def _capsules(shape, scale, segments, r):
    g = world_grid(shape, scale)
    lab = np.zeros(shape, np.uint8)
    for p, q in segments:
        p, q = np.asarray(p, float), np.asarray(q, float)
        t = np.clip(((g - p) @ (q - p)) / ((q - p) @ (q - p)), 0, 1)
        d = np.linalg.norm(g - (p + t[..., None] * (q - p)), axis=-1)
        lab[d <= r] = 1
    return lab


def test_branching_tree_takes_the_path_between_the_two_points():
    j, a, b, c = [10, 10, 10], [10, 10, 28], [10, 26, 4], [22, 2, 6]
    scale = np.array([0.5, 0.5, 0.5])
    lab = _capsules((50, 64, 64), scale, [(j, a), (j, b), (j, c)], r=2.0)
    cl = centerline_from_labels(lab, 1, scale=scale, start=a, end=b)
    pts = cl(np.linspace(0, 1, 2000))
    seg = np.concatenate([np.linspace(j, a, 400), np.linspace(j, b, 400)])
    assert _dist_to(pts, seg).max() <= 1.5  # within a voxel or so; the junction rounds
    # never enters branch c: its part beyond 6 mm from the junction stays > 4 mm away
    assert _dist_to(pts, np.linspace(j, c, 400)[160:]).min() > 4.0


def test_disconnected_pieces_are_refused():
    scale = np.ones(3)
    lab = _capsules(
        (20, 40, 40), scale, [([10, 5, 5], [10, 5, 35]), ([10, 30, 5], [10, 30, 35])], 2
    )
    with pytest.raises(ValueError, match="does not connect start and end"):
        centerline_from_labels(lab, 1, start=(10, 5, 6), end=(10, 30, 34))
    # alone, the longest path lies on one piece
    cl = centerline_from_labels(lab, 1)
    assert np.ptp(cl.points[:, 1]) < 3


def test_absent_label_and_bad_points_are_refused(tube):
    with pytest.raises(ValueError, match=r"label 3 does not occur.*values present: 0, 1"):
        centerline_from_labels(tube.labels, 3, scale=tube.scale)
    with pytest.raises(ValueError, match="start must be 3 finite numbers"):
        centerline_from_labels(tube.labels, 1, start=(1, 2))
    with pytest.raises(ValueError, match="spacing"):
        centerline_from_labels(tube.labels, 1, spacing=-1)
