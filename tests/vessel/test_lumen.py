"""Lumen profiles: area πr² and diameters 2r on the synthetic tube, calipers of an ellipse,
the centroid offset, and the bad inputs."""

from __future__ import annotations

import dask.array as da
import numpy as np
import pytest
from _vessel_refs import world_grid

from napari_curved_sections import MarkerCurve
from napari_curved_sections.vessel import lumen_profile


def test_smooth_tube_gives_pi_r2_and_2r(tube):
    p = lumen_profile(tube.curve, tube.field, step=2.0, scale=tube.scale, threshold=0.5)
    px = 0.2  # default: half the smallest voxel edge
    np.testing.assert_allclose(p["s"], np.arange(len(p["s"])) * 2.0)
    assert p["found"].all() and not p["clipped"].any()
    tol = tube.crossing_tol  # how far the sampled iso-line can sit from the circle
    # area by pixel count: misclassified pixels lie within px/√2 + tol of the circle
    bound = 2 * np.pi * tube.r * (px / np.sqrt(2) + tol)
    np.testing.assert_allclose(p["area"], np.pi * tube.r**2, atol=bound)
    # sub-pixel boundary: calipers within the iso-line error on both sides
    np.testing.assert_allclose(p["d_min"], 2 * tube.r, atol=2 * tol)
    np.testing.assert_allclose(p["d_max"], 2 * tube.r, atol=2 * tol)
    assert np.all(p["offset"] <= tol + px)


def test_labels_tube_within_the_voxelization_error(tube):
    p = lumen_profile(tube.curve, tube.labels, 1, step=2.0, scale=tube.scale)
    # the 0.5 iso-surface between inside and outside voxel centres: within half a voxel
    # diagonal of the true cylinder
    half_diag = 0.5 * float(np.linalg.norm(tube.scale))
    lo, hi = np.pi * (tube.r - half_diag) ** 2, np.pi * (tube.r + half_diag) ** 2
    assert np.all((p["area"] >= lo) & (p["area"] <= hi))
    for key in ("d_min", "d_max"):
        np.testing.assert_allclose(p[key], 2 * tube.r, atol=2 * half_diag)
    # the voxelization errors have both signs around the tube: the mean is much closer
    assert np.mean(p["area"]) == pytest.approx(np.pi * tube.r**2, rel=0.03)


def test_calipers_of_an_elliptic_tube_and_the_centroid_offset():
    scale = np.array([0.3, 0.25, 0.5])
    g = world_grid((60, 60, 40), scale)
    a, b = 4.0, 2.5  # semi-axes along z and y; the tube runs along x through (9, 7.5)
    rho = np.hypot((g[..., 0] - 9.0) / a, (g[..., 1] - 7.5) / b)
    field = np.clip(1.5 - rho, 0.0, 1.0)  # 0.5 on the ellipse, smooth across it
    shifted = MarkerCurve([[9.0, 8.5, 2.0], [9.0, 8.5, 17.0]])  # 1 mm off the axis
    p = lumen_profile(shifted, field, step=1.5, scale=scale, threshold=0.5, pixel_size=0.05)
    np.testing.assert_allclose(p["d_min"], 2 * b, atol=0.05)
    np.testing.assert_allclose(p["d_max"], 2 * a, atol=0.05)
    np.testing.assert_allclose(p["area"], np.pi * a * b, rtol=0.01)
    np.testing.assert_allclose(p["offset"], 1.0, atol=0.03)


def test_a_small_section_is_grown_until_the_lumen_fits(tube):
    grown = lumen_profile(tube.curve, tube.field, step=8.0, scale=tube.scale, threshold=0.5)
    with pytest.warns(UserWarning, match="pass a larger size"):
        cut = lumen_profile(
            tube.curve, tube.field, step=8.0, scale=tube.scale, threshold=0.5, size=4.0
        )
    assert cut["clipped"].all() and not grown["clipped"].any()
    assert np.all(cut["area"] < grown["area"])


def test_absent_label_is_refused(tube):
    with pytest.raises(ValueError, match=r"label 7 does not occur.*values present: 0, 1"):
        lumen_profile(tube.curve, tube.labels, 7, step=2.0, scale=tube.scale)
    lazy = da.from_array(tube.labels, chunks=32)
    with pytest.raises(ValueError, match=r"label 7 occur.*none of the"):
        lumen_profile(tube.curve, lazy, 7, step=4.0, scale=tube.scale)
    with pytest.raises(ValueError, match="step"):
        lumen_profile(tube.curve, tube.labels, 1, step=0.0, scale=tube.scale)


def test_lazy_labels_match_in_memory(tube):
    kw = dict(step=6.0, scale=tube.scale)
    ref = lumen_profile(tube.curve, tube.labels, 1, **kw)
    got = lumen_profile(tube.curve, da.from_array(tube.labels, chunks=24), 1, **kw)
    for key in ("area", "d_min", "d_max", "offset"):
        np.testing.assert_allclose(got[key], ref[key], rtol=1e-12)
