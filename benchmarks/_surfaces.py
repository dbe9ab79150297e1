"""Test surfaces shared by the flattening benchmarks."""

from __future__ import annotations

import numpy as np

from napari_curved_sections import CoonsSurface, MarkerCurve, ParametricSurface


def wavy_coons(n_curves: int = 6) -> CoonsSurface:
    """Coons surface through ``n_curves`` wavy marker curves, about 60 × 60 world units."""
    curves = []
    for k in range(n_curves):
        x = np.linspace(0.0, 60.0, 9)
        y = 12.0 * k + 3.0 * np.sin(x / 15.0 + 0.7 * k)
        z = 6.0 * np.sin(x / 10.0 + k) + 4.0 * np.cos(0.5 * k)
        curves.append(MarkerCurve(np.stack([z, y, x], axis=-1)))
    return CoonsSurface(curves)


def hemisphere() -> ParametricSurface:
    def f(lam, phi):
        lam, phi = np.broadcast_arrays(lam, phi)
        return np.stack([np.sin(phi), np.cos(phi) * np.sin(lam), np.cos(phi) * np.cos(lam)], -1)

    h = np.pi / 2
    return ParametricSurface(f, (-h, h), (-h, h))
