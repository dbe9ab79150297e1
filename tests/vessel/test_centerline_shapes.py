"""centerline_from_labels on the shapes 3D thinning used to lose: even widths, rings,
loops; and on chunked labels, which are read a chunk at a time (only the label's box held)."""

import tracemalloc
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("skimage")
pytest.importorskip("skan")

from napari_curved_sections.vessel import centerline_from_labels


@settings(max_examples=16)
@given(width=st.integers(1, 8), height=st.integers(1, 8), axis=st.integers(0, 2))
def test_straight_bars_of_any_width_give_their_axis(width, height, axis):
    m = np.zeros((height + 6, width + 6, 40), np.uint8)
    m[3 : 3 + height, 3 : 3 + width, 2:38] = 1
    m = np.moveaxis(m, 2, axis)
    c = centerline_from_labels(m, 1)
    centre = [3 + (height - 1) / 2, 3 + (width - 1) / 2]  # the bar's analytic middle
    across = np.delete(c.points, axis, axis=1)
    np.testing.assert_allclose(across, np.broadcast_to(centre, across.shape), atol=1e-6)
    assert c.length > 34 - 2.5 * max(width, height)  # the bar less its thinned, trimmed ends


@pytest.mark.parametrize("radius", [2, 3, 4, 6])
@pytest.mark.parametrize("even", [True, False])
def test_round_tubes_of_even_and_odd_diameter(radius, even):
    n = 2 * radius + 10
    z, y = np.mgrid[:n, :n]
    c0 = radius + (4.5 if even else 5.0)  # between voxels: an even diameter
    m = np.zeros((n, n, 40), np.uint8)
    m[(z - c0) ** 2 + (y - c0) ** 2 <= radius**2, 2:38] = 1
    c = centerline_from_labels(m, 1)
    np.testing.assert_allclose(c.points[:, :2], c0, atol=0.25)


def _torus(R=20.0, r=4.0):
    z, y, x = np.mgrid[:16, :60, :60]
    q = np.hypot(y - 29.5, x - 29.5)
    return ((q - R) ** 2 + (z - 7.5) ** 2 <= r * r).astype(np.uint8)


def test_a_ring_is_followed_all_the_way_round_and_reported():
    with pytest.warns(UserWarning, match="is a ring"):
        c = centerline_from_labels(_torus(), 1)
    assert c.length == pytest.approx(2 * np.pi * 20.0, rel=0.03)  # not half the ring
    radius = np.hypot(c.points[:, 1] - 29.5, c.points[:, 2] - 29.5)
    np.testing.assert_allclose(radius, 20.0, atol=0.75)


def test_a_ring_with_a_branch_reports_its_loop():
    m = _torus()
    m[6:10, 28:32, 49:60] = 1  # a spur sticking out of the ring
    m[6:10, 28:32, 0:11] = 1
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        centerline_from_labels(m, 1)
    assert any("loop" in str(w.message) or "ring" in str(w.message) for w in caught)


def test_straight_tubes_report_no_loop():
    m = np.zeros((14, 14, 40), np.uint8)
    m[3:11, 3:11, 2:38] = 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        centerline_from_labels(m, 1)


def test_chunked_labels_are_read_a_chunk_at_a_time():
    zarr = pytest.importorskip("zarr")
    lab = zarr.create_array(
        store=zarr.storage.MemoryStore(), shape=(1024,) * 3, chunks=(128,) * 3, dtype="u1"
    )
    lab[100:108, 100:108, 100:200] = 1  # one small tube in a 1 GiB volume
    tracemalloc.start()
    try:
        c = centerline_from_labels(lab, 1)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 300 * 2**20, peak  # one chunk (2 MiB) and the tube's box, not 1 GiB
    np.testing.assert_allclose(c.points[:, :2], 103.5, atol=1e-6)


def test_dask_labels_give_the_numpy_result():
    da = pytest.importorskip("dask.array")
    m = np.zeros((40, 48, 56), np.uint8)
    m[10:16, 20:26, 5:50] = 3
    a = centerline_from_labels(m, 3)
    b = centerline_from_labels(da.from_array(m, chunks=(16, 16, 16)), 3)
    np.testing.assert_allclose(a.points, b.points)
    with pytest.raises(ValueError, match=r"label 7 does not occur.*values present: 0, 3"):
        centerline_from_labels(da.from_array(m, chunks=(16, 16, 16)), 7)


def test_a_dask_labels_array_of_one_1gib_chunk_is_read_in_pieces():
    zarr = pytest.importorskip("zarr")
    da = pytest.importorskip("dask.array")
    store = zarr.create_array(
        store=zarr.storage.MemoryStore(), shape=(1024,) * 3, chunks=(128,) * 3, dtype="u1"
    )
    store[100:108, 100:108, 100:200] = 1
    lab = da.from_zarr(store, chunks=(1024,) * 3)  # one dask chunk: the whole 1 GiB
    tracemalloc.start()
    try:
        c = centerline_from_labels(lab, 1)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 300 * 2**20, peak  # was 2 GiB (MemoryError under a 2 GiB cap)
    np.testing.assert_allclose(c.points[:, :2], 103.5, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(
    shape=st.tuples(*[st.integers(1, 300)] * 3),
    chunks=st.tuples(*[st.integers(1, 300)] * 3),
    itemsize=st.sampled_from([1, 2, 4, 8]),
    bound=st.integers(1, 2**16),
)
def test_read_pieces_tile_the_chunks_and_fit_the_bound(shape, chunks, itemsize, bound):
    from napari_curved_sections.vessel import centerline as mod

    class Arr:  # a zarr-like array: a shape, one chunk shape, a dtype
        pass

    arr = Arr()
    arr.shape, arr.chunks, arr.dtype = shape, chunks, np.dtype(f"u{itemsize}")
    old, mod._READ_BYTES = mod._READ_BYTES, bound
    try:
        sizes = mod._read_chunks(arr)
    finally:
        mod._READ_BYTES = old
    for n, c, axis in zip(shape, chunks, sizes, strict=True):
        assert sum(axis) == n and min(axis) >= 1
        edges = set(np.cumsum(axis).tolist())
        assert set(range(min(c, n), n, c)) <= edges  # every chunk boundary kept
    biggest = np.prod([max(a) for a in sizes]) * itemsize
    assert biggest <= max(bound, itemsize)


@settings(max_examples=10, deadline=None)
@given(
    chunks=st.tuples(*[st.integers(8, 40)] * 3),
    bound=st.sampled_from([4096, 16384, 2**20]),
    dtype=st.sampled_from(["u1", "i2", "u4", "i8"]),
)
def test_dask_labels_in_any_chunks_and_pieces_give_the_numpy_result(chunks, bound, dtype):
    da = pytest.importorskip("dask.array")
    from napari_curved_sections.vessel import centerline as mod

    m = np.zeros((30, 34, 40), dtype)
    m[8:14, 12:18, 4:36] = 5
    m[0:3, 0:3, 0:3] = 2  # another label, elsewhere
    want = centerline_from_labels(m, 5)
    old, mod._READ_BYTES = mod._READ_BYTES, bound
    try:
        got = centerline_from_labels(da.from_array(m, chunks=chunks), 5)
    finally:
        mod._READ_BYTES = old
    np.testing.assert_allclose(got.points, want.points, atol=1e-9)
