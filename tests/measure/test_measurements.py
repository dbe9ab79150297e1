import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from napari_curved_sections import FlatMesh, ParametricSurface
from napari_curved_sections.measure import (
    MeasurementError,
    distance_from_focus,
    enclosed_area,
    polyline_length,
)


def stretched_plane(sx=2.0, sy=1.0, n=(23, 17)):
    """Plane z = 0 over [0, 10] × [0, 6], flattened with flat = (sx·x, sy·y): lengths and
    areas of the 3D image follow analytically from the stretch."""
    plane = ParametricSurface(
        lambda u, v: np.stack(np.broadcast_arrays(0 * u, v, u), -1), (0, 10), (0, 6)
    )
    verts, faces, uv = plane.mesh(*n)
    xy = np.stack([sx * verts[:, 2], sy * verts[:, 1]], 1)
    return FlatMesh(xy=xy, xyz=verts, uv=uv, faces=faces, focus_xy=np.array([10.0, 3.0]))


def bumpy_plane_with_exact_parameter_flat(n=60):
    """z = h(x, y) over a square, flattened with flat = (x, y); the 3D image of a flat
    straight segment lies on the triangulated surface: compare with dense sampling."""
    s = ParametricSurface(
        lambda u, v: np.stack(np.broadcast_arrays(2 * np.sin(u / 3) * np.cos(v / 4), v, u), -1),
        (0, 10),
        (0, 10),
    )
    verts, faces, uv = s.mesh(n, n)
    return FlatMesh(xy=verts[:, [2, 1]], xyz=verts, uv=uv, faces=faces)


inside = st.tuples(st.floats(0.01, 19.99), st.floats(0.01, 5.99))


@given(st.lists(inside, min_size=2, max_size=6))
def test_polyline_length_follows_the_stretch(points):
    flat = stretched_plane()
    pts = np.array(points)
    m = polyline_length(flat, pts)
    d = np.diff(pts, axis=0)
    expected = np.hypot(d[:, 0] / 2.0, d[:, 1]).sum()
    assert m.length_3d == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert m.length_flat == pytest.approx(np.hypot(d[:, 0], d[:, 1]).sum(), rel=1e-12)


def test_polyline_length_on_a_curved_mesh_matches_dense_sampling():
    flat = bumpy_plane_with_exact_parameter_flat()
    pts = np.array([[0.5, 0.7], [9.3, 4.1], [2.2, 9.6]])
    m = polyline_length(flat, pts)
    dense = np.concatenate([np.linspace(a, b, 20001) for a, b in itertools.pairwise(pts)])
    xyz, ok = flat.to_world(dense)
    assert ok.all()
    ref = np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum()
    assert m.length_3d == pytest.approx(ref, rel=1e-6)
    assert m.length_3d > m.length_flat


def test_enclosed_area_follows_the_stretch():
    flat = stretched_plane()
    # a non-convex L shape, flat area 2·2 + 2·4 = 12
    poly = np.array([[2, 1], [6, 1], [6, 3], [4, 3], [4, 5], [2, 5]], float)
    m = enclosed_area(flat, poly)
    assert m.area_flat == pytest.approx(12.0)
    assert m.area_3d == pytest.approx(6.0, rel=1e-12)  # flat x is stretched 2×


def test_enclosed_area_on_a_curved_mesh_equals_mesh_area_of_the_region():
    flat = bumpy_plane_with_exact_parameter_flat(41)
    # the whole parameter square: the 3D area is the whole mesh area
    square = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)
    assert enclosed_area(flat, square).area_3d == pytest.approx(flat.areas_3d().sum(), rel=1e-9)


@pytest.mark.parametrize(
    ("points", "match"),
    [
        ([[1, 1], [30, 1]], "leaves"),
        ([[1, 1]], "at least 2"),
        ([[1, 1, 1], [2, 2, 2]], r"\(m, 2\)"),
        ([[1, np.nan], [2, 2]], "NaN"),
    ],
)
def test_polyline_bad_input(points, match):
    with pytest.raises(MeasurementError, match=match):
        polyline_length(stretched_plane(), points)


def test_area_bad_input():
    flat = stretched_plane()
    with pytest.raises(MeasurementError, match="no area"):
        enclosed_area(flat, [[1, 1], [2, 2], [3, 3]])
    with pytest.raises(MeasurementError, match="outside"):
        enclosed_area(flat, [[1, 1], [40, 1], [40, 5]])
    assert issubclass(MeasurementError, ValueError)


def test_distance_from_focus():
    flat = stretched_plane()
    assert distance_from_focus(flat, [13.0, 7.0]) == pytest.approx(5.0)
    flat.focus_xy = None
    with pytest.raises(MeasurementError, match="no focus"):
        distance_from_focus(flat, [1.0, 1.0])
