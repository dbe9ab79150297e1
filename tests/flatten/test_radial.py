"""Radial planes flattening against independent references (methods §4.3, §4.4, §4.8).

References: the azimuthal equidistant projection of the unit hemisphere (computed from
the 3D points alone), exact isometry of a plane, the analytic plane–cylinder ellipse and
its arc length by quadrature, and the surface evaluated at the returned ``(u, v)``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from napari_curved_sections import (
    FlatMesh,
    ParametricSurface,
    distortion,
    flatten_radial,
)
from napari_curved_sections.flatten import RadialFlattener, coarse_steps
from napari_curved_sections.flatten import _radial_kernels as rk
from napari_curved_sections.flatten.radial import measured_cost

HALF = np.pi / 2


def _hemi_lonlat(lam, phi):
    lam, phi = np.broadcast_arrays(lam, phi)
    return np.stack([np.sin(phi), np.cos(phi) * np.sin(lam), np.cos(phi) * np.cos(lam)], -1)


def _hemi_colat(colat, lon):
    colat, lon = np.broadcast_arrays(colat, lon)
    return np.stack([np.cos(colat), np.sin(colat) * np.sin(lon), np.sin(colat) * np.cos(lon)], -1)


@pytest.fixture(scope="module")
def hemisphere_lonlat():
    """Hemisphere x >= 0 over (λ, φ) ∈ [-π/2, π/2]²; its centre (0, 0) is the pole x = 1."""
    return ParametricSurface(_hemi_lonlat, (-HALF, HALF), (-HALF, HALF))


@pytest.fixture(scope="module")
def hemisphere_colat():
    """Hemisphere z >= 0 over colatitude × longitude; the pole u = 0 is degenerate."""
    return ParametricSurface(_hemi_colat, (0.0, HALF), (-np.pi, np.pi))


def _kabsch_2d(src, dst):
    """Best rigid motion (rotation, possibly mirrored, + translation) of src onto dst."""
    cs, cd = src.mean(0), dst.mean(0)
    u, _, vt = np.linalg.svd((src - cs).T @ (dst - cd))
    rot = u @ vt
    return (src - cs) @ rot + cd


def _azimuthal_equidistant(xyz, pole):
    """ρ = angle from the pole, azimuth in the tangent plane at the pole."""
    p = xyz / np.linalg.norm(xyz, axis=1, keepdims=True)
    rho = np.arccos(np.clip(p @ pole, -1.0, 1.0))
    e1 = np.cross(pole, [0.3, 0.5, 0.7])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(pole, e1)
    az = np.arctan2(p @ e2, p @ e1)
    return np.stack([rho * np.cos(az), rho * np.sin(az)], -1)


def _check_rays(flat: FlatMesh, dtheta: float):
    """Rays: straight at i·dtheta, flat lengths = 3D polyline lengths (1e-9 relative)."""
    assert len(flat.lines) == len(flat.info["ray_theta"])
    for line, theta in zip(flat.lines, flat.info["ray_theta"], strict=True):
        assert line[0] == 0
        assert np.isclose(theta / dtheta, round(theta / dtheta), atol=1e-9)
        xy = flat.xy[line]
        l2 = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        l3 = np.linalg.norm(np.diff(flat.xyz[line], axis=0), axis=1)
        np.testing.assert_allclose(l2.sum(), l3.sum(), rtol=1e-9)
        np.testing.assert_allclose(np.cumsum(l2), np.cumsum(l3), rtol=1e-9, atol=1e-15)
        ang = np.arctan2(xy[1:, 1], xy[1:, 0])
        d = np.angle(np.exp(1j * (ang - np.deg2rad(theta))))
        assert np.abs(d).max() < 1e-9


@pytest.mark.parametrize(
    ("which", "focus", "pole"),
    [
        ("lonlat", (0.0, 0.0), np.array([0.0, 0.0, 1.0])),
        ("colat", (0.0, 0.0), np.array([1.0, 0.0, 0.0])),
        ("colat", (0.0, 2.0), np.array([1.0, 0.0, 0.0])),  # same pole, other longitude
    ],
)
def test_hemisphere_is_azimuthal_equidistant(which, focus, pole, request):
    surf = request.getfixturevalue(f"hemisphere_{which}")
    flat = flatten_radial(surf, focus)
    assert np.isfinite(flat.xy).all()
    assert not flat.flipped().any()
    np.testing.assert_allclose(flat.info["focus_xyz"], pole, atol=1e-3)  # on the mesh
    ref = _azimuthal_equidistant(flat.xyz, pole)
    fit = _kabsch_2d(flat.xy, ref)
    err = np.linalg.norm(fit - ref, axis=1)
    assert err.max() < 3e-3  # discretization: points on the mesh, chords along rays
    assert np.sqrt((err**2).mean()) < 1e-3
    d = distortion(flat)
    assert abs(d.mean - np.pi**2 / 8) < 3e-3
    assert abs(d.max - np.pi / 2) < 1e-2
    # the whole hemisphere is covered (3D area 2π up to the chord error)
    assert abs(flat.areas_3d().sum() - 2 * np.pi) < 5e-3
    _check_rays(flat, 0.5)


def test_hemisphere_uv_are_the_surface_parameters(hemisphere_lonlat):
    flat = flatten_radial(hemisphere_lonlat, (0.3, -0.2), dtheta=2.0)
    exact = hemisphere_lonlat(flat.uv[:, 0], flat.uv[:, 1])
    # mesh points lie within the chord error (h²/8 of a unit sphere) of the surface
    assert np.linalg.norm(exact - flat.xyz, axis=1).max() < 1e-3
    assert np.linalg.norm(flat.xyz - flat.info["focus_xyz"], axis=1).max() > 1.0


@pytest.mark.parametrize("focus", [(0.4, 0.7), (0.0, 0.5), (0.0, 0.0), (2.0, 1.0)])
def test_plane_is_isometric(focus):
    # a sheared, non-uniform parameterization of a tilted plane
    a, b = np.array([0.2, 1.0, 0.1]), np.array([0.5, 0.3, 1.0])

    def plane(u, v):
        u, v = np.broadcast_arrays(u, v)
        return (u + 0.1 * u**2)[..., None] * a + (v + 0.2 * u * v)[..., None] * b

    surf = ParametricSurface(plane, (0.0, 2.0), (0.0, 1.0))
    flat = flatten_radial(surf, focus, dtheta=1.0)
    d = distortion(flat)
    np.testing.assert_allclose(d.per_face, 1.0, atol=1e-7)
    assert not flat.flipped().any()
    # pairwise flat distances are the 3D distances (an isometry of the whole plane)
    rng = np.random.default_rng(0)
    i, j = rng.integers(0, flat.n_vertices, (2, 500))
    np.testing.assert_allclose(
        np.linalg.norm(flat.xy[i] - flat.xy[j], axis=1),
        np.linalg.norm(flat.xyz[i] - flat.xyz[j], axis=1),
        atol=1e-9,
    )
    _check_rays(flat, 1.0)
    if focus[0] == 0.0:  # on the boundary: rays pointing out of the surface are empty
        assert flat.info["n_empty_rays"] > 0


def test_cylinder_ray_lengths_match_the_ellipse():
    radius = 2.0

    def cyl(u, v):
        u, v = np.broadcast_arrays(u, v)
        return np.stack([u, radius * np.sin(v), radius * np.cos(v)], -1)

    surf = ParametricSurface(cyl, (-1.5, 1.5), (-1.0, 1.0))
    flat = flatten_radial(surf, (0.0, 0.0), dtheta=3.0)
    _check_rays(flat, 3.0)
    # focus (0, 0, R), N0 = x; V_a = P_u = z. The plane at θ holds (z, y) ∝ (cos θ, sin θ):
    # the curve is z = s cos θ, y = s sin θ, x = sqrt(R² - s² sin² θ)
    for line, theta in zip(flat.lines[::4], flat.info["ray_theta"][::4], strict=True):
        th = np.deg2rad(theta)
        p = flat.xyz[line]
        s_par = p[:, 0] * np.cos(th) + p[:, 1] * np.sin(th)
        off_plane = -p[:, 0] * np.sin(th) + p[:, 1] * np.cos(th)
        assert np.abs(off_plane).max() < 1e-12
        end = s_par[-1]

        def speed(s, th=th):
            x = np.sqrt(radius**2 - (s * np.sin(th)) ** 2)
            return np.sqrt(1.0 + (s * np.sin(th) ** 2 / x) ** 2)

        arc = quad(speed, 0.0, end)[0]
        r_end = np.linalg.norm(flat.xy[line[-1]])
        assert abs(r_end - arc) < 2e-4 * max(arc, 1.0)
    assert not flat.flipped().any()


def test_flattener_is_reusable_and_matches_the_function(hemisphere_lonlat):
    fl = RadialFlattener(hemisphere_lonlat, (0.1, 0.1))
    a = fl((0.2, 0.1), dtheta=5.0)
    b = flatten_radial(hemisphere_lonlat, (0.2, 0.1), dtheta=5.0, steps=(0.1, 0.1))
    np.testing.assert_array_equal(a.xy, b.xy)
    np.testing.assert_array_equal(a.faces, b.faces)
    c = fl((-0.4, 0.3), dtheta=5.0)
    assert c.n_vertices > 0 and not np.array_equal(c.xyz[0], a.xyz[0])


def test_reference_angle_and_vector_rotate_the_rays(hemisphere_lonlat):
    base = flatten_radial(hemisphere_lonlat, (0.2, 0.1), dtheta=5.0, steps=(0.1, 0.1))
    rot = flatten_radial(
        hemisphere_lonlat, (0.2, 0.1), dtheta=5.0, reference=30.0, steps=(0.1, 0.1)
    )
    # ray θ of the rotated frame is ray θ + 30° of the default one: same 3D curve
    i_rot = int(np.flatnonzero(np.isclose(rot.info["ray_theta"], 0.0))[0])
    i_base = int(np.flatnonzero(np.isclose(base.info["ray_theta"], 30.0))[0])
    np.testing.assert_allclose(rot.xyz[rot.lines[i_rot]], base.xyz[base.lines[i_base]], atol=1e-9)
    vec = flatten_radial(
        hemisphere_lonlat,
        (0.2, 0.1),
        dtheta=5.0,
        reference=rot.info["reference"] + 0.3 * rot.normal,  # normal part is ignored
        steps=(0.1, 0.1),
    )
    np.testing.assert_allclose(vec.info["reference"], rot.info["reference"], atol=1e-12)
    with pytest.raises(ValueError, match="parallel"):
        flatten_radial(hemisphere_lonlat, (0.2, 0.1), reference=base.normal, steps=(0.1, 0.1))


def test_curve_leaving_the_half_plane_is_cut():
    # a cylinder over a shrinking spiral: curves across it curl back over the normal line
    # at the focus, into the opposite half-plane
    def snail(u, v):
        u, v = np.broadcast_arrays(u, v)
        rho = 1.0 - 0.15 * v
        return np.stack([u, rho * np.sin(v), rho * np.cos(v)], -1)

    surf = ParametricSurface(snail, (-1.0, 1.0), (0.0, 4.5))
    flat = flatten_radial(surf, (0.0, 0.3), dtheta=2.0, steps=(0.05, 0.02))
    assert (flat.info["ray_stop"] == rk.STOP_HALF_PLANE).any()
    va, f0 = flat.info["reference"], flat.info["focus_xyz"]
    vb = flat.info["tangent_b"]
    for line, theta in zip(flat.lines, flat.info["ray_theta"], strict=True):
        th = np.deg2rad(theta)
        vt = np.cos(th) * va + np.sin(th) * vb
        assert ((flat.xyz[line] - f0) @ vt).min() > -1e-12
    assert np.isfinite(distortion(flat).mean)


def test_corner_focus_and_tiny_and_coarse_surfaces():
    def plane(u, v):
        u, v = np.broadcast_arrays(u, v)
        return np.stack([0 * u, u, v], -1)

    tiny = ParametricSurface(lambda u, v: 1e-6 * plane(u, v), (0.0, 1.0), (0.0, 1.0))
    flat = flatten_radial(tiny, (0.5, 0.5), dtheta=4.0)
    np.testing.assert_allclose(distortion(flat).per_face, 1.0, atol=1e-6)
    corner = flatten_radial(ParametricSurface(plane, (0, 1), (0, 1)), (1.0, 1.0), dtheta=2.0)
    assert corner.info["n_empty_rays"] >= 130  # only a quarter of the rays enter
    assert np.isfinite(corner.xy).all() and not corner.flipped().any()
    # steps coarser than the surface: a 2 × 2 vertex grid still flattens
    coarse = flatten_radial(ParametricSurface(plane, (0, 1), (0, 1)), (0.3, 0.6), steps=(5, 5))
    np.testing.assert_allclose(distortion(coarse).per_face, 1.0, atol=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"focus": (0.5,)}, "focus"),
        ({"focus": (np.nan, 0.1)}, "focus"),
        ({"focus": (5.0, 0.1)}, "range"),
        ({"focus": (0.1, 0.1), "dtheta": 0.0}, "dtheta"),
        ({"focus": (0.1, 0.1), "dtheta": 90.0}, "dtheta"),
        ({"focus": (0.1, 0.1), "steps": (0.1,)}, "steps"),
        ({"focus": (0.1, 0.1), "reference": [1.0, 2.0]}, "reference"),
    ],
)
def test_bad_arguments(hemisphere_lonlat, kwargs, match):
    with pytest.raises(ValueError, match=match):
        flatten_radial(hemisphere_lonlat, **kwargs)


def test_not_a_surface():
    with pytest.raises(ValueError, match="Surface"):
        flatten_radial(object(), (0.0, 0.0))


def test_coarse_steps_fit_the_budget(hemisphere_lonlat):
    generous = coarse_steps(hemisphere_lonlat, 1e6)
    assert generous.dtheta == 0.5 and generous.steps == generous.full_steps
    overhead = 1e3 * measured_cost()[0]  # per-call part: no resolution goes below it
    tight_budget = overhead + 0.2 * (generous.full_predicted_ms - overhead)
    tight = coarse_steps(hemisphere_lonlat, tight_budget)
    assert 0.5 < tight.dtheta <= 6.0
    assert tight.predicted_ms <= tight_budget * (1 + 1e-9)
    tighter = coarse_steps(
        hemisphere_lonlat, overhead + 0.02 * (generous.full_predicted_ms - overhead)
    )
    assert tighter.dtheta == 6.0
    assert tighter.steps[0] >= tight.steps[0] and tighter.steps[1] >= tight.steps[1]
    # the coarse resolution flattens fine
    flat = flatten_radial(
        hemisphere_lonlat, (0.0, 0.0), dtheta=tighter.dtheta, steps=tighter.steps
    )
    assert abs(distortion(flat).mean - np.pi**2 / 8) < 0.05
    with pytest.raises(ValueError, match="budget_ms"):
        coarse_steps(hemisphere_lonlat, -1.0)
