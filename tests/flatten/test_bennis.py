"""Bennis et al. baseline (methods §4.7) on developable surfaces and its invariants."""

import numpy as np
import pytest
from _flatten_surfaces import centre, height_field, mix

from napari_curved_sections import ParametricSurface, distortion, flatten_bennis


def test_plane_and_cylinder_flatten_isometrically():
    plane = height_field(lambda x, y: 0.2 * x + 0.1 * y, (0, 30), (0, 20))
    cyl = ParametricSurface(  # rulings along u, circular cross-sections along v
        lambda u, v: np.stack(np.broadcast_arrays(u, 10 * np.sin(v), 10 * np.cos(v)), -1),
        (0, 25),
        (-1.2, 1.2),
    )
    for surf in (plane, cyl):
        flat = flatten_bennis(surf, centre(surf))
        d = distortion(flat)
        assert np.abs(d.per_face - 1).max() < 1e-6
        assert not flat.flipped().any()
        np.testing.assert_allclose(
            flat.xy[flat.reference[len(flat.reference) // 2]], 0, atol=1e-12
        )


def test_lengths_and_crossing_angles_are_preserved():
    surf = mix()
    flat = flatten_bennis(surf, (-20.0, 5.0), steps=(2.0, 2.0))
    for line in [*flat.lines, flat.reference]:
        l3 = np.linalg.norm(np.diff(flat.xyz[line], axis=0), axis=1)
        l2 = np.linalg.norm(np.diff(flat.xy[line], axis=0), axis=1)
        np.testing.assert_allclose(l2, l3, rtol=1e-9)
    ref = flat.reference
    i0 = int(np.flatnonzero(np.isclose(np.unique(flat.uv[:, 0]), -20.0))[0])
    nv = len(ref)
    for j in range(1, nv - 1, 5):
        m, n = flat.xyz[ref[j]], surf.normal(*flat.uv[ref[j]])
        r3 = flat.xyz[ref[j + 1]] - flat.xyz[ref[j - 1]]
        t3 = flat.xyz[(i0 + 1) * nv + j] - m
        proj = lambda w, n=n: w - np.dot(w, n) * n  # noqa: E731
        a3 = np.arctan2(np.dot(np.cross(proj(r3), proj(t3)), n), np.dot(proj(r3), proj(t3)))
        r2 = flat.xy[ref[j + 1]] - flat.xy[ref[j - 1]]
        t2 = flat.xy[(i0 + 1) * nv + j] - flat.xy[ref[j]]
        a2 = np.arctan2(r2[0] * t2[1] - r2[1] * t2[0], np.dot(r2, t2))
        assert a2 == pytest.approx(a3, abs=1e-9)


def test_self_intersections_are_reported_not_hidden():
    surf = mix()
    flat = flatten_bennis(surf, centre(surf))
    assert flat.info["n_flipped"] == int(flat.flipped().sum()) > 0
    assert np.isfinite(flat.xy).all()


def test_bad_focus():
    with pytest.raises(ValueError, match="focus u"):
        flatten_bennis(mix(), (200.0, 0.0))
