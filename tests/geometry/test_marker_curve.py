import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.interpolate import CubicSpline

from napari_curved_sections import MarkerCurve

coords = st.floats(-100, 100, allow_nan=False, allow_infinity=False)


@st.composite
def control_points(draw, min_n=2, max_n=9):
    n = draw(st.integers(min_n, max_n))
    pts = draw(arrays(np.float64, (n, 3), elements=coords))
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assume(chords.min() > 1e-3)
    return pts


@given(control_points())
def test_spline_is_scipy_natural_chord_spline(pts):
    curve = MarkerCurve(pts)
    knots = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    ref = CubicSpline(knots, pts, bc_type="natural")
    np.testing.assert_allclose(curve.knots, knots, rtol=1e-12, atol=1e-12)
    t = np.linspace(0, 1, 57)
    scale = max(np.abs(pts).max(), 1.0)
    np.testing.assert_allclose(curve(t), ref(t * knots[-1]), atol=1e-9 * scale)
    np.testing.assert_allclose(
        curve.derivative(t, 1), ref(t * knots[-1], 1) * knots[-1], atol=1e-8 * scale * knots[-1]
    )


@given(control_points())
def test_passes_through_every_control_point(pts):
    curve = MarkerCurve(pts)
    scale = max(np.abs(pts).max(), 1.0)
    np.testing.assert_allclose(curve(curve.knots / curve.knots[-1]), pts, atol=1e-9 * scale)


@given(control_points(min_n=3), st.floats(0.05, 0.95))
def test_derivatives_match_finite_differences(pts, t):
    curve = MarkerCurve(pts)
    h = 1e-5
    fd1 = (curve(t + h) - curve(t - h)) / (2 * h)
    fd2 = (curve(t + h) - 2 * curve(t) + curve(t - h)) / h**2
    d1, d2 = curve.derivative(t, 1), curve.derivative(t, 2)
    np.testing.assert_allclose(fd1, d1, atol=1e-5 * (1 + np.abs(d1).max()))
    # a knot within h breaks the stencil (C² only): accept either side's value there
    if np.min(np.abs(curve.knots / curve.knots[-1] - t)) > 2 * h:
        np.testing.assert_allclose(fd2, d2, atol=1e-3 * (1 + np.abs(d2).max()))


@given(control_points())
def test_length_is_integral_of_speed(pts):
    curve = MarkerCurve(pts)
    # independent reference: a very fine polyline (exact in the limit, cusps included)
    s = np.linspace(0, curve.knots[-1], 400_001)
    ref = np.linalg.norm(
        np.diff(CubicSpline(curve.knots, pts, bc_type="natural")(s), axis=0), axis=1
    ).sum()
    assert curve.length == pytest.approx(ref, rel=1e-7)
    # and never shorter than the control polygon
    assert curve.length >= curve.knots[-1] * (1 - 1e-12)


def test_two_points_give_a_segment():
    c = MarkerCurve([[0, 0, 0], [3, 4, 0]])
    np.testing.assert_allclose(c(0.5), [1.5, 2.0, 0.0])
    assert c.length == pytest.approx(5.0)
    np.testing.assert_allclose(c.derivative(0.3, 2), 0.0, atol=1e-12)


def test_any_shape_of_t():
    c = MarkerCurve([[0, 0, 0], [1, 2, 0], [2, 0, 1]])
    assert c(np.zeros((4, 5))).shape == (4, 5, 3)
    assert c(0.2).shape == (3,)


@given(control_points(min_n=3), st.floats(0.01, 2.0))
def test_polyline_heights_below_tolerance(pts, tol):
    curve = MarkerCurve(pts)
    t, p = curve.polyline(tol)
    assert t[0] == 0 and t[-1] == 1 and np.all(np.diff(t) > 0)
    np.testing.assert_allclose(p, curve(t))
    a, m, b = p[:-2], p[1:-1], p[2:]
    base = np.linalg.norm(b - a, axis=1)
    h = np.linalg.norm(np.cross(m - a, b - a), axis=1) / np.maximum(base, 1e-300)
    assert np.all(h[base > 0] < tol)
    # control points are kept
    assert np.isin(np.round(curve.knots / curve.knots[-1], 12), np.round(t, 12)).all()


def test_polyline_of_circle_is_no_finer_than_needed():
    ang = np.linspace(0, np.pi, 9)
    r = 50.0
    c = MarkerCurve(np.stack([0 * ang, r * np.sin(ang), r * np.cos(ang)], 1))
    _t, p = c.polyline(0.5)
    # sagitta of a chord 2s on radius r is s²/(2r): the step must be near sqrt(2 r h)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    assert seg.max() < 2 * np.sqrt(2 * r * 0.5) * 1.01
    assert seg.mean() > 0.5 * np.sqrt(2 * r * 0.5)


@pytest.mark.parametrize(
    ("points", "match"),
    [
        ([[0, 0, 0]], "at least 2"),
        ([], "shape"),
        ([[0, 0], [1, 1]], "shape"),
        ([[0, 0, 0], [np.nan, 1, 1]], "non-finite"),
        ([[0, 0, 0], [np.inf, 1, 1]], "non-finite"),
        ([[0, 0, 0], [1, 1, 1], [1, 1, 1]], "coincide"),
        ("abc", "numeric"),
    ],
)
def test_bad_points_raise_clear_errors(points, match):
    with pytest.raises(ValueError, match=match):
        MarkerCurve(points)


def test_duplicates_can_be_merged_with_a_warning():
    with pytest.warns(UserWarning, match="merged 1"):
        c = MarkerCurve([[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 1, 0]], merge_duplicates=True)
    assert len(c) == 3
    assert np.isfinite(c(np.linspace(0, 1, 11))).all()


def test_parameter_outside_range_raises():
    c = MarkerCurve([[0, 0, 0], [1, 0, 0]])
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        c(1.5)
    with pytest.raises(ValueError, match="nu"):
        c.derivative(0.5, nu=3)
    with pytest.raises(ValueError, match="max_height"):
        c.polyline(0)


def test_reversed_is_same_curve_backwards():
    pts = np.array([[0, 0, 0], [1, 3, 0], [4, 2, 1], [6, 6, 2]], float)
    c = MarkerCurve(pts)
    t = np.linspace(0, 1, 31)
    np.testing.assert_allclose(c.reversed()(t), c(1 - t), atol=1e-12)
