"""Flattening a triangle mesh (methods §9.4) against the analytic projections of the sphere."""

import numpy as np
import pytest
from _flatten_surfaces import kabsch_residual
from _meshes import disk_points, hemisphere_mesh, sinusoidal
from scipy import ndimage
from scipy.spatial import Delaunay

import napari_curved_sections as ncs
from napari_curved_sections import MeshSurface

POLE = np.array([1.0, 0.0, 0.0])  # world z
FRONT = np.array([0.0, 0.0, 1.0])  # the hemisphere's centre, on the equator


@pytest.fixture(scope="module")
def hemi():
    return MeshSurface(*hemisphere_mesh(40))


@pytest.fixture(scope="module")
def hemi_flat(hemi):
    return ncs.flatten_parallel(hemi, FRONT, normal=POLE)


def test_hemisphere_mesh_is_the_sinusoidal_projection(hemi_flat):
    res, det = kabsch_residual(hemi_flat.xy, sinusoidal(hemi_flat.xyz))
    assert det > 0  # no mirror: the mesh's (outward) orientation is kept
    assert res < 0.015  # chords of a mesh with edges of about 0.04
    np.testing.assert_allclose(hemi_flat.xy[hemi_flat.reference][:, 1], 0.0, atol=1e-3)


def test_hemisphere_mesh_mean_distortion_is_the_exact_sinusoidal_figure(hemi_flat):
    d = ncs.distortion(hemi_flat)
    assert d.mean == pytest.approx(1.2290, abs=3e-3)
    assert d.n_invalid == 0
    assert not hemi_flat.flipped().any()
    assert hemi_flat.info["n_cut_twice"] == 0


def test_sections_keep_their_3d_lengths_and_planes(hemi_flat):
    flat = hemi_flat
    for line in [*flat.lines, flat.reference]:
        l3 = np.linalg.norm(np.diff(flat.xyz[line], axis=0), axis=1)
        l2 = np.linalg.norm(np.diff(flat.xy[line], axis=0), axis=1)
        np.testing.assert_allclose(l2, l3, rtol=1e-9, atol=1e-12)
    for line in flat.lines:  # each section lies in its plane z = const, straight in flat
        np.testing.assert_allclose(flat.xyz[line, 0], flat.xyz[line[0], 0], atol=1e-12)
        np.testing.assert_allclose(flat.xy[line, 0], flat.xy[line[0], 0], atol=1e-12)
    # vertices lie on the mesh, which lies on the sphere within its chord error
    r = np.linalg.norm(flat.xyz, axis=1)
    assert r.max() <= 1 + 1e-12 and r.min() > 0.999


def test_radial_on_the_mesh_is_the_azimuthal_equidistant(hemi):
    flat = ncs.flatten_radial(hemi, FRONT, dtheta=2.0)
    d = ncs.distortion(flat)
    assert d.mean == pytest.approx(np.pi**2 / 8, abs=3e-3)
    # radius = great-circle distance from the focus
    p = flat.xyz / np.linalg.norm(flat.xyz, axis=1, keepdims=True)
    rho = np.arccos(np.clip(p @ FRONT, -1, 1))
    np.testing.assert_allclose(np.linalg.norm(flat.xy, axis=1), rho, atol=2e-3)


def test_default_focus_is_nearest_the_area_centroid(hemi):
    flat = ncs.flatten_radial(hemi, None, dtheta=10.0)
    # the area centroid (0, 0, 1/2) is nearest the front pole
    np.testing.assert_allclose(flat.info["focus_xyz"], FRONT, atol=0.02)
    far = ncs.flatten_parallel(hemi, 5 * FRONT + [0, 0.1, 0], normal=POLE)  # off the mesh
    assert np.linalg.norm(far.xyz[far.reference].mean(axis=0)) < 1.0 + 1e-9


def test_dispatch_texture_and_picking(hemi):
    spec = ncs.FlattenSpec(method="parallel", normal=[1, 0, 0])
    flat = ncs.flatten(hemi, spec)
    assert flat.method == "parallel"
    rad = ncs.flatten(hemi, ncs.FlattenSpec(method="radial", dtheta=5.0, focus=[0.0, 0.0]))
    assert rad.method == "radial"
    rng = np.random.default_rng(0)
    vol = ndimage.gaussian_filter(rng.random((30, 30, 30)), 2)
    scale = (0.08, 0.08, 0.08)
    translate = (-1.2, -1.2, -1.2)
    img = ncs.extract_texture(flat, vol, pixel_size=0.05, scale=scale, translate=translate)
    c = img.coords[img.mask]
    ref = ndimage.map_coordinates(vol, ((c - translate) / scale).T, order=1)
    np.testing.assert_allclose(img.data[img.mask], ref, atol=1e-9)
    # picking: flat point -> 3D point on the mesh (within the chord error of the flat
    # mesh's triangles, whose vertices are on it)
    xyz, inside = flat.to_world(np.array([[0.3, 0.2], [-0.5, 0.1]]))
    assert inside.all()
    for p in xyz:
        _, _, q = hemi.closest_point(p)
        assert np.linalg.norm(q - p) < 0.25 * hemi.edge_length**2
    for line in flat.lines[::10]:
        for p in flat.xyz[line]:
            assert np.linalg.norm(hemi.closest_point(p)[2] - p) < 1e-12
    with pytest.raises(ValueError, match="'parallel' or 'radial'"):
        ncs.flatten(hemi, ncs.FlattenSpec(method="bennis"))


def test_optimal_plane_on_a_mesh_cylinder():
    # a half cylinder around z: sections by planes normal to z are straight (D = 1)
    pts = disk_points(20) * [1.0, 1.4]
    tri = Delaunay(pts).simplices
    th = pts[:, 0] * 1.3
    v = np.stack([pts[:, 1] * 2.0, np.sin(th), np.cos(th)], 1)
    mesh = MeshSurface(v, tri)
    plane = ncs.optimal_plane(mesh)
    assert abs(plane.normal @ POLE) > 0.99
    flat = ncs.flatten_parallel(mesh, [0.0, 0.0, 1.0])
    assert ncs.distortion(flat).mean == pytest.approx(1.0, abs=2e-3)


def test_marching_cubes_of_a_cut_ball():
    measure = pytest.importorskip("skimage.measure")
    n = 48
    g = (np.arange(n) - (n - 1) / 2) / 20.0
    zz, yy, xx = np.meshgrid(g, g, g, indexing="ij")
    ball = np.sqrt(zz**2 + yy**2 + xx**2)
    v, f, _, _ = measure.marching_cubes(ball, 1.0, spacing=(1 / 20,) * 3)
    v -= (n - 1) / 2 / 20.0
    with pytest.raises(ValueError, match="closed"):
        MeshSurface(v, f)
    keep = v[f].mean(axis=1)[:, 2] > 0.02  # the front half: a disk
    mesh = MeshSurface(v, f[keep])
    flat = ncs.flatten_parallel(mesh, FRONT, normal=POLE)
    d = ncs.distortion(flat)
    assert d.mean == pytest.approx(1.229, abs=0.03)
    assert d.n_invalid == 0


def _square(n=6):
    i, j = np.mgrid[0:n, 0:n]
    v = np.stack([np.zeros(n * n), i.ravel(), j.ravel()], 1).astype(float)
    a = (i[:-1, :-1] * n + j[:-1, :-1]).ravel()
    f = np.concatenate([np.stack([a, a + n, a + n + 1], 1), np.stack([a, a + n + 1, a + 1], 1)])
    return v, f


def test_meshes_that_are_not_disks_are_refused():
    v, f = _square()
    MeshSurface(v, f)  # a disk
    # inconsistent orientation is repaired
    g = f.copy()
    g[::3] = g[::3, ::-1]
    m = MeshSurface(v, g)
    assert (m.face_normals @ POLE).min() * (m.face_normals @ POLE).max() > 0
    with pytest.raises(ValueError, match="not manifold"):
        MeshSurface(np.vstack([v, [[1.0, 0, 0]]]), np.vstack([f, [[0, 7, 36]]]))  # a fin
    with pytest.raises(ValueError, match="separate pieces"):
        MeshSurface(np.vstack([v, v + [0, 10, 0]]), np.vstack([f, f + len(v)]))
    hole = np.ones(len(f), dtype=bool)
    centre = v[f].mean(axis=1)
    hole &= ~((np.abs(centre[:, 1] - 2.5) < 0.5) & (np.abs(centre[:, 2] - 2.5) < 0.5))  # a cell
    with pytest.raises(ValueError, match="2 boundary loops"):
        MeshSurface(v, f[hole])
    with pytest.raises(ValueError, match="not manifold"):  # two squares sharing a corner
        w = v + [0, 5, 5]
        w[0] = v[-1]
        MeshSurface(np.vstack([v, w]), np.vstack([f, f + len(v)]))
    # a Möbius strip
    n = 12
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = [
        np.stack(
            [
                s * np.sin(t / 2),
                (1 + s * np.cos(t / 2)) * np.cos(t),
                (1 + s * np.cos(t / 2)) * np.sin(t),
            ],
            1,
        )
        for s in (-0.3, 0.3)
    ]
    mv = np.concatenate(ring)
    mf = []
    for k in range(n):
        a, b = k, (k + 1) % n
        a2, b2 = a + n, b + n
        if k == n - 1:  # the half twist: the far side joins the opposite edge
            b, b2 = b2, b
        mf += [[a, b, b2], [a, b2, a2]]
    with pytest.raises(ValueError, match=r"not orientable|not a disk|boundary"):
        MeshSurface(mv, np.array(mf))
    with pytest.raises(ValueError, match=r"\(F, 3\)"):
        MeshSurface(v, f[:, :2])
    with pytest.raises(ValueError, match="index vertices"):
        MeshSurface(v, f + 100)


def test_bad_focus_and_planes(hemi):
    with pytest.raises(ValueError, match="focus must be"):
        ncs.flatten_parallel(hemi, [1.0, 2.0, 3.0, 4.0], normal=POLE)
    with pytest.raises(ValueError, match="tangent"):
        ncs.flatten_parallel(hemi, FRONT, normal=FRONT)
    with pytest.raises(ValueError, match="zero vector"):
        ncs.flatten_parallel(hemi, FRONT, normal=[0, 0, 0])
