"""Orientation of a flat view: world directions of +row / +col against analytic maps."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from napari_curved_sections.flatten import FlatMesh
from napari_curved_sections.flatten.orientation import direction_letter, flat_axes
from napari_curved_sections.geometry import grid_faces


def _grid(nr, nc, span_r, span_c):
    r, c = np.meshgrid(np.linspace(*span_r, nr), np.linspace(*span_c, nc), indexing="ij")
    return np.column_stack([r.ravel(), c.ravel()]), grid_faces(nr, nc)


def _mesh(xy, xyz, faces, focus_xy=None):
    return FlatMesh(xy=xy, xyz=xyz, uv=xy.copy(), faces=faces, focus_xy=focus_xy)


@settings(max_examples=40, deadline=None)
@given(
    quat=st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
        lambda q: np.linalg.norm(q) > 0.1
    ),
    at=st.tuples(st.floats(-9, 9), st.floats(-9, 9)),
)
def test_plane_axes_are_the_rotated_basis(quat, at):
    """A rigidly placed plane: +row / +col are the rotation's first two columns."""
    rot = Rotation.from_quat(quat).as_matrix()
    xy, faces = _grid(7, 9, (-10, 10), (-10, 10))
    xyz = np.column_stack([xy, np.zeros(len(xy))]) @ rot.T + [3.0, -2.0, 5.0]
    out = flat_axes(_mesh(xy, xyz, faces), at)
    np.testing.assert_allclose(out["row"], rot[:, 0], atol=1e-9)
    np.testing.assert_allclose(out["col"], rot[:, 1], atol=1e-9)
    for axis, label in zip((rot[:, 0], rot[:, 1]), out["labels"], strict=True):
        top = np.sort(np.abs(axis))
        assume(top[-1] - top[-2] > 1e-6)  # no tie between two world axes
        k = int(np.argmax(np.abs(axis)))
        assert label == "SIAPRL"[2 * k + (axis[k] < 0)]


def test_cylinder_unrolled_axes_follow_the_tangents():
    """Unrolled cylinder x = R cos(c/R), y = R sin(c/R), z = row: tangents analytically."""
    radius = 20.0
    xy, faces = _grid(41, 161, (-10, 10), (-30, 30))
    c = xy[:, 1] / radius
    xyz = np.column_stack([xy[:, 0], radius * np.sin(c), radius * np.cos(c)])
    focus = np.array([1.3, 17.0])
    out = flat_axes(_mesh(xy, xyz, faces, focus_xy=focus))
    t = focus[1] / radius
    np.testing.assert_allclose(out["row"], [1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(out["col"], [0, np.cos(t), -np.sin(t)], atol=1e-2)
    # t = 0.85 rad: sin t = 0.75 > cos t = 0.66, so +col is mostly -x (left)
    assert out["labels"] == ("S", "L")


@pytest.mark.parametrize(
    ("vector", "letter"),
    [
        ((1, 0, 0), "S"),
        ((-2, 1, 0), "I"),
        ((0, 3, 1), "A"),
        ((0, -3, 1), "P"),
        ((0.1, 0.2, 0.9), "R"),
        ((0, 0, -1), "L"),
    ],
)
def test_direction_letter(vector, letter):
    assert direction_letter(vector) == letter


def test_bad_input():
    xy, faces = _grid(3, 3, (0, 1), (0, 1))
    mesh = _mesh(xy, np.column_stack([xy, np.zeros(9)]), faces)
    with pytest.raises(ValueError, match="off the flat mesh"):
        flat_axes(mesh, (5.0, 5.0))
    with pytest.raises(ValueError, match="non-zero"):
        direction_letter((0, 0, 0))
