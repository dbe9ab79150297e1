"""sample(): equality with scipy.ndimage.map_coordinates over dtypes, arrays, chunkings."""

from __future__ import annotations

import dask
import dask.array as da
import numpy as np
import pytest
import zarr
from _sampling_refs import assert_close, random_volume, reference
from hypothesis import given, settings
from hypothesis import strategies as st

from napari_curved_sections.sampling import sample

DTYPES = ["uint8", "uint16", "int16", "float32", "bool"]


def _special_points(shape, chunks, rng, n_random=200):
    """Random points plus chunk borders, integer and half-integer voxel coordinates."""
    axes = []
    for n, c in zip(shape, chunks, strict=True):
        borders = np.arange(0, n + 1, c, dtype=float)
        cand = np.concatenate(
            [borders, borders - 0.5, borders - 1, borders + 0.5, [0, n - 1, -1e-9, n - 1 + 1e-9]]
        )
        axes.append(cand)
    special = np.stack([rng.choice(a, size=n_random) for a in axes], axis=-1)
    lo = -1.5
    rand = rng.uniform(lo, np.array(shape) + 0.5, size=(n_random, 3))
    mixed = np.where(rng.random((n_random, 3)) < 0.5, special, rand)
    return np.concatenate([special, rand, mixed])


def _as(kind, vol, chunks, tmp_path=None):
    if kind == "numpy":
        return vol
    if kind == "dask":
        return da.from_array(vol, chunks=chunks + vol.shape[3:])
    store = zarr.storage.MemoryStore() if tmp_path is None else str(tmp_path / "v.zarr")
    z = zarr.create_array(
        store=store, shape=vol.shape, chunks=chunks + vol.shape[3:], dtype=vol.dtype
    )
    z[...] = vol
    return z


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("order", [0, 1])
@pytest.mark.parametrize("kind", ["numpy", "dask", "zarr"])
def test_matches_scipy_dtypes(rng, dtype, order, kind):
    shape, chunks = (9, 7, 8), (4, 1, 3)
    vol = random_volume(rng, shape, dtype)
    pts = _special_points(shape, chunks, rng)
    values, mask = sample(_as(kind, vol, chunks), pts, order=order, fill_value=0)
    ref, inside = reference(vol, pts, order)
    np.testing.assert_array_equal(mask, inside)
    assert_close(values, ref)
    assert values.dtype == (np.float64 if order == 1 else vol.dtype)
    assert not np.isnan(values[mask]).any()


@pytest.mark.parametrize("order", [0, 1])
@pytest.mark.parametrize("channels", [1, 3, 4])
@pytest.mark.parametrize("kind", ["numpy", "dask", "zarr"])
def test_matches_scipy_channels(rng, order, channels, kind):
    shape, chunks = (6, 8, 5), (2, 3, 5)
    vol = random_volume(rng, (*shape, channels), "uint8")
    pts = _special_points(shape, chunks, rng, 100)
    values, mask = sample(_as(kind, vol, chunks), pts, order=order)
    ref, inside = reference(vol, pts, order)
    assert values.shape == (len(pts), channels)
    np.testing.assert_array_equal(mask, inside)
    assert_close(values, ref)


def test_dask_chunked_along_channels(rng):
    vol = random_volume(rng, (5, 6, 7, 3), "float32")
    pts = _special_points((5, 6, 7), (2, 2, 2), rng, 50)
    values, mask = sample(da.from_array(vol, chunks=(2, 2, 2, 1)), pts)
    ref, inside = reference(vol, pts, 1)
    np.testing.assert_array_equal(mask, inside)
    assert_close(values, ref)


def test_zarr_on_disk(rng, tmp_path):
    vol = random_volume(rng, (10, 9, 8), "int16")
    pts = _special_points(vol.shape, (3, 4, 5), rng)
    values, mask = sample(_as("zarr", vol, (3, 4, 5), tmp_path), pts)
    ref, inside = reference(vol, pts, 1)
    np.testing.assert_array_equal(mask, inside)
    assert_close(values, ref)


@st.composite
def _case(draw):
    shape = tuple(draw(st.integers(1, 8)) for _ in range(3))
    chunks = tuple(draw(st.integers(1, n)) for n in shape)
    # keep the chunk count small so each example stays fast
    if np.prod([-(-n // c) for n, c in zip(shape, chunks, strict=True)]) > 48:
        chunks = tuple(max(c, -(-n // 4)) for n, c in zip(shape, chunks, strict=True))
    dtype = draw(st.sampled_from(DTYPES))
    order = draw(st.sampled_from([0, 1]))
    seed = draw(st.integers(0, 2**31))
    return shape, chunks, dtype, order, seed


@settings(max_examples=30)
@given(_case())
def test_hypothesis_dask_matches_scipy(case):
    shape, chunks, dtype, order, seed = case
    rng = np.random.default_rng(seed)
    vol = random_volume(rng, shape, dtype)
    pts = _special_points(shape, chunks, rng, 40)
    fill = 1 if dtype == "bool" else 3
    values, mask = sample(da.from_array(vol, chunks=chunks), pts, order=order, fill_value=fill)
    ref, inside = reference(vol, pts, order, fill=fill)
    np.testing.assert_array_equal(mask, inside)
    assert_close(values, ref)


def test_points_shape_and_fill(rng):
    vol = random_volume(rng, (4, 5, 6), "float32")
    pts = rng.uniform(-3, 9, size=(7, 11, 3))
    values, mask = sample(vol, pts, fill_value=-5.0)
    assert values.shape == (7, 11) and mask.shape == (7, 11)
    assert np.all(values[~mask] == -5.0)
    ref, inside = reference(vol, pts, 1, fill=-5.0)
    np.testing.assert_array_equal(mask, inside)
    assert_close(values, ref)


def test_world_transform_scale_translate(rng):
    vol = random_volume(rng, (8, 9, 10), "float32")
    vox = rng.uniform(-1, 11, size=(300, 3))
    scale, translate = np.array([2.0, 0.5, 1.25]), np.array([10.0, -3.0, 0.25])
    world = vox * scale + translate
    values, mask = sample(vol, world, scale=scale, translate=translate)
    ref, inside = reference(vol, (world - translate) / scale, 1)
    np.testing.assert_array_equal(mask, inside)
    assert_close(values, ref)


def test_world_transform_affine(rng):
    """World points built with napari's forward formula world = A (v s + t) + b."""
    vol = random_volume(rng, (8, 9, 10), "float64")
    c, s_ = np.cos(0.4), np.sin(0.4)
    lin = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1.0]]) @ np.diag([1.0, 2.0, 0.5])
    aff = np.eye(4)
    aff[:3, :3], aff[:3, 3] = lin, [5.0, -1.0, 2.0]
    scale, translate = np.array([1.5, 1.0, 3.0]), np.array([0.0, 2.0, -1.0])
    vox = rng.uniform(0.01, 6.99, size=(300, 3))
    world = (vox * scale + translate) @ lin.T + aff[:3, 3]
    values, mask = sample(vol, world, scale=scale, translate=translate, affine=aff)
    ref, _ = reference(vol, vox, 1)
    assert mask.all()
    assert_close(values, ref, rtol=1e-9)
    # (3, 3) linear affine means b = 0
    world3 = (vox * scale + translate) @ lin.T
    values3, _ = sample(vol, world3, scale=scale, translate=translate, affine=lin)
    assert_close(values3, ref, rtol=1e-9)


def test_world_transform_matches_napari(rng):
    transforms = pytest.importorskip("napari.utils.transforms")
    vol = random_volume(rng, (8, 9, 10), "float64")
    lin = np.array([[0.9, 0.2, 0.0], [-0.1, 1.1, 0.3], [0.0, 0.0, 0.8]])
    aff = np.eye(4)
    aff[:3, :3], aff[:3, 3] = lin, [1.0, 2.0, 3.0]
    scale, translate = [2.0, 1.0, 0.5], [1.0, -2.0, 4.0]
    data2world = transforms.Affine(affine_matrix=aff).compose(
        transforms.Affine(scale=scale, translate=translate)
    )
    vox = rng.uniform(0.01, 6.99, size=(200, 3))
    world = data2world(vox)
    values, _ = sample(vol, world, scale=scale, translate=translate, affine=aff)
    ref, _ = reference(vol, vox, 1)
    assert_close(values, ref, rtol=1e-9)


def test_threaded_and_sync_schedulers_agree(rng):
    vol = random_volume(rng, (12, 10, 9), "uint16")
    pts = _special_points(vol.shape, (5, 3, 4), rng)
    d = da.from_array(vol, chunks=(5, 3, 4))
    with dask.config.set(scheduler="threads"):
        a, ma = sample(d, pts)
    with dask.config.set(scheduler="synchronous"):
        b, mb = sample(d, pts)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ma, mb)


def test_memory_budget_batches_give_same_values(rng):
    vol = random_volume(rng, (16, 16, 16), "float32")
    pts = rng.uniform(-1, 17, size=(2000, 3))
    d = da.from_array(vol, chunks=4)
    full, m_full = sample(d, pts)
    small, m_small = sample(d, pts, memory_budget=4 * 4**3 * 4 + 2000 * 9)
    ref, inside = reference(vol, pts, 1)
    assert_close(small, ref)
    np.testing.assert_array_equal(m_small, inside)
    assert_close(full, ref)
    np.testing.assert_array_equal(m_full, inside)


def test_budget_smaller_than_a_chunk_or_output(rng):
    d = da.from_array(random_volume(rng, (8, 8, 8), "float32"), chunks=4)
    pts = rng.uniform(0, 7, size=(10, 3))
    with pytest.raises(ValueError, match="too small"):
        sample(d, pts, memory_budget=2 * 4**3 * 4 - 1)
    with pytest.raises(ValueError, match="sample fewer points"):
        sample(d, rng.uniform(0, 7, size=(1000, 3)), memory_budget=1000)


def test_zarr_chunked_along_channels(rng):
    vol = random_volume(rng, (5, 6, 7, 3), "uint16")
    z = zarr.create_array(
        store=zarr.storage.MemoryStore(), shape=vol.shape, chunks=(2, 3, 2, 1), dtype=vol.dtype
    )
    z[...] = vol
    pts = _special_points((5, 6, 7), (2, 3, 2), rng, 60)
    for order in (0, 1):
        values, mask = sample(z, pts, order=order)
        ref, inside = reference(vol, pts, order)
        np.testing.assert_array_equal(mask, inside)
        assert_close(values, ref)
