"""Exact ruled unroll (methods §2, corrected) against scipy arc lengths and numerical geodesics."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize

from napari_curved_sections import ParametricSurface, RuledSurface, distortion, flatten_ruled


def _independent_spline(points):
    pts = np.asarray(points, float)
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return CubicSpline(knots, pts, bc_type="natural"), knots[-1]


def _developed(points, p, t, v):
    """(s, h): arc length of α projected ⟂ p (scipy quad) and v + α(t)·p."""
    spline, length = _independent_spline(points)

    def speed(s):
        d = spline(s, 1)
        return np.linalg.norm(d - np.dot(d, p) * p)

    # integrate between consecutive distinct t only, then accumulate
    ts, inverse = np.unique(np.asarray(t, float), return_inverse=True)
    edges = np.concatenate([[0.0], ts]) * length
    pieces = [quad(speed, a, b, limit=200, epsabs=1e-12)[0] for a, b in itertools.pairwise(edges)]
    s = np.cumsum(pieces)[inverse]
    h = spline(np.asarray(t, float) * length) @ p + v
    return s, h


helix = np.stack(
    [np.linspace(0, 40, 9), 20 * np.sin(np.linspace(0, 3, 9)), 20 * np.cos(np.linspace(0, 3, 9))],
    1,
)


def test_helix_every_face_isometric_and_developed_coordinates():
    ruled = RuledSurface(helix, 30.0, theta=25.0)
    flat = flatten_ruled(ruled)
    d = distortion(flat)
    assert np.abs(d.per_face - 1).max() < 1e-6
    assert d.mean == pytest.approx(1.0, abs=1e-9)
    assert not flat.flipped().any()
    s, h = _developed(helix, ruled.ruling, flat.uv[:, 0], flat.uv[:, 1])
    # polyline vs exact arc length: relative error well below the 1e-3 faithfulness
    np.testing.assert_allclose(flat.xy[:, 0], s, atol=1e-4 * s[-1] if s[-1] else 1e-9)
    np.testing.assert_allclose(flat.xy[:, 1], h, atol=1e-9 * np.abs(h).max())
    # vertices are on the surface
    np.testing.assert_allclose(flat.xyz, ruled(flat.uv[:, 0], flat.uv[:, 1]), atol=1e-9)


def test_two_point_distance_is_the_on_surface_geodesic():
    ruled = RuledSurface(helix, 60.0, theta=10.0)
    flat = flatten_ruled(ruled, step=1 / 400)
    spline, length = _independent_spline(helix)
    p = ruled.ruling
    a, b = np.array([0.2, -8.0]), np.array([0.7, 9.0])

    def on_surface(tv):
        return spline(tv[:, 0] * length) + tv[:, 1:2] * p

    # shortest on-surface path between a and b: a polyline of 80 nodes in (t, v), optimized
    k = 80
    init = a + np.linspace(0, 1, k)[1:-1, None] * (b - a)

    def path_length(x):
        tv = np.vstack([a, x.reshape(-1, 2), b])
        return np.linalg.norm(np.diff(on_surface(tv), axis=0), axis=1).sum()

    res = minimize(path_length, init.ravel(), method="L-BFGS-B", options={"maxiter": 2000})
    # flat positions of a and b: interpolate the developed map on the mesh's own samples
    xa, xb = (_flat_of(flat, q) for q in (a, b))
    assert np.linalg.norm(xa - xb) == pytest.approx(res.fun, rel=2e-5)


def _flat_of(flat, tv):
    """Flat point of (t, v): linear in t between ruling columns (exact along rulings)."""
    t = np.unique(flat.uv[:, 0])
    nv = len(flat.uv) // len(t)
    i = min(int(np.searchsorted(t, tv[0]) - 1), len(t) - 2)
    w = (tv[0] - t[i]) / (t[i + 1] - t[i])
    col = lambda c: flat.xy[c * nv : (c + 1) * nv]  # noqa: E731
    vs = flat.uv[:nv, 1]
    x = (1 - w) * col(i)[0, 0] + w * col(i + 1)[0, 0]
    y0 = (1 - w) * (col(i)[0, 1] - vs[0]) + w * (col(i + 1)[0, 1] - vs[0])
    return np.array([x, y0 + tv[1]])


coord = st.floats(-50, 50, allow_nan=False)


@settings(max_examples=25)
@given(
    pts=st.lists(st.tuples(coord, coord, coord), min_size=3, max_size=7),
    width=st.floats(0.5, 80),
    theta=st.floats(0, 179),
)
def test_random_directrix_is_unrolled_isometrically(pts, width, theta):
    pts = np.array(pts, float)
    chords = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if chords.min() < 1.0 or np.linalg.norm(pts[-1] - pts[0]) < 1.0:
        return
    # non-planar: the 4th moment of the points off their best plane
    g = pts - pts.mean(0)
    if len(pts) > 3 and np.linalg.svd(g, compute_uv=False)[-1] < 0.5:
        return
    ruled = RuledSurface(pts, width, theta=theta)
    flat = flatten_ruled(ruled, step=1 / 64)
    d = distortion(flat)
    assert np.abs(d.per_face - 1).max() < 1e-6
    # developed coordinates from independent (scipy quad) arc lengths, on a fine sampling
    # (the polyline arc length converges as step²) of a narrow strip of the same surface
    fine = flatten_ruled(RuledSurface(pts, 1.0, theta=theta), step=1 / 2048)
    idx = np.random.default_rng(0).integers(0, fine.n_vertices, size=20)
    s, h = _developed(pts, ruled.ruling, fine.uv[idx, 0], fine.uv[idx, 1])
    scale = max(s.max(), np.ptp(h), 1.0)
    np.testing.assert_allclose(fine.xy[idx, 1], h, atol=1e-9 * scale)
    np.testing.assert_allclose(fine.xy[idx, 0], s, atol=1e-4 * scale)


def test_rulings_and_directrix_keep_their_lengths():
    ruled = RuledSurface(helix, 30.0)
    flat = flatten_ruled(ruled)
    for line in [*flat.lines[::7], flat.reference]:
        l3 = np.linalg.norm(np.diff(flat.xyz[line], axis=0), axis=1)
        l2 = np.linalg.norm(np.diff(flat.xy[line], axis=0), axis=1)
        np.testing.assert_allclose(l2, l3, rtol=1e-9)
    np.testing.assert_allclose(flat.uv[flat.reference, 1], 0.0)


def test_bad_input():
    with pytest.raises(ValueError, match="RuledSurface"):
        flatten_ruled(
            ParametricSurface(
                lambda u, v: np.stack(np.broadcast_arrays(u, v, u), -1), (0, 1), (0, 1)
            )
        )
    ruled = RuledSurface(helix, 10.0)
    for bad in (0, -1, 2, np.nan, "x"):
        with pytest.raises(ValueError, match="step"):
            flatten_ruled(ruled, step=bad)
    # coarsest step: one interval
    assert flatten_ruled(ruled, step=1.0).n_faces > 0
