import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from napari_curved_sections import (
    CoonsSurface,
    MarkerCurve,
    ParametricSurface,
    RuledSurface,
)
from napari_curved_sections.geometry import DegenerateDirectrixWarning


def sphere(radius=1.0, derivatives=False):
    """(λ, φ) ↦ R (sin φ, cos φ sin λ, cos φ cos λ): the hemisphere x ≥ 0."""

    def f(u, v):
        return radius * np.stack(
            np.broadcast_arrays(np.sin(v), np.cos(v) * np.sin(u), np.cos(v) * np.cos(u)), -1
        )

    def d(u, v):
        cu, su, cv, sv = np.cos(u), np.sin(u), np.cos(v), np.sin(v)
        z = 0 * u * v
        r = radius
        return (
            r * np.stack(np.broadcast_arrays(z, cv * cu, -cv * su), -1),
            r * np.stack(np.broadcast_arrays(cv + z, -sv * su, -sv * cu), -1),
            r * np.stack(np.broadcast_arrays(z, -cv * su, -cv * cu), -1),
            r * np.stack(np.broadcast_arrays(z, -sv * cu, sv * su), -1),
            r * np.stack(np.broadcast_arrays(-sv + z, -cv * su, -cv * cu), -1),
        )

    rng = (-np.pi / 2, np.pi / 2)
    return ParametricSurface(f, rng, rng, derivatives=d if derivatives else None)


def wavy_curves(n=4, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        x = np.linspace(0, 60, 6)
        y = 8 * np.sin(x / 15 + 0.3 * k) + rng.normal(0, 1, 6)
        z = 12.0 * k + rng.normal(0, 1, 6)
        out.append(np.stack([z, y, x], 1))
    return out


# ---- differential geometry ---------------------------------------------------------------
@pytest.mark.parametrize("analytic", [False, True])
@pytest.mark.parametrize("radius", [0.5, 1.0, 7.0])
def test_sphere_curvatures(radius, analytic):
    s = sphere(radius, analytic)
    u = np.linspace(-np.pi / 2, np.pi / 2, 9)[:, None]
    v = np.linspace(-np.pi / 2, np.pi / 2, 9)[None, :]  # includes both poles
    c = s.curvature(u, v)
    np.testing.assert_allclose(np.abs(c.mean), 1 / radius, rtol=1e-6)
    np.testing.assert_allclose(c.gaussian, 1 / radius**2, rtol=1e-6)
    np.testing.assert_allclose(c.curvedness, np.sqrt(2) / radius, rtol=1e-6)
    np.testing.assert_allclose(c.k1, c.k2, atol=1e-5 / radius)


def test_sphere_normals_unit_and_radial_including_poles():
    s = sphere(3.0)
    u = np.linspace(-np.pi / 2, np.pi / 2, 11)[:, None]
    v = np.linspace(-np.pi / 2, np.pi / 2, 11)[None, :]
    n = s.normal(u, v)
    p = s(u, v) / 3.0
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, rtol=1e-12)
    # consistently oriented: all inward or all outward, (anti)parallel to the position
    dots = np.einsum("...i,...i", n, p)
    assert np.all(np.abs(np.abs(dots) - 1) < 1e-5)
    assert np.all(np.sign(dots) == np.sign(dots.flat[0]))


def test_parametric_finite_differences_match_analytic():
    fd, an = sphere(2.0), sphere(2.0, derivatives=True)
    u = np.linspace(-1.57, 1.57, 13)[:, None]  # points within 2h of the range ends too
    v = np.linspace(-1.5, 1.5, 7)[None, :]
    for a, b in zip(fd.derivatives(u, v), an.derivatives(u, v), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-6)


def test_cylinder_from_ruled_circle_has_zero_gaussian_curvature():
    ang = np.linspace(0, 1.5 * np.pi, 12)
    radius = 20.0
    circle = np.stack([0 * ang, radius * np.sin(ang), radius * np.cos(ang)], 1)
    r = RuledSurface(circle, width=30)
    np.testing.assert_allclose(np.abs(r.ruling), [1, 0, 0], atol=1e-12)
    t = np.linspace(0.05, 0.95, 19)[:, None]
    v = np.linspace(-15, 15, 5)[None, :]
    c = r.curvature(t, v)
    np.testing.assert_allclose(c.gaussian, 0, atol=1e-15)
    # a cylinder over a plane curve of curvature κ has |H| = κ / 2
    d1, d2 = r.curve.derivative(t[:, 0], 1), r.curve.derivative(t[:, 0], 2)
    kappa = np.linalg.norm(np.cross(d1, d2), axis=1) / np.linalg.norm(d1, axis=1) ** 3
    np.testing.assert_allclose(np.abs(c.mean), np.broadcast_to(kappa[:, None] / 2, (19, 5)))
    np.testing.assert_allclose(np.abs(c.mean[8]), 1 / (2 * radius), rtol=2e-2)


# ---- ruled surfaces ----------------------------------------------------------------------
@st.composite
def space_curves(draw):
    n = draw(st.integers(3, 8))
    seed = draw(st.integers(0, 10_000))
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.normal(0, 10, (n, 3)) + [0, 0, 12], axis=0)
    return pts


@given(space_curves(), st.floats(0.1, 100), st.floats(-360, 360))
def test_ruled_ruling_is_rotated_smallest_variance_axis(pts, width, theta):
    r = RuledSurface(pts, width, theta)
    samples = r.curve(np.linspace(0, 1, 512))
    _w, vec = np.linalg.eigh(np.cov(samples.T))  # independent PCA
    xc, xb = vec[:, 0], vec[:, 1]
    assert abs(abs(np.dot(r.axes[2], xc)) - 1) < 1e-8
    assert abs(abs(np.dot(r.axes[1], xb)) - 1) < 1e-8
    th = np.deg2rad(theta)
    expected = np.cos(th) * r.axes[2] + np.sin(th) * r.axes[1]
    np.testing.assert_allclose(r.ruling, expected, atol=1e-12)
    assert np.linalg.norm(r.ruling) == pytest.approx(1.0)
    np.testing.assert_allclose(r.axes @ r.axes.T, np.eye(3), atol=1e-12)
    t = np.linspace(0, 1, 23)
    np.testing.assert_allclose(r(t, 0.0), r.curve(t), atol=1e-9)
    np.testing.assert_allclose(
        r(t, width / 2) - r(t, -width / 2), np.broadcast_to(width * r.ruling, (23, 3)), atol=1e-9
    )


def test_planar_directrix_gives_plane_normal():
    rng = np.random.default_rng(3)
    e1, e2 = np.linalg.qr(rng.normal(size=(3, 3)))[0][:, :2].T
    normal = np.cross(e1, e2)
    s = np.linspace(0, 1, 7)
    pts = 5 + 40 * np.outer(s, e1) + 15 * np.outer(np.sin(4 * s), e2)
    r = RuledSurface(pts, 10.0)
    assert abs(abs(np.dot(r.ruling, normal)) - 1) < 1e-10
    assert not r.degenerate


def test_straight_directrix_is_deterministic_and_warns():
    line = [[10, 0, 0], [10, 5, 20], [10, 10, 40]]  # in an axial slice (z = 10)
    with pytest.warns(DegenerateDirectrixWarning):
        r = RuledSurface(line, 8.0)
    assert r.degenerate
    np.testing.assert_allclose(r.ruling, [1, 0, 0], atol=1e-12)  # the slice normal
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DegenerateDirectrixWarning)
        again = RuledSurface(line, 8.0)
        two = RuledSurface([[0, 0, 0], [0, 0, 1]], 1.0)
    np.testing.assert_array_equal(again.ruling, r.ruling)
    assert abs(np.dot(two.ruling, [0, 0, 1])) < 1e-12
    assert np.isfinite(two.mesh(4, 3)[0]).all()


@pytest.mark.parametrize("width", [0, -1, np.nan, np.inf, "a"])
def test_ruled_bad_width(width):
    with pytest.raises(ValueError, match="width"):
        RuledSurface([[0, 0, 0], [0, 1, 1], [1, 2, 0]], width)


def test_ruled_bad_theta_and_parameters():
    with pytest.raises(ValueError, match="theta"):
        RuledSurface([[0, 0, 0], [0, 1, 1], [1, 2, 0]], 2, theta=np.nan)
    r = RuledSurface([[0, 0, 0], [0, 1, 1], [1, 2, 0]], 2)
    with pytest.raises(ValueError, match="v must lie"):
        r(0.5, 3.0)
    with pytest.raises(ValueError, match="u must lie"):
        r(-0.1, 0.0)


# ---- Coons surfaces ----------------------------------------------------------------------
@given(st.integers(2, 7), st.integers(0, 1000))
def test_coons_interpolates_boundary_and_side_curves(n, seed):
    curves = wavy_curves(n, seed)
    s = CoonsSurface(curves)
    u = np.linspace(0, 1, 41)
    scale = np.abs(np.concatenate(curves)).max()
    for k, c in enumerate(s.curves):
        np.testing.assert_allclose(s(u, s.patch_knots[k]), c(u), atol=1e-9 * scale)
        np.testing.assert_allclose(c.points, curves[k], atol=0)
    v = np.linspace(0, n - 1, 57)
    np.testing.assert_allclose(s(0.0, v), s.sides[0](v), atol=1e-9 * scale)
    np.testing.assert_allclose(s(1.0, v), s.sides[1](v), atol=1e-9 * scale)
    # the side curves pass through the curves' end points in order
    np.testing.assert_allclose(s.sides[0](s.patch_knots), [c[0] for c in curves], atol=1e-9)
    np.testing.assert_allclose(s.sides[1](s.patch_knots), [c[-1] for c in curves], atol=1e-9)


@given(st.integers(3, 7), st.integers(0, 1000))
def test_coons_is_c1_across_patch_joins(n, seed):
    s = CoonsSurface(wavy_curves(n, seed))
    u = np.linspace(0, 1, 15)
    eps = 1e-7
    for knot in s.patch_knots[1:-1]:
        below = s.derivatives(u, knot - eps)
        above = s.derivatives(u, knot + eps)
        for a, b in zip(below[:2], above[:2], strict=True):  # P_u, P_v continuous
            np.testing.assert_allclose(a, b, atol=1e-5 * (1 + np.abs(a).max()))
        na, nb = s.normal(u, knot - eps), s.normal(u, knot + eps)
        np.testing.assert_allclose(na, nb, atol=1e-6)


@given(st.integers(2, 5), st.integers(0, 1000))
def test_coons_analytic_derivatives_match_finite_differences(n, seed):
    s = CoonsSurface(wavy_curves(n, seed))
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.05, 0.95, 20)
    k = rng.integers(0, n - 1, 20)
    w = rng.uniform(0.1, 0.9, 20)
    v = s.patch_knots[k] + w * np.diff(s.patch_knots)[k]  # stay inside one patch
    h = 1e-5
    pu, pv, puu, puv, pvv = s.derivatives(u, v)
    fu = (s(u + h, v) - s(u - h, v)) / (2 * h)
    fv = (s(u, v + h) - s(u, v - h)) / (2 * h)
    fuu = (s(u + h, v) - 2 * s(u, v) + s(u - h, v)) / h**2
    fvv = (s(u, v + h) - 2 * s(u, v) + s(u, v - h)) / h**2
    fuv = (s(u + h, v + h) - s(u + h, v - h) - s(u - h, v + h) + s(u - h, v - h)) / (4 * h * h)
    for a, b in ((pu, fu), (pv, fv)):
        np.testing.assert_allclose(a, b, atol=1e-5 * (1 + np.abs(a).max()))
    # the curves are C² splines: a knot inside the stencil spoils the second difference
    for a, b in ((puu, fuu), (puv, fuv), (pvv, fvv)):
        np.testing.assert_allclose(a, b, atol=5e-2 * (1 + np.abs(a).max()))


def test_coons_reverses_misoriented_curves():
    curves = wavy_curves(4)
    flipped = [curves[0], curves[1][::-1], curves[2], curves[3][::-1]]
    s = CoonsSurface(flipped)
    assert s.reversed.tolist() == [False, True, False, True]
    ref = CoonsSurface(curves)
    u, v = np.linspace(0, 1, 9)[:, None], np.linspace(0, 3, 13)[None, :]
    np.testing.assert_allclose(s(u, v), ref(u, v), atol=1e-9)


def test_coons_normals_consistently_oriented():
    s = CoonsSurface(wavy_curves(5))
    u, v = np.linspace(0, 1, 21)[:, None], np.linspace(0, 4, 41)[None, :]
    n = s.normal(u, v)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1, rtol=1e-12)
    # neighbouring normals never flip
    assert (np.einsum("...i,...i", n[1:], n[:-1]) > 0).all()
    assert (np.einsum("...i,...i", n[:, 1:], n[:, :-1]) > 0).all()


def test_coons_bad_input():
    with pytest.raises(ValueError, match="at least 2"):
        CoonsSurface([wavy_curves(1)[0]])
    with pytest.raises(ValueError, match="at least 2"):
        CoonsSurface([])
    c = wavy_curves(2)[0]
    with pytest.raises(ValueError, match="share both end points"):
        CoonsSurface([c, c])
    with pytest.raises(ValueError, match="sequence"):
        CoonsSurface(3)
    s = CoonsSurface(wavy_curves(3))
    with pytest.raises(ValueError, match="v must lie"):
        s(0.5, 2.5)
    with pytest.raises(ValueError, match="non-finite"):
        s(np.nan, 1.0)


# ---- meshes and steps --------------------------------------------------------------------
@pytest.mark.parametrize(
    "surface", [sphere(2.0), CoonsSurface(wavy_curves(3))], ids=["sphere", "coons"]
)
def test_mesh_faces_agree_with_normals(surface):
    verts, faces, uv = surface.mesh(12, 9)
    assert verts.shape == (108, 3) and uv.shape == (108, 2) and faces.shape == (2 * 11 * 8, 3)
    np.testing.assert_allclose(verts, surface(uv[:, 0], uv[:, 1]))
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    fn = np.cross(b - a, c - a)
    cen = uv[faces].mean(axis=1)
    n = surface.normal(cen[:, 0], cen[:, 1])
    ok = np.linalg.norm(fn, axis=1) > 1e-12  # faces touching a pole are degenerate
    assert (np.einsum("ij,ij->i", fn[ok], n[ok]) > 0).all()


def test_optimal_steps_resolve_voxel_size():
    s = sphere(50.0)
    du, dv = s.optimal_steps(0.5)
    # a great circle of radius 50 needs arc step s with s²/(2R)·... < 0.5: about 2√(R h)
    for d in (du, dv):
        assert d * 50 < 2 * np.sqrt(2 * 50 * 0.5) * 1.01
        assert d * 50 > 0.25 * np.sqrt(2 * 50 * 0.5)
    finer = s.optimal_steps(0.1)
    assert finer[0] < du and finer[1] < dv
    plane = ParametricSurface(
        lambda u, v: np.stack(np.broadcast_arrays(0 * u, v, u), -1), (0, 10), (0, 5)
    )
    assert plane.optimal_steps(0.1) == (5.0, 2.5)
    u, v = plane.grid((3.0, 1.0))
    np.testing.assert_allclose(u, np.linspace(0, 10, 5))
    np.testing.assert_allclose(v, np.linspace(0, 5, 6))
    with pytest.raises(ValueError, match="voxel_size"):
        s.optimal_steps(0)


def test_coons_optimal_steps_from_boundary_curves():
    s = CoonsSurface(wavy_curves(4))
    du, _dv = s.optimal_steps(0.2)
    u = np.arange(0, 1 + du / 2, du)
    for c in s.curves:
        p = c(np.clip(u, 0, 1))
        a, m, b = p[:-2], p[1:-1], p[2:]
        h = np.linalg.norm(np.cross(m - a, b - a), axis=1) / np.linalg.norm(b - a, axis=1)
        assert h.max() < 0.2


def test_marker_curve_objects_accepted():
    curves = [MarkerCurve(c) for c in wavy_curves(3)]
    s = CoonsSurface(curves)
    assert s.n_patches == 2 and s.v_range == (0.0, 2.0)
    assert isinstance(RuledSurface(curves[0], 5).curve, MarkerCurve)


def test_straight_directrix_doubling_back_is_finite():
    with pytest.warns(DegenerateDirectrixWarning):
        r = RuledSurface([[0, 0, 0], [0, 0, 10], [0, 0, 0.0001]], 4.0)
    assert np.isfinite(r.ruling).all() and np.isfinite(r.axes).all()
    assert abs(np.dot(r.ruling, [0, 0, 1])) < 1e-9
