"""Parallel planes flattening (methods §4.2) against analytic projections and root finding."""

import numpy as np
import pytest
from _flatten_surfaces import HALF_PI, coons, height_field, hemisphere, kabsch_residual
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from napari_curved_sections import (
    ParametricSurface,
    SurfaceSamples,
    distortion,
    flatten_parallel,
    optimal_plane,
)

POLE = np.array([1.0, 0.0, 0.0])  # world z


def _sinusoidal(flat):
    lam, phi = flat.uv.T
    return np.stack([lam * np.cos(phi), phi], 1)


@pytest.fixture(scope="module")
def hemi():
    s = hemisphere()
    return {
        n: flatten_parallel(s, (0.0, 0.0), normal=POLE, steps=(np.pi / n,) * 2) for n in (50, 100)
    }


def test_hemisphere_is_the_sinusoidal_projection(hemi):
    res = {}
    for n, flat in hemi.items():
        assert flat.info["reference"] == "u"  # the central meridian λ = 0
        np.testing.assert_allclose(flat.uv[flat.reference, 0], 0.0, atol=1e-15)
        res[n], det = kabsch_residual(flat.xy, _sinusoidal(flat))
        assert det > 0  # a rigid motion, no mirror
    assert res[100] < 2e-4
    assert res[50] / res[100] > 3.5  # second-order convergence (chord vs arc)


def test_hemisphere_mean_distortion_is_the_exact_sinusoidal_figure(hemi):
    d = distortion(hemi[100])
    assert d.mean == pytest.approx(1.2290, abs=3e-3)
    assert d.n_invalid == 0
    assert not hemi[100].flipped().any()


def _check_lines(flat, tol=1e-9):
    for line in [*flat.lines, flat.reference]:
        l3 = np.linalg.norm(np.diff(flat.xyz[line], axis=0), axis=1)
        l2 = np.linalg.norm(np.diff(flat.xy[line], axis=0), axis=1)
        np.testing.assert_allclose(l2, l3, rtol=tol, atol=tol * l3.max())


def test_lengths_along_every_line_are_the_3d_polyline_lengths(hemi):
    surf = coons()
    for flat in (hemi[50], flatten_parallel(surf, (0.4, 1.3), normal=(0.3, 0.2, 1.0))):
        _check_lines(flat)
        # sections are straight, parallel lines in the flat plane, and planar in 3D
        for line in flat.lines:
            d = np.diff(flat.xy[line], axis=0)
            np.testing.assert_allclose(d[:, 0], 0.0, atol=1e-9 * np.abs(d).max())
            assert (d[:, 1] > 0).all()
            off = (flat.xyz[line] - flat.xyz[line[0]]) @ flat.normal
            assert np.abs(off).max() < 1e-9 * np.ptp(flat.xyz, axis=0).max()


def test_crossing_angle_at_the_focus_is_preserved():
    surf = coons()
    focus = (0.45, 1.4)
    n_p = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    flat = flatten_parallel(surf, focus, normal=n_p, steps=(1 / 300, 3 / 300))
    # 3D: analytic tangents of the reference isocurve and of the plane section
    pu, pv = (np.asarray(d) for d in surf.derivatives(*focus)[:2])
    n0 = np.cross(pu, pv) / np.linalg.norm(np.cross(pu, pv))
    t_ref = pv if flat.info["reference"] == "u" else pu
    t_sec = np.cross(n_p, n0)
    cos3 = abs(np.dot(t_ref, t_sec)) / (np.linalg.norm(t_ref) * np.linalg.norm(t_sec))
    # flat: the reference's central chord at the focus and the line through the focus
    k = int(np.flatnonzero(np.all(np.isclose(flat.uv[flat.reference], focus), axis=1))[0])
    r2 = flat.xy[flat.reference[k + 1]] - flat.xy[flat.reference[k - 1]]
    line = next(li for li in flat.lines if flat.reference[k] in li)
    l2 = flat.xy[line[-1]] - flat.xy[line[0]]
    cos2 = abs(np.dot(r2, l2)) / (np.linalg.norm(r2) * np.linalg.norm(l2))
    assert np.degrees(np.arccos(cos2)) == pytest.approx(np.degrees(np.arccos(cos3)), abs=0.05)
    assert flat.info["crossing_angle"] == pytest.approx(np.degrees(np.arccos(cos3)), abs=0.05) or (
        180 - flat.info["crossing_angle"] == pytest.approx(np.degrees(np.arccos(cos3)), abs=0.05)
    )
    assert np.allclose(flat.xy[flat.reference[k]], 0.0)


def test_cached_samples_give_the_same_mesh_and_exact_focus_lines():
    surf = coons()
    steps = (0.02, 0.06)
    samples = SurfaceSamples(surf, steps)
    for focus in [(0.5, 1.5), (0.433, 1.377), (0.0, 0.0), (1.0, 2.99)]:
        a = flatten_parallel(samples, focus, normal=(0, 0.3, 1.0))
        b = flatten_parallel(surf, focus, normal=(0, 0.3, 1.0), steps=steps)
        np.testing.assert_array_equal(a.xy, b.xy)
        np.testing.assert_array_equal(a.faces, b.faces)
        ref = a.reference
        np.testing.assert_allclose(a.xyz[ref], surf(a.uv[ref, 0], a.uv[ref, 1]), atol=1e-10)
        assert a.focus == pytest.approx(focus)


def test_angle_rotates_the_lines():
    surf = coons()
    samples = SurfaceSamples(surf, (0.02, 0.06))
    focus = (0.5, 1.5)
    n0 = surf.normal(*focus)
    base = np.cross(n0, [0.0, 1.0, 0.0])  # ⟂ n0, so rotating about n0 rotates the line
    angles = [
        flatten_parallel(samples, focus, normal=base, angle=a).info["crossing_angle"]
        for a in (0, 10, 20)
    ]
    np.testing.assert_allclose(np.abs(np.diff(angles)), 10.0, atol=1e-6)
    plane = optimal_plane(samples, objective="curvedness")
    flat = flatten_parallel(samples, focus, normal=plane, angle=30.0)
    expect = np.cos(np.pi / 6) * plane.eigenvectors[0] + np.sin(np.pi / 6) * plane.eigenvectors[1]
    np.testing.assert_allclose(flat.normal, expect, atol=1e-12)
    # the default plane is the measured one at this focus, turned by φ about u_3
    measured = optimal_plane(samples, focus=focus)
    default = flatten_parallel(samples, focus, angle=30.0)
    u3, n = measured.eigenvectors[2], measured.normal
    turned = np.cos(np.pi / 6) * n + np.sin(np.pi / 6) * np.cross(u3, n)
    turned += (1 - np.cos(np.pi / 6)) * np.dot(u3, n) * u3
    np.testing.assert_allclose(default.normal, turned, atol=1e-12)
    assert np.dot(default.normal, u3) == pytest.approx(np.dot(n, u3), abs=1e-12)


def test_fold_keeps_the_branch_connected_to_the_reference():
    # z = v + a u² sin(3πv): the isocurves u = const fold in z for u ≳ 0.73, so a plane
    # z = c cuts them up to three times; x = v/2 keeps the surface a graph (no 3D fold)
    a = 0.2
    surf = ParametricSurface(
        lambda u, v: np.stack(
            np.broadcast_arrays(v + a * u**2 * np.sin(3 * np.pi * v), u, 0.5 * v), -1
        ),
        (0.0, 1.0),
        (0.0, 1.0),
    )
    flat = flatten_parallel(surf, (0.0, 0.5), normal=POLE, steps=(1 / 60, 1 / 400))
    assert flat.info["reference"] == "u"
    assert np.isfinite(flat.xy).all()
    _check_lines(flat)
    u_grid = np.unique(flat.uv[:, 0])
    vv = np.linspace(0, 1, 4001)
    multiple = 0
    # (not the first and last planes: z(u, 0) = 0 and z(u, 1) = 1 identically, so there the
    # section runs along the domain boundary and bifurcates where the fold begins)
    for line in flat.lines[1:-1:8]:
        c = flat.xyz[line[0], 0]
        # independent: follow the root nearest the previous one, u step by u step
        prev, ref_v = c, []
        for u in u_grid:
            g = vv + a * u**2 * np.sin(3 * np.pi * vv) - c
            roots = [
                brentq(
                    lambda v, u=u, c=c: v + a * u**2 * np.sin(3 * np.pi * v) - c, vv[i], vv[i + 1]
                )
                for i in np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0)
            ] + list(vv[g == 0])
            if not roots:
                break
            best = min(roots, key=lambda r: abs(r - prev))
            if abs(best - prev) > 0.05:  # the branch turned back: a jump to another one
                break
            multiple += len(roots) > 1
            ref_v.append(best)
            prev = best
        ours = flat.uv[line]
        n = min(len(ours), len(ref_v))
        assert abs(len(ours) - len(ref_v)) <= 2
        np.testing.assert_allclose(ours[:n, 1], ref_v[:n], atol=2e-4)
        np.testing.assert_allclose(ours[:n, 0], u_grid[:n], atol=1e-12)
    assert multiple > 0  # the case "plane cuts one curve several times" was exercised


def test_plane_tangent_at_the_focus_is_an_error():
    s = hemisphere()
    with pytest.raises(ValueError, match="tangent"):
        flatten_parallel(s, (0.0, 0.0), normal=s.normal(0.0, 0.0))
    with pytest.raises(ValueError, match="tangent"):  # the pole: the polar planes touch it
        flatten_parallel(s, (0.3, HALF_PI), normal=POLE)
    plane = height_field(lambda x, y: 0 * x, (0, 10), (0, 10))
    with pytest.raises(ValueError, match="contains the reference"):
        flatten_parallel(plane, (5, 5), normal=(0, 0, 1.0), reference="u")


def test_nearly_tangent_planes_away_from_the_focus():
    bump = height_field(lambda x, y: 20 * np.exp(-(x**2 + y**2) / 400), (-40, 40), (-40, 40))
    flat = flatten_parallel(bump, (15.0, 5.0), normal=POLE)  # horizontal planes
    assert np.isfinite(flat.xy).all() and flat.n_faces > 0
    _check_lines(flat)
    for line in flat.lines:
        assert np.ptp(flat.xyz[line, 0]) < 1e-9 * 40
    assert flat.info["n_flipped"] == int(flat.flipped().sum())
    with pytest.raises(ValueError, match="tangent"):
        flatten_parallel(bump, (0.0, 0.0), normal=POLE)


@pytest.mark.parametrize("focus", [(-HALF_PI, 0.0), (HALF_PI, -0.4), (-HALF_PI, -HALF_PI + 0.2)])
def test_focus_on_the_boundary(focus):
    s = hemisphere()
    flat = flatten_parallel(s, focus, normal=POLE, steps=(np.pi / 60,) * 2)
    _check_lines(flat)
    lam, phi = flat.uv.T
    ana = np.stack([(lam - focus[0]) * np.cos(phi), phi], 1)
    assert kabsch_residual(flat.xy, ana)[0] < 2e-3
    assert np.isfinite(distortion(flat).mean)


def test_tiny_surface_and_coarse_steps():
    big = flatten_parallel(hemisphere(), (0.1, 0.2), normal=POLE, steps=(np.pi / 40,) * 2)
    tiny = flatten_parallel(hemisphere(1e-6), (0.1, 0.2), normal=POLE, steps=(np.pi / 40,) * 2)
    np.testing.assert_allclose(tiny.xy, 1e-6 * big.xy, rtol=1e-9, atol=1e-18)
    assert distortion(tiny).mean == pytest.approx(distortion(big).mean, rel=1e-9)
    coarse = flatten_parallel(hemisphere(), (0.1, 0.2), normal=POLE, steps=(10.0, 10.0))
    assert coarse.n_faces >= 2 and np.isfinite(coarse.xy).all()


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"focus": (3.0, 0.0)}, "focus u"),
        ({"focus": (0.0, np.nan)}, "focus v"),
        ({"focus": (0.0,)}, "shape"),
        ({"focus": "ab"}, "focus"),
        ({"normal": (0, 0, 0)}, "zero vector"),
        ({"normal": (np.nan, 0, 1)}, "finite 3-vector"),
        ({"normal": (1, 0)}, "3-vector"),
        ({"angle": np.inf}, "angle"),
        ({"reference": "w"}, "reference"),
        ({"steps": (0.0, 1.0)}, "steps"),
    ],
)
def test_bad_input(kw, match):
    args = {"focus": (0.0, 0.0), "normal": POLE, **kw}
    with pytest.raises(ValueError, match=match):
        flatten_parallel(hemisphere(), args.pop("focus"), **args)
    samples = SurfaceSamples(hemisphere(), (0.2, 0.2))
    with pytest.raises(ValueError, match="SurfaceSamples"):
        flatten_parallel(samples, (0, 0), normal=POLE, steps=(0.1, 0.1))


_unit = st.floats(-1, 1, allow_nan=False)


@settings(max_examples=30)
@given(
    n=st.tuples(_unit, _unit, _unit).filter(lambda v: np.linalg.norm(v) > 0.1),
    fu=st.floats(0, 1),
    fv=st.floats(0, 1),
    angle=st.floats(-180, 180),
)
def test_any_plane_and_focus_gives_a_valid_mesh_or_a_clear_error(n, fu, fv, angle):
    surf = _COONS
    focus = (fu, 3 * fv)
    try:
        flat = flatten_parallel(_COONS_SAMPLES, focus, normal=n, angle=angle)
    except ValueError as exc:
        assert "tangent" in str(exc) or "contains the reference" in str(exc)
        return
    assert np.isfinite(flat.xy).all() and np.isfinite(flat.xyz).all()
    _check_lines(flat)
    for line in flat.lines[::5]:
        off = (flat.xyz[line] - flat.xyz[line[0]]) @ flat.normal
        assert np.abs(off).max() < 1e-9 * 100
    ref = flat.reference
    np.testing.assert_allclose(flat.xyz[ref], surf(flat.uv[ref, 0], flat.uv[ref, 1]), atol=1e-9)
    assert flat.info["n_flipped"] == int(flat.flipped().sum())


_COONS = coons()
_COONS_SAMPLES = SurfaceSamples(_COONS, (0.05, 0.15))
