"""Colour / multichannel volumes: flat images keep the dtype and equal per-channel scipy."""

from __future__ import annotations

import dask.array as da
import numpy as np
import pytest
from _sampling_refs import reference
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from napari_curved_sections import CoonsSurface, FlattenSpec
from napari_curved_sections.flatview import FlatView
from napari_curved_sections.sampling.colour import (
    check_rgb,
    flat_dtype,
    keep_dtype,
    stack_channels,
    vertex_colours,
)

SCALE = np.array([1.5, 1.0, 1.0])


def colour_field(shape=(30, 40, 48)):
    """A known smooth colour field (R from z, G from y and x, B from x) plus texture."""
    z, y, x = np.indices(shape, dtype=float)
    r = 40 + 200 * z / shape[0]
    g = 128 + 100 * np.sin(y / 4.0) * np.cos(x / 6.0)
    b = 255 * (x / (shape[2] - 1)) ** 2
    return np.clip(np.rint(np.stack([r, g, b], axis=-1)), 0, 255).astype(np.uint8)


def surface():
    rows = [
        np.array([[z, 14 + 4 * np.sin(x / 8), x] for x in np.linspace(4, 44, 6)])
        for z in (6.0, 18.0, 30.0, 40.0)
    ]
    return CoonsSurface(rows)


def per_channel_reference(vol, world, order=1):
    return reference(vol, world / SCALE, order)


@pytest.mark.parametrize("kind", ["numpy", "dask"])
@pytest.mark.parametrize("order", [0, 1])
def test_rgb_flat_view_is_uint8_and_equals_scipy_per_channel(kind, order):
    vol = colour_field()
    src = vol if kind == "numpy" else da.from_array(vol, chunks=(7, 9, 11, 3))
    view = FlatView(surface(), src, scale=SCALE, spec=FlattenSpec(pixel_size=0.7, order=order))
    img = view.render().image
    assert img.data.dtype == np.uint8 and img.data.shape == (*img.shape, 3)
    ref, inside = per_channel_reference(vol, img.coords[img.mask], order)
    assert inside.all()
    diff = np.abs(img.data[img.mask].astype(float) - ref)
    # trilinear values are rounded to the nearest integer; nearest samples are exact
    assert diff.max() <= (0.5 + 1e-9 if order == 1 else 0.0)
    assert (img.data[~img.mask] == 0).all()


def test_rgb_preview_frame_keeps_the_dtype():
    view = FlatView(surface(), colour_field(), scale=SCALE, spec=FlattenSpec(pixel_size=0.7))
    frame = view.render(preview=True)
    assert frame.image.data.dtype == np.uint8
    exact = view.render().image
    both = exact.mask & frame.image.mask
    # the atlas lookup is an approximation of the exact sampling: a few grey levels
    err = np.abs(frame.image.data[both].astype(int) - exact.data[both].astype(int))
    assert np.median(err) <= 3


@pytest.mark.parametrize("slab", ["mean", "max", "min"])
def test_rgb_slab_is_per_channel(slab):
    vol = colour_field()
    # a plane y = 15 (two straight boundary curves): the normal is ±y, so the slab layers
    # sit at y = 15 + linspace(-t/2, t/2, ceil(t / 1 voxel) + 1) whatever the sign
    rows = [np.array([[z, 15.0, x] for x in np.linspace(5, 40, 4)]) for z in (9.0, 30.0)]
    t = 3.0
    spec = FlattenSpec(pixel_size=0.8, thickness=t, slab=slab)
    img = FlatView(CoonsSurface(rows), vol, scale=SCALE, spec=spec).render().image
    assert img.data.dtype == np.uint8
    world = img.coords[img.mask]
    assert np.allclose(world[:, 1], 15.0)
    layers = []
    for d in np.linspace(-t / 2, t / 2, int(np.ceil(t / 1.0)) + 1):
        ref, inside = per_channel_reference(vol, world + [0.0, d, 0.0])
        assert inside.all()
        layers.append(ref)
    expect = {"mean": np.mean, "max": np.max, "min": np.min}[slab](layers, axis=0)
    assert np.abs(img.data[img.mask] - expect).max() <= 0.5 + 1e-9


def test_multichannel_uint16_keeps_dtype_and_float_stays_float():
    rng = np.random.default_rng(3)
    vol16 = rng.integers(0, 60000, size=(20, 24, 26, 2), dtype=np.uint16)
    rows = [np.array([[z, 10.0, x] for x in np.linspace(3, 22, 4)]) for z in (4.0, 10.0, 16.0)]
    view = FlatView(CoonsSurface(rows), vol16, spec=FlattenSpec(pixel_size=0.9))
    img = view.render().image
    assert img.data.dtype == np.uint16 and img.data.shape[-1] == 2
    ref, _ = reference(vol16, img.coords[img.mask], 1)
    assert np.abs(img.data[img.mask] - ref).max() <= 0.5 + 1e-9
    volf = vol16.astype(np.float32)
    imgf = FlatView(CoonsSurface(rows), volf, spec=FlattenSpec(pixel_size=0.9)).render().image
    assert imgf.data.dtype == np.float64
    assert flat_dtype(vol16[..., 0]) is None  # scalar volumes keep the float samples


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.float64, st.integers(1, 40), elements=st.floats(-1e4, 1e4)),
    st.sampled_from([np.uint8, np.uint16, np.int16, np.int32]),
)
def test_keep_dtype_is_nearest_representable(x, dtype):
    out = keep_dtype(x, dtype)
    info = np.iinfo(dtype)
    assert out.dtype == dtype
    clipped = np.clip(x, info.min, info.max)
    # the nearest integer in range: no representable value is closer
    assert (np.abs(out.astype(float) - clipped) <= 0.5).all()


def test_vertex_colours_follow_contrast_limits():
    vals = np.array([[0, 128, 255], [10, 20, 30], [300, -5, 64]], float)
    c = vertex_colours(vals, (0, 255))
    assert c.shape == (3, 4) and c.dtype == np.float32
    np.testing.assert_allclose(c[:, 3], 1.0)
    np.testing.assert_allclose(c[0, :3], [0, 128 / 255, 1.0], rtol=1e-6)
    np.testing.assert_allclose(c[2, :3], [1.0, 0.0, 64 / 255], rtol=1e-6)  # clipped
    half = vertex_colours(vals, (0, 255), gamma=2.0, mask=[True, False, True])
    np.testing.assert_allclose(half[0, 1], (128 / 255) ** 2, rtol=1e-6)
    np.testing.assert_array_equal(half[1, :3], 0.0)
    with pytest.raises(ValueError, match="R, G, B"):
        vertex_colours(vals[:, :2], (0, 255))


def test_bad_colour_input_is_refused_with_a_message():
    with pytest.raises(ValueError, match=r"4 channels.*RGB needs exactly 3"):
        check_rgb((10, 10, 10, 4))
    with pytest.raises(ValueError, match="colour axis last"):
        check_rgb((10, 10, 10))
    a = np.zeros((5, 6, 7), np.uint8)
    with pytest.raises(ValueError, match=r"same dtype.*'b' uint16"):
        stack_channels([a, a.astype(np.uint16)], ["a", "b"])
    with pytest.raises(ValueError, match="same shape"):
        stack_channels([a, a[:4]])
    with pytest.raises(ValueError, match="3D volume"):
        stack_channels([np.zeros((3, 5, 6, 7), np.uint8)])
    stacked = stack_channels([a, da.from_array(a + 1)])
    assert isinstance(stacked, da.Array) and stacked.shape == (5, 6, 7, 2)
    np.testing.assert_array_equal(np.asarray(stacked)[..., 1], 1)
