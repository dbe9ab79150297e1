"""Numba Coons evaluation against scipy ``CubicSpline`` (an independent reference)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline
from test_surfaces import sphere, wavy_curves

from napari_curved_sections import CoonsSurface
from napari_curved_sections.geometry import _kernels, curvature_from_derivatives
from napari_curved_sections.geometry.coons import _packed


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 9), st.sampled_from(["natural", "not-a-knot"]))
def test_cubic_spline_kernel_matches_scipy(seed, n, bc):
    rng = np.random.default_rng(seed)
    splines, scales = [], []
    for _ in range(3):
        m = max(n, 3) if bc == "not-a-knot" else n
        x = np.cumsum(rng.uniform(0.1, 3.0, m)) - rng.uniform(0, 2)
        splines.append(CubicSpline(x, rng.normal(0, 10, (m, 3)), bc_type=bc))
        scales.append(rng.uniform(0.5, 4.0))
    t = rng.uniform(-1.0, 6.0, 200)  # beyond both ends too: the end pieces extrapolate
    t[:3] = [s.x[-1] / scales[i] for i, s in enumerate(splines)]  # exactly on a last knot
    out = np.empty((3, 3, t.size, 3))
    _kernels.cubic_splines(*_packed(splines, scales), t, 2, out)
    for i, (s, sc) in enumerate(zip(splines, scales, strict=True)):
        for d in range(3):
            want = s(t * sc, d) * sc**d
            tol = 1e-10 * np.abs(want).max()
            np.testing.assert_allclose(out[d, i], want, rtol=1e-12, atol=tol)


def _scipy_coons(s: CoonsSurface, u, v):
    """P, P_u, P_v, P_uu, P_uv, P_vv by the Coons formula with scipy spline calls."""
    k, w = s.patch_of(v)
    width = np.diff(s.patch_knots)[k]
    f0 = 1 - 3 * u**2 + 2 * u**3
    fu = [(f0, 1 - f0), (-6 * u + 6 * u**2, 6 * u - 6 * u**2), (-6 + 12 * u, 6 - 12 * u)]
    g0 = 1 - 3 * w**2 + 2 * w**3
    g1 = (-6 * w + 6 * w**2) / width
    g2 = (-6 + 12 * w) / width**2
    fw = [(g0, 1 - g0), (g1, -g1), (g2, -g2)]
    corner = [np.array([c(0.0) for c in s.curves]), np.array([c(1.0) for c in s.curves])]
    out = []
    for du, dv in [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]:
        val = np.zeros((u.size, 3))
        for j, c in enumerate(s.curves):
            cd = c._spline(u * c.knots[-1], du) * c.knots[-1] ** du
            val += np.where((k == j)[:, None], cd * fw[dv][0][:, None], 0)
            val += np.where((k + 1 == j)[:, None], cd * fw[dv][1][:, None], 0)
        for side in range(2):
            val += s.sides[side](v, dv) * fu[du][side][:, None]
            for a in range(2):
                cc = corner[side][k + a]
                val -= fu[du][side][:, None] * fw[dv][a][:, None] * cc
        out.append(val)
    return out


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 6), st.integers(0, 1000))
def test_coons_values_and_derivatives_match_scipy_splines(n, seed):
    s = CoonsSurface(wavy_curves(n, seed))
    rng = np.random.default_rng(seed)
    u = np.concatenate([[0.0, 1.0, 0.5], rng.uniform(0, 1, 40)])
    v = np.concatenate([s.patch_knots, rng.uniform(0, n - 1, 40 - n)])[: u.size]
    v = np.resize(v, u.size)
    got = s._evaluate(u, v, 2)
    want = _scipy_coons(s, u, v)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, atol=1e-9 * (1 + np.abs(w).max()))
    # grids broadcast as the pointwise evaluation
    grid = s._evaluate(u[:7, None], v[None, :5], 1)
    uu, vv = np.broadcast_arrays(u[:7, None], v[None, :5])
    flat = _scipy_coons(s, uu.ravel(), vv.ravel())
    for g, w in zip(grid, flat[:3], strict=True):
        np.testing.assert_allclose(g.reshape(-1, 3), w, atol=1e-9 * (1 + np.abs(w).max()))


def test_curvedness_kernel_matches_the_fundamental_forms():
    s = CoonsSurface(wavy_curves(4, 3))
    rng = np.random.default_rng(1)
    u, v = rng.uniform(0, 1, 300), rng.uniform(0, 3, 300)
    d = s.derivatives(u, v)
    out = np.empty(u.size)
    _kernels.curvedness(*(np.ascontiguousarray(x) for x in d), out)
    np.testing.assert_allclose(out, curvature_from_derivatives(*d).curvedness, rtol=1e-10)
    zero = np.zeros((1, 3))
    _kernels.curvedness(zero, zero, zero, zero, zero, out[:1])
    assert np.isnan(out[0])


def test_curvedness_kernel_on_a_sphere_is_sqrt2_over_r():
    s = sphere(3.0, derivatives=True)
    u, v = np.meshgrid(np.linspace(-1.4, 1.4, 9), np.linspace(-1.4, 1.4, 9))
    d = s.derivatives(u.ravel(), v.ravel())
    out = np.empty(u.size)
    _kernels.curvedness(*(np.ascontiguousarray(x) for x in d), out)
    np.testing.assert_allclose(out, np.sqrt(2.0) / 3.0, rtol=1e-12)
