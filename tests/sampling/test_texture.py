"""extract_texture: values vs scipy at analytic 3D positions, slabs, offsets, pyramids."""

from __future__ import annotations

from types import SimpleNamespace

import dask.array as da
import numpy as np
import pytest
from _sampling_refs import assert_close, flat_plane, plane_frame, random_volume, reference

from napari_curved_sections.sampling import FlatImage, extract_texture

PS = 0.4


def _analytic_positions(img_shape, origin, ps):
    """World position of every pixel centre on the plane of ``flat_plane`` (analytic)."""
    p0, er, ec, _ = plane_frame()
    rows, cols = np.indices(img_shape)
    fy, fx = origin[0] + rows * ps, origin[1] + cols * ps
    return p0 + fy[..., None] * er + fx[..., None] * ec


def _mesh_pixels(shape, origin, ps, height=16.0, width=24.0):
    rows, cols = np.indices(shape)
    fy, fx = origin[0] + rows * ps, origin[1] + cols * ps
    return (fy >= 0) & (fy <= height) & (fx >= 0) & (fx <= width)


@pytest.mark.parametrize("order", [0, 1])
@pytest.mark.parametrize("kind", ["numpy", "dask"])
def test_plane_matches_scipy(rng, order, kind):
    vol = random_volume(rng, (24, 26, 30), "uint16")
    src = vol if kind == "numpy" else da.from_array(vol, chunks=(5, 7, 1))
    flat = flat_plane()
    img = extract_texture(flat, src, pixel_size=PS, order=order, fill_value=7)
    assert isinstance(img, FlatImage)
    np.testing.assert_allclose(img.origin, [PS / 2, PS / 2])
    assert img.data.shape == img.mask.shape == img.face.shape == (40, 60)
    world = _analytic_positions(img.face.shape, img.origin, PS)
    ref, inside = reference(vol, world, order, fill=7)
    on_mesh = img.face >= 0
    np.testing.assert_array_equal(on_mesh, _mesh_pixels(img.face.shape, img.origin, PS))
    np.testing.assert_allclose(img.coords[on_mesh], world[on_mesh], atol=1e-9)
    # the analytic position can differ from ours by rounding; away from the volume border
    # both agree on inside, and the values are equal to 1e-6
    np.testing.assert_array_equal(img.mask, on_mesh & inside)
    assert_close(img.data[img.mask], ref[img.mask])
    assert np.all(img.data[~img.mask] == 7)
    assert not np.isnan(img.data).any()
    assert img.uv.shape == (40, 60, 2) and np.isnan(img.uv[~on_mesh]).all()


def test_rgb_texture(rng):
    vol = random_volume(rng, (24, 26, 30, 3), "uint8")
    img = extract_texture(flat_plane(), da.from_array(vol, chunks=(8, 8, 8, 3)), pixel_size=PS)
    assert img.data.shape == (40, 60, 3)
    world = _analytic_positions(img.face.shape, img.origin, PS)
    ref, _ = reference(vol, world, 1)
    assert_close(img.data[img.mask], ref[img.mask])


@pytest.mark.parametrize("slab", ["mean", "max", "min"])
def test_slab_along_normal(rng, slab):
    vol = random_volume(rng, (24, 26, 30), "float32")
    scale = np.array([0.5, 0.5, 0.5])
    flat = SimpleNamespace(**vars(flat_plane()))
    thickness, offset = 1.2, 0.3
    img = extract_texture(
        flat, vol, pixel_size=PS, scale=scale, thickness=thickness, slab=slab, offset=offset
    )
    _, _, _, normal = plane_frame()
    # the mesh's face normal is (e_row × e_col) up to sign; the flat triangles are CCW in
    # (row, col), so it is +(B - A) × (C - A) = e_row × e_col
    n_layers = int(np.ceil(thickness / 0.5)) + 1
    world = _analytic_positions(img.face.shape, img.origin, PS)
    samples, insides = [], []
    for d in np.linspace(offset - thickness / 2, offset + thickness / 2, n_layers):
        ref, inside = reference(vol, (world + d * normal) / scale, 1)
        samples.append(ref)
        insides.append(inside)
    samples, insides = np.array(samples), np.array(insides)
    on_mesh = img.face >= 0
    full = on_mesh & insides.all(0)
    reducer = {"mean": np.mean, "max": np.max, "min": np.min}[slab]
    assert_close(img.data[full], reducer(samples, axis=0)[full])
    np.testing.assert_allclose(img.coords[on_mesh], (world + offset * normal)[on_mesh], atol=1e-9)


def test_vertex_normals_attribute_is_used(rng):
    vol = random_volume(rng, (24, 26, 30), "float32")
    flat = flat_plane()
    _, _, _, normal = plane_frame()
    flat.normals = np.tile(-normal, (len(flat.xy), 1))
    img = extract_texture(flat, vol, pixel_size=PS, offset=1.0)
    world = _analytic_positions(img.face.shape, img.origin, PS) - normal
    ref, _ = reference(vol, world, 1)
    assert_close(img.data[img.mask], ref[img.mask])


def test_to_world(rng):
    img = extract_texture(flat_plane(), np.zeros((30, 30, 30)), pixel_size=PS)
    rows, cols = np.array([0, 5, 17]), np.array([0, 9, 33])
    np.testing.assert_array_equal(img.to_world(rows, cols), img.coords[rows, cols])
    fr, fc = np.array([0.25, 10.5, 3.75]), np.array([0.5, 7.25, 40.1])
    p0, er, ec, _ = plane_frame()
    fy, fx = img.origin[0] + fr * PS, img.origin[1] + fc * PS
    expected = p0 + fy[:, None] * er + fx[:, None] * ec
    np.testing.assert_allclose(img.to_world(fr, fc), expected, atol=1e-9)
    assert np.isnan(img.to_world(-10.5, 0.5)).all()


def test_pyramid_level_choice(rng):
    vol = random_volume(rng, (32, 32, 32), "float32")
    levels = [vol, vol[::2, ::2, ::2].copy(), vol[::4, ::4, ::4].copy()]
    scale = np.array([0.5, 0.5, 0.5])
    flat = flat_plane()
    for ps, expect in [(0.4, 0), (1.0, 1), (1.5, 1), (2.0, 2), (9.0, 2)]:
        img = extract_texture(flat, levels, pixel_size=ps, scale=scale)
        assert img.level == expect
        world = _analytic_positions(img.face.shape, img.origin, ps)
        ref, _ = reference(levels[expect], world / (scale * 2**expect), 1)
        assert_close(img.data[img.mask], ref[img.mask])
    assert extract_texture(flat, levels, pixel_size=9.0, scale=scale, level=0).level == 0
    with pytest.raises(ValueError, match="level"):
        extract_texture(flat, levels, pixel_size=1.0, level=3)


def test_budget_refusal_names_a_pixel_size_that_fits():
    flat = flat_plane()
    budget = 200_000
    with pytest.raises(ValueError, match=r"pixel_size >= ([0-9.e-]+)") as exc:
        extract_texture(flat, np.zeros((8, 8, 8)), pixel_size=0.05, memory_budget=budget)
    import re

    fit = float(re.search(r"pixel_size >= ([0-9.e-]+)", str(exc.value)).group(1))
    assert fit > 0.05
    img = extract_texture(flat, np.zeros((8, 8, 8)), pixel_size=fit, memory_budget=budget)
    px = img.face.size
    assert px * (8 + 24 + 16 + 4 + 1) <= budget
    # a slightly smaller pixel would not have fitted: the hint is tight (within 5 %)
    with pytest.raises(ValueError):
        extract_texture(flat, np.zeros((8, 8, 8)), pixel_size=fit / 1.05, memory_budget=budget)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pixel_size": 0}, "pixel_size"),
        ({"pixel_size": -1.0}, "pixel_size"),
        ({"pixel_size": np.nan}, "pixel_size"),
        ({"pixel_size": np.inf}, "pixel_size"),
        ({"pixel_size": 1, "slab": "median"}, "slab"),
        ({"pixel_size": 1, "order": 3}, "order"),
        ({"pixel_size": 1, "thickness": -1}, "thickness"),
        ({"pixel_size": 1, "offset": np.nan}, "offset"),
        ({"pixel_size": 1, "scale": (1, 1)}, "scale"),
        ({"pixel_size": 1, "affine": np.eye(3)[:2]}, "affine"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        extract_texture(flat_plane(), np.zeros((8, 8, 8)), **kwargs)


@pytest.mark.parametrize("shape", [(8, 8), (2, 2, 2, 2, 2)])
def test_bad_volume(shape):
    with pytest.raises(ValueError, match="3D"):
        extract_texture(flat_plane(), np.zeros(shape), pixel_size=1)


def test_bad_flat():
    with pytest.raises(ValueError, match="flat"):
        extract_texture(object(), np.zeros((8, 8, 8)), pixel_size=1)
    bad = flat_plane()
    bad.xyz = bad.xyz.copy()
    bad.xyz[0, 0] = np.nan
    with pytest.raises(ValueError, match=r"flat\.xyz"):
        extract_texture(bad, np.zeros((8, 8, 8)), pixel_size=1)
