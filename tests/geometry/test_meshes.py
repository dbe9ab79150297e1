"""Mesh helpers of the core: boundary loops, barycentric coordinates, display grids."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from napari_curved_sections import CoonsSurface, MarkerCurve, RuledSurface
from napari_curved_sections.geometry import grid_faces
from napari_curved_sections.geometry.meshes import (
    barycentric_3d,
    boundary_loops,
    build_surface,
    grid_shape_for_spacing,
)


@pytest.mark.parametrize(("nu", "nv"), [(2, 2), (3, 5), (7, 4)])
def test_boundary_loop_of_a_grid_is_its_rim(nu, nv):
    loops = boundary_loops(grid_faces(nu, nv))
    assert len(loops) == 1
    loop = loops[0]
    assert loop[0] == loop[-1]  # closed
    ij = np.stack(np.unravel_index(loop[:-1], (nu, nv)), -1)
    rim = (ij[:, 0] == 0) | (ij[:, 0] == nu - 1) | (ij[:, 1] == 0) | (ij[:, 1] == nv - 1)
    assert rim.all()
    assert len(set(loop[:-1].tolist())) == 2 * (nu - 1) + 2 * (nv - 1)


def test_boundary_loops_of_two_separate_triangles():
    loops = boundary_loops(np.array([[0, 1, 2], [3, 4, 5]]))
    assert sorted(sorted(set(lp.tolist())) for lp in loops) == [[0, 1, 2], [3, 4, 5]]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-50, 50), min_size=9, max_size=9),
    st.lists(st.floats(0.05, 1.0), min_size=3, max_size=3),
)
def test_barycentric_recovers_the_weights(corners, raw):
    tri = np.asarray(corners).reshape(3, 3)
    area = np.linalg.norm(np.cross(tri[1] - tri[0], tri[2] - tri[0]))
    if area < 1e-2:
        return  # degenerate triangle: no barycentric coordinates
    w = np.asarray(raw) / np.sum(raw)
    np.testing.assert_allclose(barycentric_3d(w @ tri, tri), w, atol=1e-6)


def test_grid_shape_follows_the_spacing_and_the_cap():
    curve = MarkerCurve([[0.0, 0.0, 0.0], [0.0, 0.0, 100.0]])  # a 100 mm segment
    with pytest.warns(UserWarning, match="straight"):
        ruled = RuledSurface(curve, width=20.0)
    nu, nv = grid_shape_for_spacing(ruled, 2.0)
    assert (nu - 1) * 2.0 >= 100.0 - 1e-9 and (nv - 1) * 2.0 >= 20.0 - 1e-9
    nu, nv = grid_shape_for_spacing(ruled, 0.01, max_vertices=5000)
    assert nu * nv <= 5000


def test_build_surface_reports_reversed_coons_curves():
    a = np.array([[0.0, 0.0, x] for x in (0.0, 10.0, 20.0)])
    b = a[::-1] + [10.0, 0.0, 0.0]  # drawn the other way round
    c = a + [20.0, 0.0, 0.0]
    surface, messages = build_surface("coons", [a, b, c])
    assert isinstance(surface, CoonsSurface) and surface.reversed.tolist() == [False, True, False]
    assert any("reversed" in m for m in messages)
    with pytest.raises(ValueError, match="kind"):
        build_surface("sphere", [a])
