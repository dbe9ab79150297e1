"""Cross-sections perpendicular to the curve: the tube's disk, geometry, and the CPR link."""

from __future__ import annotations

import numpy as np
import pytest
from _vessel_refs import crossings, map_coords, t_of_arc

from napari_curved_sections.vessel import CrossSection, cross_section, straighten


@pytest.mark.parametrize("frac", [0.0, 0.3, 0.71, 1.0])
def test_section_of_the_tube_is_a_disk_of_its_radius(tube, frac):
    s = frac * tube.curve.length
    px = 0.1
    sec = cross_section(tube.curve, tube.field, s, size=10, pixel_size=px, scale=tube.scale)
    n = sec.shape[0]
    mid = n // 2
    assert sec.offsets[mid] == 0 and n == 101
    tol = tube.crossing_tol
    for profile in (sec.data[:, mid], sec.data[mid, :]):
        lo, hi = crossings(profile, sec.offsets)
        assert lo == pytest.approx(-tube.r, abs=tol) and hi == pytest.approx(tube.r, abs=tol)
    # pixels misclassified only within px/√2 + tol of the circle
    area = np.count_nonzero(sec.data >= 0.5) * px * px
    bound = 2 * np.pi * tube.r * (px / np.sqrt(2) + tol)
    assert abs(area - np.pi * tube.r**2) <= bound


def test_section_geometry(tube):
    s = 20.0
    sec = cross_section(tube.curve, tube.field, s, size=6, pixel_size=0.25, scale=tube.scale)
    assert isinstance(sec, CrossSection)
    n = sec.shape[0]
    ref = tube.curve(np.array([t_of_arc(tube.curve, s)]))[0]
    np.testing.assert_allclose(sec.coords[n // 2, n // 2], ref, atol=1e-8)
    np.testing.assert_allclose(sec.point, ref, atol=1e-8)
    rel = sec.coords - sec.point
    np.testing.assert_allclose(rel @ sec.tangent, 0, atol=1e-12)  # perpendicular plane
    np.testing.assert_allclose(np.diff(sec.coords, axis=0), np.broadcast_to(
        0.25 * sec.normal, (n - 1, n, 3)), atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(np.diff(sec.coords, axis=1), np.broadcast_to(
        0.25 * sec.binormal, (n, n - 1, 3)), atol=1e-12)  # fmt: skip
    d = tube.curve.derivative(np.array([t_of_arc(tube.curve, s)]))[0]
    np.testing.assert_allclose(sec.tangent, d / np.linalg.norm(d), atol=1e-8)
    np.testing.assert_allclose(sec.data, map_coords(tube.field, sec.coords, tube.scale))
    # fractional pixels on the exact plane; the flat mesh agrees
    p = sec.to_world(3.5, 7.25)
    np.testing.assert_allclose(p, sec.point + sec.origin[0] * sec.normal + sec.origin[1] *
        sec.binormal + 0.25 * (3.5 * sec.normal + 7.25 * sec.binormal), atol=1e-12)  # fmt: skip
    flat_pt = sec.origin + 0.25 * np.array([3.5, 7.25])
    world, inside = sec.flat.to_world(flat_pt[None])
    assert inside[0]
    np.testing.assert_allclose(world[0], p, atol=1e-12)
    assert np.isnan(sec.to_world(-2.5, 0)).all()


def test_section_rows_are_the_cpr_columns(tube):
    """Same frames: the section at row r's arc length, along N, is that CPR row."""
    cpr = straighten(tube.curve, tube.field, width=8, pixel_size=0.3, scale=tube.scale, angle=30)
    for r in (0, 40, len(cpr.s) - 1):
        sec = cross_section(
            tube.curve, tube.field, cpr.s[r], size=cpr.width, pixel_size=cpr.pixel_size,
            scale=tube.scale, angle=30,
        )  # fmt: skip
        mid = sec.shape[1] // 2
        np.testing.assert_allclose(sec.coords[:, mid], cpr.coords[r], atol=1e-9)
        np.testing.assert_allclose(sec.data[:, mid], cpr.data[r], atol=1e-9)


def test_thick_section_averages_along_the_tangent(tube):
    kw = dict(size=6, pixel_size=0.25, scale=tube.scale)
    sec = cross_section(tube.curve, tube.field, 30.0, thickness=1.0, slab="max", **kw)
    n = int(np.ceil(1.0 / 0.4 - 1e-9)) + 1
    layers = [
        map_coords(tube.field, sec.coords + o * sec.tangent, tube.scale)
        for o in np.linspace(-0.5, 0.5, n)
    ]
    np.testing.assert_allclose(sec.data, np.max(layers, axis=0), atol=1e-12)


@pytest.mark.parametrize("s", [-1.0, 1e4])
def test_s_outside_the_curve_says_the_range(tube, s):
    with pytest.raises(ValueError, match=r"s must lie in \[0, curve\.length\]"):
        cross_section(tube.curve, tube.field, s, size=5, pixel_size=0.5)


def test_bad_section_arguments(tube):
    with pytest.raises(ValueError, match="one arc length"):
        cross_section(tube.curve, tube.field, [1.0, 2.0], size=5, pixel_size=0.5)
    with pytest.raises(ValueError, match=r"size=0\.2 is less than one pixel"):
        cross_section(tube.curve, tube.field, 1.0, size=0.2, pixel_size=0.5)
    with pytest.raises(ValueError, match="pixel_size"):
        cross_section(tube.curve, tube.field, 1.0, size=5, pixel_size=0)
