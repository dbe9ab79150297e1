"""Vessels without a segmentation: centerline between two points, lumen segmentation from
the image, stenosis grading — against a synthetic scan whose axis, radius and stenosis are
known in closed form.

The scene: a tube of radius 3 mm bent along a circular arc (radius 20 mm, 150°), with a
smooth 50 % stenosis (radius 1.5 mm) at a known arc length; a second, parallel tube 10 mm
closer to the arc's centre (a 4 mm gap of background between the walls); anisotropic voxels
(0.8, 0.6, 0.7) mm; contrast 300 HU in 40 HU background with a 1 mm partial-volume edge and
Gaussian noise σ = 15 HU. Every reference is computed here with numpy/scipy from the
closed-form axis, never with the package.
"""

from types import SimpleNamespace

import dask.array as da
import numpy as np
import pytest
from scipy.spatial import cKDTree

from napari_curved_sections import MarkerCurve
from napari_curved_sections.geometry.frames import frames_of
from napari_curved_sections.vessel import (
    centerline_between,
    lumen_profile,
    segment_lumen,
    stenosis,
)

SCALE = np.array([0.8, 0.6, 0.7])
R_ARC, R_TUBE, R_STEN = 20.0, 3.0, 1.5
ARC_SPAN = np.deg2rad(150.0)
S_STENOSIS, STENOSIS_HALF = 0.55 * R_ARC * ARC_SPAN, 3.0  # arc length and half length, mm
CENTRE = np.array([10.0, 5.0, 22.0])  # arc centre (z, y, x), mm
LUMEN, BACKGROUND, NOISE = 300.0, 40.0, 15.0


def _arc(theta, radius=R_ARC):
    th = np.asarray(theta, float)
    return np.stack(
        [
            np.full_like(th, CENTRE[0]),
            CENTRE[1] + radius * np.sin(th),
            CENTRE[2] + radius * np.cos(th),
        ],
        axis=-1,
    )


def _radius_at(s):
    """The tube radius at arc length s: a cos² dip to R_STEN over ±STENOSIS_HALF."""
    x = np.clip((s - S_STENOSIS) / STENOSIS_HALF, -1.0, 1.0)
    return R_TUBE - (R_TUBE - R_STEN) * np.cos(0.5 * np.pi * x) ** 2


@pytest.fixture(scope="module")
def scene():
    shape = (25, 56, 66)
    theta = np.linspace(0.0, ARC_SPAN, 6000)
    axis = _arc(theta)
    s_axis = theta * R_ARC
    other = _arc(theta, R_ARC - 10.0)
    grid = np.stack(
        np.meshgrid(*[np.arange(n) * h for n, h in zip(shape, SCALE, strict=True)], indexing="ij"),
        -1,
    )
    flat = grid.reshape(-1, 3)
    d1, i1 = cKDTree(axis).query(flat)
    d2, _ = cKDTree(other).query(flat)
    r1 = _radius_at(s_axis[i1])
    # partial volume: linear over 1 mm across the wall
    f1 = np.clip(r1 - d1 + 0.5, 0.0, 1.0)
    f2 = np.clip(R_TUBE - d2 + 0.5, 0.0, 1.0)
    frac = np.maximum(f1, f2).reshape(shape)
    rng = np.random.default_rng(7)
    image = BACKGROUND + (LUMEN - BACKGROUND) * frac + rng.normal(0.0, NOISE, shape)
    return SimpleNamespace(
        image=image.astype(np.float32),
        shape=shape,
        axis=axis,
        s_axis=s_axis,
        tree=cKDTree(axis),
        other_tree=cKDTree(other),
        start=_arc(np.deg2rad(8.0))[()],
        end=_arc(ARC_SPAN - np.deg2rad(8.0))[()],
    )


def _dense(curve, n=2000):
    return curve(np.linspace(0.0, 1.0, n))


@pytest.fixture(scope="module")
def found(scene):
    # the clicks are 1 mm off the axis, as a person clicks
    start = scene.start + np.array([0.0, 0.7, -0.7])
    end = scene.end + np.array([0.6, 0.0, 0.8])
    return centerline_between(scene.image, start, end, scale=SCALE)


def test_centerline_lies_on_the_axis(scene, found):
    d, _ = scene.tree.query(_dense(found))
    assert d.mean() < 0.6, d.mean()
    assert d.max() < 1.5, d.max()
    # it never jumps to the neighbouring tube
    d_other, _ = scene.other_tree.query(_dense(found))
    assert d_other.min() > 5.0
    # it spans the vessel between the clicks: its ends are near the clicked positions
    assert np.linalg.norm(found.points[0] - scene.start) < 2.0
    assert np.linalg.norm(found.points[-1] - scene.end) < 2.0


def test_centerline_through_waypoints_and_dask(scene, found):
    mid = _arc(0.5 * ARC_SPAN)[()]
    lazy = da.from_array(scene.image, chunks=(16, 16, 16))
    c = centerline_between(lazy, scene.start, scene.end, scale=SCALE, waypoints=[mid])
    d, _ = scene.tree.query(_dense(c))
    assert d.mean() < 0.6
    assert np.linalg.norm(_dense(c) - mid, axis=1).min() < 1.0


def test_segmented_area_matches_the_tube(scene, found):
    mask = segment_lumen(found, scene.image, scale=SCALE)
    assert mask.dtype == bool and mask.shape == scene.shape
    prof = lumen_profile(found, mask, 1, step=1.0, scale=SCALE)
    # arc length along the found curve -> along the true axis
    pts = frames_of(found).at(prof["s"])[0]
    _, nearest = scene.tree.query(pts)
    s_true = scene.s_axis[nearest]
    healthy = (np.abs(s_true - S_STENOSIS) > STENOSIS_HALF + 3.0) & (prof["s"] > 3.0)
    healthy &= prof["s"] < found.length - 3.0
    area = prof["area"][healthy]
    rel = np.abs(area / (np.pi * R_TUBE**2) - 1.0)
    assert np.median(rel) < 0.10, np.median(rel)
    # the neighbouring tube is not part of the lumen
    far = scene.other_tree.query(np.argwhere(mask) * SCALE, distance_upper_bound=R_TUBE + 1.0)[0]
    assert np.isinf(far).all()


def test_lazy_mask_for_a_dask_volume(scene, found):
    lazy = da.from_array(scene.image, chunks=(16, 16, 16))
    mask = segment_lumen(found, lazy, scale=SCALE)
    assert isinstance(mask, da.Array) and mask.shape == scene.shape
    np.testing.assert_array_equal(mask.compute(), segment_lumen(found, scene.image, scale=SCALE))


def test_stenosis_found_where_and_how_narrow(scene, found):
    mask = segment_lumen(found, scene.image, scale=SCALE)
    prof = lumen_profile(found, mask, 1, step=0.5, scale=SCALE)
    st = stenosis(prof, window=6.0)
    point = frames_of(found).at(st["s"])[0]
    _, i = scene.tree.query(point)
    assert abs(scene.s_axis[i] - S_STENOSIS) < 3.0
    assert abs(st["d_min"] - 2 * R_STEN) < 0.8, st
    assert abs(st["reference_d"] - 2 * R_TUBE) < 0.8, st
    expected = 100 * (1 - R_STEN / R_TUBE)
    assert abs(st["percent"] - expected) < 15.0, st


def test_stenosis_rule_on_a_profile():
    s = np.arange(0.0, 30.0, 0.5)
    d = np.full_like(s, 4.0)
    d[(s >= 12) & (s <= 14)] = 1.0
    d[s > 25] = 2.0  # a second, milder narrowing beyond the window
    r = stenosis({"s": s, "d_min": d}, window=5.0)
    assert r["s"] == 12.0 and r["d_min"] == 1.0 and r["reference_d"] == 4.0
    assert r["percent"] == pytest.approx(75.0)
    assert (r["start"], r["end"]) == (12.0, 14.0)


# ---- bad input: one clear error ------------------------------------------------------------


def test_points_outside_or_in_background(scene):
    with pytest.raises(ValueError, match="outside the volume"):
        centerline_between(scene.image, (500.0, 0.0, 0.0), scene.end, scale=SCALE)
    corner = np.array([1.0, 26.0, 2.0])  # 9 mm off the arc, 9 mm below its plane
    with pytest.raises(ValueError, match="background"):
        centerline_between(scene.image, corner, scene.end, scale=SCALE)


def test_no_path_between_two_vessels(scene):
    other_end = _arc(ARC_SPAN - np.deg2rad(8.0), R_ARC - 10.0)[()]
    inside = np.all((other_end / SCALE >= 0) & (other_end / SCALE < np.array(scene.shape) - 1))
    assert inside
    with pytest.raises(ValueError, match="no path through the vessel"):
        centerline_between(scene.image, scene.start, other_end, scale=SCALE)


def test_identical_points_and_short_curve(scene):
    with pytest.raises(ValueError, match="less than a voxel"):
        centerline_between(scene.image, scene.start, scene.start + 0.1, scale=SCALE)
    tiny = MarkerCurve(np.array([scene.start, scene.start + [0.0, 0.1, 0.1]]))
    with pytest.raises(ValueError, match="shorter than a voxel"):
        segment_lumen(tiny, scene.image, scale=SCALE)


def test_bad_profiles_and_volumes(scene):
    with pytest.raises(ValueError, match="'s' and 'd_min'"):
        stenosis({"area": [1, 2, 3]})
    with pytest.raises(ValueError, match="at least 3"):
        stenosis({"s": [0.0, 1.0], "d_min": [1.0, 1.0]})
    with pytest.raises(ValueError, match="scalar"):
        centerline_between(np.zeros((4, 4, 4, 3)), (1, 1, 1), (2, 2, 2))
    with pytest.raises(ValueError, match="window"):
        stenosis({"s": [0.0, 1.0, 2.0], "d_min": [1.0, 1.0, 1.0]}, window=-1)
