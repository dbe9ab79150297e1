"""Issue 16, silent wrong results: every dtype and byte order, NaN voxels, vs scipy."""

import dask.array as da
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.ndimage import map_coordinates

from napari_curved_sections import FlatMesh, extract_texture, sample

DTYPES = ["<f4", ">f4", "<f2", ">f8", "<i2", ">i2", ">u2", "u1", "<f8", ">i4"]


def _reference(vol64, pts, order):
    """scipy on the native float64 copy; NaN/inf voxels with a non-zero weight -> masked."""
    bad = ~np.isfinite(vol64)
    clean = np.where(bad, 0.0, vol64)
    coords = pts.T
    ref = map_coordinates(clean, coords, order=order, mode="constant", cval=0.0)
    hit = map_coordinates(bad.astype(np.float64), coords, order=order, mode="constant")
    n = np.array(vol64.shape)[:, None]
    inside = np.all((coords >= 0) & (coords <= n - 1), axis=0)
    return ref, inside & ~(hit > 0)


@st.composite
def volumes(draw):
    dtype = np.dtype(draw(st.sampled_from(DTYPES)))
    shape = tuple(draw(st.integers(2, 9)) for _ in range(3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if dtype.kind == "f":
        vol = (rng.random(shape) * 100).astype(dtype)
        pattern = draw(st.sampled_from(["none", "one", "many", "inf"]))
        if pattern != "none":
            k = 1 if pattern == "one" else max(1, vol.size // 5)
            idx = rng.choice(vol.size, k, replace=False)
            vol.reshape(-1)[idx] = np.inf if pattern == "inf" else np.nan
    else:
        info = np.iinfo(dtype)
        vol = rng.integers(max(info.min, -1000), min(info.max, 1000), shape).astype(dtype)
    chunking = draw(st.sampled_from(["numpy", "dask-2", "dask-3", "dask-odd"]))
    if chunking != "numpy":
        ch = {"dask-2": 2, "dask-3": 3, "dask-odd": (2, 3, 4)}[chunking]
        wrapped = da.from_array(vol, chunks=ch)
    else:
        wrapped = vol
    pts = rng.uniform(-0.5, np.array(shape) - 0.5, (60, 3))
    pts[:6] = np.floor(pts[:6])  # exact voxel centres
    return vol, wrapped, pts


@settings(max_examples=80)
@given(volumes(), st.sampled_from([0, 1]))
def test_sample_matches_scipy_on_the_native_float64_copy(case, order):
    vol, wrapped, pts = case
    vol64 = vol.astype(np.float64)
    values, mask = sample(wrapped, pts, order=order, fill_value=7)
    ref, ok = _reference(vol64, pts, order)
    if order == 1:
        # a zero-weight NaN neighbour does not poison the sample: only weighted ones count
        np.testing.assert_array_equal(mask, ok)
    else:
        np.testing.assert_array_equal(mask, ok & np.isfinite(ref))
    assert np.isfinite(values).all()
    assert np.all(values[~mask] == 7)
    np.testing.assert_allclose(values[mask].astype(np.float64), ref[mask], rtol=1e-6, atol=1e-9)


@settings(max_examples=30)
@given(volumes())
def test_extract_texture_masks_nonfinite_voxels_and_counts_them(case):
    vol, wrapped, _ = case
    nz, ny, nx = vol.shape
    xy = np.array([[0.0, 0.0], [ny - 1.0, 0.0], [0.0, nx - 1.0], [ny - 1.0, nx - 1.0]])
    xyz = np.c_[np.full(4, (nz - 1) / 2.0), xy]
    flat = FlatMesh(xy, xyz, xy, [[0, 1, 2], [1, 3, 2]])
    img = extract_texture(flat, wrapped, pixel_size=0.37, fill_value=0)
    assert np.isfinite(img.data).all()
    _, ok = _reference(vol.astype(np.float64), img.coords.reshape(-1, 3), 1)
    on = img.face.reshape(-1) >= 0
    np.testing.assert_array_equal(img.mask.reshape(-1), ok & on)
    assert img.read_stats.nonfinite == int((on & ~ok & _inside(img.coords, vol.shape)).sum())


def _inside(coords, shape):
    c = coords.reshape(-1, 3)
    with np.errstate(invalid="ignore"):
        return np.all((c >= 0) & (c <= np.array(shape) - 1), axis=1)


def test_float16_and_big_endian_give_the_native_result():
    rng = np.random.default_rng(3)
    native = rng.random((7, 8, 9)).astype(np.float32)
    pts = rng.uniform(0, 6, (100, 3))
    ref = sample(native, pts)[0]
    # (chunked reads sum a sample's neighbours in another order: equal up to rounding)
    same = {"rtol": 1e-14, "atol": 1e-14}
    np.testing.assert_allclose(sample(native.astype(">f4"), pts)[0], ref, **same)
    np.testing.assert_allclose(sample(da.from_array(native.astype(">f4"), 3), pts)[0], ref, **same)
    half = native.astype(np.float16)
    np.testing.assert_allclose(
        sample(half, pts)[0], sample(half.astype(np.float32), pts)[0], **same
    )
    v0, _ = sample(native.astype(">i2"), pts, order=0)
    assert v0.dtype == np.dtype("<i2") or v0.dtype.isnative


def test_nonfinite_voxels_are_reported_in_read_stats_of_chunked_volumes():
    vol = np.ones((8, 8, 8))
    vol[4, :, :] = np.nan
    xy = np.array([[0.0, 0.0], [7.0, 0.0], [0.0, 7.0], [7.0, 7.0]])
    flat = FlatMesh(xy, np.c_[xy[:, 0], xy[:, 1], np.full(4, 3.0)], xy, [[0, 1, 2], [1, 3, 2]])
    img = extract_texture(flat, da.from_array(vol, chunks=4), pixel_size=0.5, fill_value=-1)
    assert img.read_stats.nonfinite > 0 and not img.read_stats.in_memory
    assert np.isfinite(img.data).all() and np.all(img.data[~img.mask & (img.face >= 0)] == -1)


@pytest.mark.parametrize("order", [0, 1])
def test_a_nan_fill_value_is_still_allowed(order):
    values, mask = sample(np.ones((3, 3, 3)), [[9.0, 9.0, 9.0]], order=order, fill_value=np.nan)
    assert not mask[0] and np.isnan(values[0])
