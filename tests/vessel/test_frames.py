"""Rotation-minimizing frames: against a dense double-reflection reference, the helix
torsion integral, and invariants (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from _vessel_refs import arc_of_t, helix, t_of_arc
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import cumulative_trapezoid

from napari_curved_sections import MarkerCurve
from napari_curved_sections.vessel import rotation_minimizing_frames


def _dense_reference(curve, n, r0):
    """Plain-loop double reflection (Wang et al. 2008) on ``n`` samples uniform in ``t``."""
    t = np.linspace(0.0, 1.0, n)
    x = curve(t)
    d = curve.derivative(t)
    tan = d / np.linalg.norm(d, axis=1, keepdims=True)
    r = np.empty_like(x)
    r[0] = r0
    for i in range(n - 1):
        v1 = x[i + 1] - x[i]
        c1 = v1 @ v1
        rl = r[i] - (2 / c1) * (v1 @ r[i]) * v1
        tl = tan[i] - (2 / c1) * (v1 @ tan[i]) * v1
        v2 = tan[i + 1] - tl
        c2 = v2 @ v2
        r[i + 1] = rl - (2 / c2) * (v2 @ rl) * v2 if c2 > 1e-30 else rl
    s = cumulative_trapezoid(np.linalg.norm(d, axis=1), t, initial=0.0)
    return s, tan, r


WIGGLY = [[0, 0, 0], [4, 3, 1], [5, 8, -3], [9, 9, 2], [12, 5, 6], [16, 6, 4]]


def test_frames_match_a_dense_double_reflection_reference():
    curve = MarkerCurve(WIGGLY)
    up = np.array([0.0, 1.0, 0.0])
    t0 = curve.derivative(np.array([0.0]))[0]
    t0 /= np.linalg.norm(t0)
    r0 = up - (up @ t0) * t0
    r0 /= np.linalg.norm(r0)
    s_ref, t_ref, n_ref = _dense_reference(curve, 200_001, r0)
    pick = np.linspace(0, len(s_ref) - 1, 41).astype(int)
    # the trapezoid arc length is second order: re-integrate the picked ones exactly
    s = np.array([arc_of_t(curve, t) for t in np.linspace(0, 1, len(s_ref))[pick]])
    T, N, B = rotation_minimizing_frames(curve, s)
    np.testing.assert_allclose(T, t_ref[pick], atol=1e-7)
    np.testing.assert_allclose(N, n_ref[pick], atol=2e-6)
    np.testing.assert_allclose(B, np.cross(t_ref[pick], n_ref[pick]), atol=2e-6)


@pytest.mark.parametrize(("a", "c"), [(5.0, 2.0), (3.0, -1.5)])
def test_helix_normal_turns_against_frenet_by_the_torsion_integral(a, c):
    """On a helix ``N = cos ψ N_f + sin ψ B_f`` with ``ψ(s) = ψ(0) − τ s``, ``τ = c/(a²+c²)``."""
    theta = np.linspace(-np.pi, 5 * np.pi, 241)
    curve = MarkerCurve(helix(a, c, theta))
    speed = np.hypot(a, c)
    # away from the natural spline's ends (zero curvature there, unlike the helix), where
    # the spline's arc length matches the helix's: θ in [0, 4π]
    s = np.pi * speed + np.linspace(0.0, 4 * np.pi * speed, 30)
    _, N, _ = rotation_minimizing_frames(curve, s)
    th = s / speed - np.pi  # exact helix parameter at arc length s
    nf = np.stack([np.zeros_like(th), -np.sin(th), -np.cos(th)], axis=-1)  # towards the axis
    tf = np.stack([np.full_like(th, c), a * np.cos(th), -a * np.sin(th)], axis=-1) / speed
    bf = np.cross(tf, nf)
    psi = np.unwrap(np.arctan2(np.einsum("ij,ij->i", N, bf), np.einsum("ij,ij->i", N, nf)))
    # torsion (d1 × d2)·d3 / |d1 × d2|² of the exact helix at θ = 0 (constant along it;
    # |τ| = |c| / (a² + c²), its sign set by the handedness of the (z, y, x) triple)
    d1, d2, d3 = np.array([c, a, 0.0]), np.array([0.0, 0.0, -a]), np.array([0.0, -a, 0.0])
    cr = np.cross(d1, d2)
    tau = (cr @ d3) / (cr @ cr)
    assert abs(tau) == pytest.approx(abs(c) / (a * a + c * c))
    # spline vs true helix (40 points a turn): tangents agree to ~1e-6 away from the ends
    np.testing.assert_allclose(psi - psi[0], -tau * (s - s[0]), atol=2e-5)


def test_planar_s_curve_keeps_its_normal_through_the_inflection():
    # planar in z = 0 (an inflection in the middle, where Frenet flips): N stays +z
    curve = MarkerCurve([[0, 0, 0], [0, 2, 3], [0, 0, 6], [0, -2, 9], [0, 0, 12]])
    _, N, B = rotation_minimizing_frames(curve, np.linspace(0, curve.length, 101), up=(1, 0, 0))
    np.testing.assert_allclose(N, np.tile([1.0, 0.0, 0.0], (101, 1)), atol=1e-12)
    assert np.abs(B[:, 0]).max() < 1e-12


def test_default_start_normal_is_anterior_projected():
    curve = MarkerCurve(WIGGLY)
    T, N, _ = rotation_minimizing_frames(curve, 0.0)
    up = np.array([0.0, 1.0, 0.0])
    ref = up - (up @ T) * T
    np.testing.assert_allclose(N, ref / np.linalg.norm(ref), atol=1e-12)


def test_up_parallel_to_the_tangent_uses_the_fixed_rule():
    curve = MarkerCurve([[0, 0, 0], [0, 10, 0]])  # runs along anterior
    T, N, B = rotation_minimizing_frames(curve, [0.0, 5.0, 10.0])
    np.testing.assert_allclose(T, [[0, 1, 0]] * 3, atol=1e-12)
    np.testing.assert_allclose(N, [[1, 0, 0]] * 3, atol=1e-12)  # z: least aligned, first
    np.testing.assert_allclose(B, [[0, 0, -1]] * 3, atol=1e-12)


points3 = st.lists(
    st.tuples(*[st.floats(-20, 20, allow_nan=False, allow_infinity=False)] * 3),
    min_size=3,
    max_size=6,
)


@settings(max_examples=30)  # each example integrates its own reference (quad + brentq)
@given(pts=points3, frac=st.floats(0.0, 1.0), up=st.sampled_from([None, (1, 0, 0), (1, 2, 3)]))
def test_frames_are_orthonormal_and_follow_the_derivative(pts, frac, up):
    pts = np.asarray(pts)
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if chords.min() < 1.0:
        return  # a near-duplicate point: a cusp-like spline, not what this tests
    curve = MarkerCurve(pts)
    s = frac * curve.length
    T, N, B = rotation_minimizing_frames(curve, s, up=up)
    frame = np.stack([T, N, B])
    np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-10)
    assert np.linalg.det(frame) == pytest.approx(1.0, abs=1e-10)
    d = curve.derivative(np.array([t_of_arc(curve, s)]))[0]
    if np.linalg.norm(d) > 1e-3 * curve.length:
        np.testing.assert_allclose(T, d / np.linalg.norm(d), atol=1e-6)


def test_shape_follows_s():
    curve = MarkerCurve(WIGGLY)
    T, N, B = rotation_minimizing_frames(curve, np.zeros((2, 5)))
    assert T.shape == N.shape == B.shape == (2, 5, 3)


@pytest.mark.parametrize("s", [-0.5, 1e6, np.nan])
def test_s_outside_the_curve_is_refused(s):
    curve = MarkerCurve(WIGGLY)
    with pytest.raises(ValueError, match=r"s .*\[0, "):
        rotation_minimizing_frames(curve, s)


def test_bad_curve_and_up_are_refused():
    with pytest.raises(TypeError, match="MarkerCurve"):
        rotation_minimizing_frames(np.zeros((3, 3)), 0.0)
    with pytest.raises(ValueError, match="non-zero"):
        rotation_minimizing_frames(MarkerCurve(WIGGLY), 0.0, up=(0, 0, 0))
