"""Curve flattening (methods §4.1) against analytic sphere and cylinder geometry."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from napari_curved_sections.flatten import flatten_curve


def _great_circle(axis_a, axis_b, t):
    a = np.asarray(axis_a, float)
    a /= np.linalg.norm(a)
    b = np.asarray(axis_b, float)
    b = b - np.dot(b, a) * a
    b /= np.linalg.norm(b)
    return np.cos(t)[:, None] * a + np.sin(t)[:, None] * b


def _seg_lengths(p):
    return np.linalg.norm(np.diff(p, axis=0), axis=1)


vec = st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1)


@given(
    a=vec,
    b=vec,
    steps=st.lists(st.floats(1e-3, 0.3), min_size=2, max_size=40),
    radius=st.floats(1e-3, 1e3),
)
def test_geodesic_maps_to_a_straight_line_with_its_lengths(a, b, steps, radius):
    if abs(np.dot(a, b)) / (np.linalg.norm(a) * np.linalg.norm(b)) > 0.99:
        return
    t = np.concatenate([[0.0], np.cumsum(steps)])
    unit = _great_circle(a, b, t)
    pts = radius * unit
    flat = flatten_curve(pts, unit)  # on a sphere the normal is the radial direction
    np.testing.assert_allclose(_seg_lengths(flat), _seg_lengths(pts), rtol=1e-12)
    # collinear, in order: every point on the first segment's ray at its arc length
    d = flat[1] - flat[0]
    d /= np.linalg.norm(d)
    s = np.concatenate([[0.0], np.cumsum(_seg_lengths(pts))])
    np.testing.assert_allclose(flat, s[:, None] * d, atol=1e-10 * radius * (1 + s[-1] / radius))


@pytest.mark.parametrize("lat", [0.2, 0.6, 1.1])
def test_latitude_circle_keeps_geodesic_curvature_tan_phi(lat):
    # a parallel of latitude φ on the unit sphere has geodesic curvature tan φ: it
    # flattens to an arc of a circle of radius cot φ
    lam = np.linspace(-1.2, 1.2, 801)
    pts = np.stack(
        [np.full_like(lam, np.sin(lat)), np.cos(lat) * np.sin(lam), np.cos(lat) * np.cos(lam)], 1
    )
    flat = flatten_curve(pts, pts, start=(3.0, -2.0), direction=(0.0, 1.0))
    np.testing.assert_allclose(flat[0], [3.0, -2.0])
    # fit a circle (algebraic least squares), independent of the kernel
    x, y = flat[:, 0], flat[:, 1]
    m = np.stack([x, y, np.ones_like(x)], 1)
    cx, cy, c = np.linalg.lstsq(m, x**2 + y**2, rcond=None)[0]
    r = np.sqrt(c + (cx / 2) ** 2 + (cy / 2) ** 2)
    # polyline (chord) vs circle: relative error O(h²)
    assert r == pytest.approx(1 / np.tan(lat), rel=1e-5)
    np.testing.assert_allclose(np.hypot(x - cx / 2, y - cy / 2), r, rtol=1e-5)
    np.testing.assert_allclose(_seg_lengths(flat), _seg_lengths(pts), rtol=1e-12)


def test_turning_sign_follows_the_normal():
    lat = 0.5
    lam = np.linspace(0, 1, 50)
    pts = np.stack(
        [np.full_like(lam, np.sin(lat)), np.cos(lat) * np.sin(lam), np.cos(lat) * np.cos(lam)], 1
    )
    up = flatten_curve(pts, pts)
    down = flatten_curve(pts, -pts)
    # flipping the normal mirrors the flat curve
    np.testing.assert_allclose(up[:, 1], -down[:, 1], atol=1e-12)
    assert abs(up[-1, 1]) > 1e-2


def test_helix_on_cylinder_is_a_geodesic():
    t = np.linspace(0, 4 * np.pi, 400)
    pts = np.stack([0.3 * t, 2 * np.sin(t), 2 * np.cos(t)], 1)
    normals = np.stack([0 * t, np.sin(t), np.cos(t)], 1)
    flat = flatten_curve(pts, normals)
    # straight to discretization error (the sampled helix is a chord polyline)
    assert np.abs(flat[:, 1]).max() < 1e-9 * _seg_lengths(pts).sum()


def test_duplicate_samples_and_single_point():
    pts = np.array([[0, 0, 0], [0, 0, 1.0], [0, 0, 1.0], [0, 0, 2.0]])
    n = np.tile([1.0, 0, 0], (4, 1))
    flat = flatten_curve(pts, n)
    assert np.isfinite(flat).all()
    np.testing.assert_allclose(flat[:, 0], [0, 1, 1, 2])
    assert flatten_curve(pts[:1], n[:1]).shape == (1, 2)


@pytest.mark.parametrize(
    "points, normals, kw, match",
    [
        (np.zeros((3, 2)), np.ones((3, 3)), {}, "shape"),
        (np.zeros((3, 3)), np.ones((2, 3)), {}, "one normal per sample"),
        (np.zeros((3, 3)), np.zeros((3, 3)), {}, "normals\\[0\\] is zero"),
        (np.full((3, 3), np.nan), np.ones((3, 3)), {}, "non-finite"),
        (np.zeros((3, 3)), np.ones((3, 3)), {"direction": (0, 0)}, "non-zero"),
        (np.zeros((3, 3)), np.ones((3, 3)), {"start": (0, np.inf)}, "finite"),
    ],
)
def test_bad_input(points, normals, kw, match):
    with pytest.raises(ValueError, match=match):
        flatten_curve(points, normals, **kw)
