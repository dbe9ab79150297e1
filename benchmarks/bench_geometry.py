"""Coons surface evaluation: separable grid evaluation vs a pointwise plain-numpy one."""

from __future__ import annotations

import numpy as np

from benchmarks._harness import Row, median_time
from napari_curved_sections import CoonsSurface
from napari_curved_sections.geometry import curvature_from_derivatives


def wavy_coons(n_curves: int = 7) -> CoonsSurface:
    rng = np.random.default_rng(0)
    curves = []
    for k in range(n_curves):
        x = np.linspace(0, 120, 8)
        y = 15 * np.sin(x / 25 + 0.4 * k) + rng.normal(0, 2, 8)
        curves.append(np.stack([18.0 * k + rng.normal(0, 2, 8), y, x], 1))
    return CoonsSurface(curves)


def pointwise_reference(s: CoonsSurface, u: np.ndarray, v: np.ndarray):
    """The same Coons formula evaluated point by point on the broadcast grid (plain numpy)."""
    uu, vv = (a.ravel() for a in np.broadcast_arrays(u, v))
    k, w = s.patch_of(vv)
    width = np.diff(s.patch_knots)[k]
    out = [np.zeros((uu.size, 3)) for _ in range(6)]
    f0 = 1 - 3 * uu**2 + 2 * uu**3
    fu = [(f0, 1 - f0), (-6 * uu + 6 * uu**2, 6 * uu - 6 * uu**2), (-6 + 12 * uu, 6 - 12 * uu)]
    g0 = 1 - 3 * w**2 + 2 * w**3
    d1 = (-6 * w + 6 * w**2) / width
    d2 = (-6 + 12 * w) / width**2
    fw = [(g0, 1 - g0), (d1, -d1), (d2, -d2)]
    orders = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]
    for patch in range(s.n_patches):
        m = k == patch
        ca, cb = s.curves[patch], s.curves[patch + 1]
        for o, (du, dv) in enumerate(orders):
            cad = ca._spline(uu[m] * ca.knots[-1], du) * ca.knots[-1] ** du
            cbd = cb._spline(uu[m] * cb.knots[-1], du) * cb.knots[-1] ** du
            s0, s1 = s.sides[0](vv[m], dv), s.sides[1](vv[m], dv)
            p = cad * fw[dv][0][m, None] + cbd * fw[dv][1][m, None]
            p += s0 * fu[du][0][m, None] + s1 * fu[du][1][m, None]
            corners = [[ca.points[0], cb.points[0]], [ca.points[-1], cb.points[-1]]]
            for i in (0, 1):
                for j in (0, 1):
                    p -= (fu[du][i][m] * fw[dv][j][m])[:, None] * corners[i][j]
            out[o][m] = p
    n = np.cross(out[1], out[2])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return n, curvature_from_derivatives(*out[1:])


def run(quick: bool = False) -> list[Row]:
    s = wavy_coons(7)
    n = 100 if quick else 200
    u = np.linspace(0, 1, n)[:, None]
    v = np.linspace(0, s.n_patches, n)[None, :]

    def ours():
        return s.normal(u, v), s.curvature(u, v)

    n_ref, c_ref = pointwise_reference(s, u, v)
    n_ours, c_ours = ours()
    err = np.abs(c_ours.mean.ravel() - c_ref.mean).max()
    assert err < 1e-9 and np.abs(n_ours.reshape(-1, 3) - n_ref).max() < 1e-12
    t_ours = median_time(ours, repeat=5)
    t_ref = median_time(lambda: pointwise_reference(s, u, v), repeat=5)
    return [
        Row(
            f"coons {s.n_patches} patches {n}x{n}: normals+curvature",
            t_ours,
            "pointwise plain numpy",
            t_ref,
            f"max |ΔH| {err:.1e}",
        )
    ]
