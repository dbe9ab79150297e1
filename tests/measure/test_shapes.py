"""napari shapes as flat polygons."""

import numpy as np
import pytest

from napari_curved_sections.measure.shapes import shape_polygon


def test_ellipse_vertices_lie_on_the_ellipse():
    # napari stores an ellipse as the 4 corners of its bounding box
    box = np.array([[10.0, 20.0], [10.0, 30.0], [16.0, 30.0], [16.0, 20.0]])
    pts, closed = shape_polygon("ellipse", box)
    assert closed
    c, a, b = np.array([13.0, 25.0]), 3.0, 5.0
    np.testing.assert_allclose(((pts - c) / [a, b]) ** 2 @ [1, 1], 1.0, atol=1e-12)


@pytest.mark.parametrize(
    ("kind", "closed"), [("line", False), ("path", False), ("polygon", True), ("rectangle", True)]
)
def test_open_and_closed_shapes(kind, closed):
    v = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    pts, is_closed = shape_polygon(kind, np.hstack([np.zeros((3, 1)), v]))  # 3D vertices
    np.testing.assert_array_equal(pts, v)
    assert is_closed is closed
