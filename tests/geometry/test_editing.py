"""Curve-editing geometry: point insertion and slice crossings."""

import numpy as np
import pytest

from napari_curved_sections.geometry.editing import insertion_index, slice_crossings


@pytest.mark.parametrize(
    ("new", "expected"),
    [([0, 1, 5], 1), ([0, 1, 15], 2), ([0, 0, -3], 0), ([0, 0, 24], 3), ([0, 1, 12], 2)],
)
def test_insertion_index_least_lengthening(new, expected):
    pts = np.array([[0, 0, 0], [0, 0, 10], [0, 0, 20]], dtype=float)
    assert insertion_index(pts, new) == expected
    # brute force: the chosen index gives the shortest polyline
    lengths = [
        np.linalg.norm(np.diff(np.insert(pts, k, new, axis=0), axis=0), axis=1).sum()
        for k in range(len(pts) + 1)
    ]
    assert lengths[expected] == pytest.approx(min(lengths))


def test_slice_crossings_interpolate_and_count_vertices_once():
    poly = np.array([[0, 0, 0], [2, 2, 0], [4, 0, 0], [2, -2, 0]], dtype=float)
    hits = slice_crossings(poly, 0, 1.0)
    np.testing.assert_allclose(hits, [[1, 1, 0]])
    hits = slice_crossings(poly, 0, 3.0)
    np.testing.assert_allclose(hits, [[3, 1, 0], [3, -1, 0]])
    on_vertex = slice_crossings(poly, 0, 2.0)
    assert len(on_vertex) == 2  # through (2, 2) and the end (2, -2)
    assert slice_crossings(poly, 0, 9.0).shape == (0, 3)
