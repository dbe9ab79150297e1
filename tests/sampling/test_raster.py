"""Rasterizer: areas, exact partition of shared edges, barycentric attributes."""

from __future__ import annotations

import numpy as np
import pytest
from _sampling_refs import flat_plane, grid_mesh, plane_frame
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull, Delaunay

from napari_curved_sections.sampling import rasterize


def _disc(n=40, radius=10.0):
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    xy = np.vstack([[0.0, 0.0], radius * np.c_[np.cos(th), np.sin(th)]])
    faces = np.array([[0, 1 + i, 1 + (i + 1) % n] for i in range(n)])
    area = 0.5 * n * radius**2 * np.sin(2 * np.pi / n)
    perimeter = 2 * n * radius * np.sin(np.pi / n)
    return xy, faces, area, perimeter


def _delaunay(rng, n=60):
    pts = rng.uniform(0, 20, size=(n, 2))
    tri = Delaunay(pts)
    hull = ConvexHull(pts)
    return pts, tri.simplices, hull.volume, hull.area, tri


def _coverage(xy, faces, ps, ref):
    """Per-pixel count of triangles covering it, rasterizing each triangle alone."""
    cov = np.zeros(ref.face.shape, int)
    for f in faces:
        cov += rasterize(xy, f[None], ps, origin=ref.origin, shape=ref.face.shape).face >= 0
    return cov


@pytest.mark.parametrize("ps", [0.05, 0.3, 1.0])
def test_disc_area(ps):
    xy, faces, area, perimeter = _disc()
    r = rasterize(xy, faces, ps)
    assert abs((r.face >= 0).sum() * ps**2 - area) <= perimeter * ps


@pytest.mark.parametrize("ps", [0.1, 0.37])
def test_delaunay_area_and_partition(rng, ps):
    xy, faces, area, perimeter, tri = _delaunay(rng)
    r = rasterize(xy, faces, ps)
    assert abs((r.face >= 0).sum() * ps**2 - area) <= perimeter * ps
    cov = _coverage(xy, faces, ps, r)
    assert cov.max() <= 1
    np.testing.assert_array_equal(cov > 0, r.face >= 0)
    # every pixel centre strictly inside a triangle (scipy's point location) gets it
    rows, cols = np.indices(r.face.shape)
    centres = r.origin + np.stack([rows, cols], -1).reshape(-1, 2) * ps
    simplex = tri.find_simplex(centres).reshape(r.face.shape)
    bary = np.einsum(
        "nij,nj->ni",
        tri.transform[simplex.ravel(), :2],
        centres - tri.transform[simplex.ravel(), 2],
    )
    bary = np.c_[bary, 1 - bary.sum(1)].reshape(*r.face.shape, 3)
    clear = (simplex >= 0) & (bary.min(axis=-1) > 1e-5)  # vertices snap by ~1e-6 px
    np.testing.assert_array_equal(r.face[clear], simplex[clear])
    # and nothing clearly outside the mesh is covered
    loose = tri.find_simplex(centres, tol=1e-9).reshape(r.face.shape)
    assert np.all(r.face[loose < 0] == -1)


@pytest.mark.parametrize("offset", [0.0, 0.5])
def test_vertices_on_pixel_centres_exact_partition(offset):
    """A grid whose vertices and edges run through pixel centres: every tie resolved once."""
    xy, faces = grid_mesh(6, 7, 10.0, 12.0)
    ps = 0.5
    origin = np.array([offset, offset]) * ps
    shape = (int(10 / ps) + 1, int(12 / ps) + 1)
    r = rasterize(xy, faces, ps, origin=origin, shape=shape)
    cov = _coverage(xy, faces, ps, r)
    assert cov.max() == 1
    rows, cols = np.indices(shape)
    cy, cx = origin[0] + rows * ps, origin[1] + cols * ps
    interior = (cy > 0) & (cy < 10) & (cx > 0) & (cx < 12)
    assert np.all(cov[interior] == 1)
    # diagonal ties too: rotate the mesh by 45 degrees (edges through centres diagonally)
    rot = np.array([[1.0, -1.0], [1.0, 1.0]]) * 0.5
    xy2 = xy @ rot.T
    r2 = rasterize(xy2, faces, 0.25)
    cov2 = _coverage(xy2, faces, 0.25, r2)
    assert cov2.max() == 1
    assert abs((r2.face >= 0).sum() * 0.25**2 - 60.0) <= 44 * 0.25


def test_barycentric_positions_are_exact_on_a_plane():
    flat = flat_plane()
    p0, er, ec, _ = plane_frame()
    r = rasterize(flat.xy, flat.faces, 0.3, xyz=flat.xyz, uv=flat.uv)
    rows, cols = np.indices(r.face.shape)
    fy, fx = r.origin[0] + rows * 0.3, r.origin[1] + cols * 0.3
    inside = r.face >= 0
    expected = p0 + fy[..., None] * er + fx[..., None] * ec
    np.testing.assert_allclose(r.xyz[inside], expected[inside], atol=1e-10)
    np.testing.assert_allclose(r.uv[inside, 0], fy[inside] / 16.0, atol=1e-12)
    assert np.isnan(r.xyz[~inside]).all()
    np.testing.assert_allclose(r.origin, flat.xy.min(0) + 0.15)


def test_face_normals_follow_flat_orientation():
    flat = flat_plane(3, 3, 2.0, 2.0)
    _, _, _, normal = plane_frame()
    r = rasterize(flat.xy, flat.faces, 0.1, xyz=flat.xyz, normals="face")
    # reversing the triangles' vertex order must not flip the normals
    r2 = rasterize(flat.xy, flat.faces[:, ::-1], 0.1, xyz=flat.xyz, normals="face")
    inside = r.face >= 0
    n = r.normals[inside]
    np.testing.assert_allclose(np.abs(n @ normal), 1.0, atol=1e-12)
    np.testing.assert_allclose(r2.normals[inside], n, atol=1e-12)


def test_degenerate_triangles_cover_nothing():
    xy = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 2.0]])
    r = rasterize(xy, np.array([[0, 1, 2]]), 0.1, shape=(30, 30), origin=(0.05, 0.05))
    assert (r.face >= 0).sum() == 0


@settings(max_examples=25)
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(4, 40),
    ps=st.floats(0.05, 2.0),
    snap=st.booleans(),
)
def test_hypothesis_partition_and_area(seed, n, ps, snap):
    """Random triangulations (optionally with vertices snapped onto pixel centres)."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 10, size=(n, 2))
    if snap:
        pts = np.round(pts / ps) * ps
    pts = np.unique(pts, axis=0)
    if len(pts) < 4 or np.linalg.matrix_rank(pts - pts[0]) < 2:
        return
    tri = Delaunay(pts)
    hull = ConvexHull(pts)
    origin = pts.min(0) if snap else None
    r = rasterize(pts, tri.simplices, ps, origin=origin)
    cov = _coverage(pts, tri.simplices, ps, r)
    assert cov.max() <= 1
    np.testing.assert_array_equal(cov > 0, r.face >= 0)
    assert abs((r.face >= 0).sum() * ps**2 - hull.volume) <= hull.area * ps + 4 * ps**2
