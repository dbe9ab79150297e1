"""Height-field surfaces from labels and images (methods §9.3) against a known sheet z = h(y, x).

References are the analytic height field and scipy (quadrature, map_coordinates), never our
own output.
"""

import dask.array as da
import numpy as np
import pytest
from scipy import integrate

import napari_curved_sections as ncs
from napari_curved_sections.geometry import (
    HeightFieldSurface,
    height_field_from_image,
    height_field_from_labels,
)

SCALE = (2.0, 0.5, 0.7)  # anisotropic: coarse along z
SHAPE = (40, 120, 100)


def h(y, x):
    """The sheet's world z over world (y, x)."""
    return 30.0 + 8.0 * np.sin(y / 15.0) * np.cos(x / 20.0)


def h_y(y, x):
    return 8.0 / 15.0 * np.cos(y / 15.0) * np.cos(x / 20.0)


def _world_grid(shape=SHAPE, scale=SCALE):
    z = np.arange(shape[0])[:, None, None] * scale[0]
    y = np.arange(shape[1])[None, :, None] * scale[1]
    x = np.arange(shape[2])[None, None, :] * scale[2]
    return z, y, x


def labels_volume(seed=0, noise=0.3, label=3, shape=SHAPE, scale=SCALE):
    """Label ``label`` below the sheet (z >= h), the boundary ragged by voxel noise."""
    rng = np.random.default_rng(seed)
    z, y, x = _world_grid(shape, scale)
    jitter = rng.normal(0.0, noise * scale[0], shape)
    return np.where(z - h(y, x) + jitter >= 0, label, 0).astype(np.uint16)


def image_volume(seed=0, noise=0.1, shape=SHAPE, scale=SCALE):
    """A bright sheet of 1.5 voxels (σ) along z around h, plus Gaussian noise."""
    rng = np.random.default_rng(seed)
    z, y, x = _world_grid(shape, scale)
    sheet = np.exp(-0.5 * ((z - h(y, x)) / (1.5 * scale[0])) ** 2)
    return (sheet + rng.normal(0.0, noise, shape)).astype(np.float32)


def _column_errors(surf, scale=SCALE, shape=SHAPE):
    """Height error in z voxels at every column centre (world positions)."""
    u = np.arange(shape[1]) * scale[1]
    v = np.arange(shape[2]) * scale[2]
    p = surf(u[:, None], v[None, :])
    return (p[..., 0] - h(u[:, None], v[None, :])) / scale[0]


@pytest.fixture(scope="module")
def labels():
    return labels_volume()


def test_labels_surface_is_within_half_a_voxel_of_the_sheet(labels):
    surf = height_field_from_labels(labels, 3, scale=SCALE)
    assert surf.n_holes == 0
    err = _column_errors(surf)
    assert np.abs(err).max() < 0.5
    assert np.median(np.abs(err)) < 0.1
    # lateral parameters are the world coordinates
    p = surf(12.0, 30.1)
    assert p[1] == pytest.approx(12.0) and p[2] == pytest.approx(30.1)


def test_clean_step_is_placed_between_the_voxels():
    z = np.arange(20)[:, None, None]
    lab = np.broadcast_to((z >= 7).astype(np.uint8), (20, 6, 8))
    surf = height_field_from_labels(lab, 1, scale=(0.5, 1, 1), smoothing=0)
    np.testing.assert_allclose(surf.heights, 6.5)
    assert surf(2.0, 3.0)[0] == pytest.approx(6.5 * 0.5)


@pytest.mark.parametrize("chunks", [(8, 32, 32), (40, 50, 17), (5, 120, 100)])
def test_dask_labels_read_column_wise_give_the_numpy_result(labels, chunks):
    ref = height_field_from_labels(labels, 3, scale=SCALE)
    lazy = da.from_array(labels, chunks=chunks)
    surf = height_field_from_labels(lazy, 3, scale=SCALE)
    np.testing.assert_allclose(surf.heights, ref.heights, atol=1e-6)
    total = np.prod([len(c) for c in lazy.chunks])
    assert 0 < surf.info["chunks"] <= total


def test_chunks_beyond_the_boundary_are_never_read():
    # the sheet in the top quarter: a low-side read stops after the chunks holding it
    shape = (64, 32, 32)
    z = np.arange(shape[0])[:, None, None]
    lab = np.broadcast_to((z >= 10).astype(np.uint8), shape)
    lazy = da.from_array(lab, chunks=(8, 16, 16))
    surf = height_field_from_labels(lazy, 1)
    np.testing.assert_allclose(surf.heights, 9.5)
    # z chunks 0 and 1 (the boundary at 9.5 and the smoothing's reach past it) of 8, 4 tiles
    assert surf.info["chunks"] == 2 * 4
    with pytest.raises(ValueError, match="never entered from the high side"):
        height_field_from_labels(lazy, 1, side="high")  # labelled up to the last voxel


def test_zarr_labels(tmp_path, labels):
    zarr = pytest.importorskip("zarr")
    z = zarr.open(
        str(tmp_path / "lab.zarr"),
        mode="w",
        shape=labels.shape,
        chunks=(8, 64, 64),
        dtype=labels.dtype,
    )
    z[:] = labels
    surf = height_field_from_labels(z, 3, scale=SCALE)
    ref = height_field_from_labels(labels, 3, scale=SCALE)
    np.testing.assert_allclose(surf.heights, ref.heights, atol=1e-6)


def test_two_crossings_take_the_side():
    shape = (50, 20, 24)
    z = np.arange(shape[0])[:, None, None]
    slab = np.broadcast_to(((z >= 12) & (z <= 30)).astype(np.uint8) * 2, shape)
    low = height_field_from_labels(slab, 2, smoothing=0)
    high = height_field_from_labels(slab, 2, side="high", smoothing=0)
    np.testing.assert_allclose(low.heights, 11.5)
    np.testing.assert_allclose(high.heights, 30.5)
    # axis 2: the same slab seen along x
    slab_x = np.ascontiguousarray(np.moveaxis(slab, 0, 2))
    side_x = height_field_from_labels(slab_x, 2, axis=2, scale=(1, 1, 0.5), smoothing=0)
    p = side_x(3.0, 4.0)
    assert p[2] == pytest.approx(11.5 * 0.5) and p[0] == 3.0 and p[1] == 4.0


def test_holes_are_masked_not_invented(labels):
    lab = labels.copy()
    lab[:, 40:60, 30:50] = 0  # no label in these columns
    surf = height_field_from_labels(lab, 3, scale=SCALE)
    assert surf.n_holes == 20 * 20
    assert np.isnan(surf.heights[40:60, 30:50]).all()
    u, v = 50 * SCALE[1], 40 * SCALE[2]
    assert not surf.mask(u, v) and surf.mask(10 * SCALE[1], 10 * SCALE[2])
    flat = ncs.flatten(surf, ncs.FlattenSpec(method="parallel", normal=[0, 0, 1]))
    assert flat.info["n_hole_faces"] > 0
    # no flat vertex over the hole
    assert surf.mask(flat.uv[:, 0], flat.uv[:, 1]).all()
    img = ncs.extract_texture(flat, image_volume(), pixel_size=0.5, scale=SCALE)
    # pixels over the hole are outside the mesh: masked, their position NaN
    hole = (
        (img.uv[..., 0] > 41 * SCALE[1])
        & (img.uv[..., 0] < 59 * SCALE[1])
        & (img.uv[..., 1] > 31 * SCALE[2])
        & (img.uv[..., 1] < 49 * SCALE[2])
    )
    assert not hole.any()  # uv is NaN there
    # the hole is a region of masked pixels inside the image
    rad = ncs.flatten(surf, ncs.FlattenSpec(method="radial", dtheta=5.0))
    assert rad.info["n_hole_faces"] > 0
    assert surf.mask(rad.uv[:, 0], rad.uv[:, 1]).all()


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")  # spline kinks
def test_flat_pixels_lie_on_the_sheet_and_keep_arc_length(labels):
    surf = height_field_from_labels(labels, 3, scale=SCALE)
    # planes x = const: sections run along y, their arc length is ∫ sqrt(1 + h_y²) dy
    flat = ncs.flatten_parallel(surf, (30.0, 35.0), normal=[0.0, 0.0, 1.0])
    img = ncs.extract_texture(flat, image_volume(), pixel_size=0.25, scale=SCALE)
    c = img.coords[img.mask]
    err = (c[:, 0] - h(c[:, 1], c[:, 2])) / SCALE[0]
    assert np.abs(err).max() < 0.5
    for line in flat.lines[:: max(len(flat.lines) // 8, 1)]:
        pts, xy = flat.xyz[line], flat.xy[line]
        x0 = pts[:, 2].mean()
        np.testing.assert_allclose(pts[:, 2], x0, atol=1e-9)  # in its plane
        y0, y1 = pts[0, 1], pts[-1, 1]
        flat_len = abs(xy[-1, 1] - xy[0, 1])
        # the fitted surface's section, by quadrature of its own slope: kept exactly
        fitted, _ = integrate.quad(
            lambda y, x0=x0: np.sqrt(1 + surf.derivatives(y, x0)[0][0] ** 2),
            y0,
            y1,
            limit=200,
            epsrel=1e-6,
        )
        assert flat_len == pytest.approx(fitted, rel=1e-3)
        # the true sheet's (the fit smooths it by one z voxel)
        exact, _ = integrate.quad(lambda y, x0=x0: np.sqrt(1 + h_y(y, x0) ** 2), y0, y1, limit=200)
        assert flat_len == pytest.approx(exact, rel=1.5e-2)


def test_bad_label_input(labels):
    with pytest.raises(ValueError, match="label 9 does not occur"):
        height_field_from_labels(labels, 9)
    with pytest.raises(ValueError, match="side must be"):
        height_field_from_labels(labels, 3, side="top")
    with pytest.raises(ValueError, match="axis must be"):
        height_field_from_labels(labels, 3, axis=3)
    with pytest.raises(ValueError, match="integer label"):
        height_field_from_labels(labels, 2.5)
    with pytest.raises(ValueError, match="integer"):
        height_field_from_labels(labels.astype(float), 3)
    with pytest.raises(ValueError, match="never entered from the low side"):
        height_field_from_labels(np.ones((5, 6, 7), np.uint8), 1)


def test_image_surface_median_error_under_half_a_voxel():
    img = image_volume()
    for method, shape in (("max", SHAPE), ("mincost", (40, 60, 50))):  # one max-flow: small
        part = np.ascontiguousarray(img[: shape[0], : shape[1], : shape[2]])
        surf = height_field_from_image(part, scale=SCALE, method=method)
        assert surf.n_holes == 0, method
        err = _column_errors(surf, shape=shape)
        assert np.median(np.abs(err)) < 0.5, method
        assert np.abs(err).max() < 1.0, method


def test_image_columns_without_a_sheet_are_holes():
    img = image_volume()
    rng = np.random.default_rng(1)
    img[:, :, 60:] = rng.normal(0, 0.1, img[:, :, 60:].shape)  # no sheet there
    surf = height_field_from_image(img, scale=SCALE)
    valid = np.isfinite(surf.heights)
    assert valid[:, :55].all()
    assert (~valid[:, 62:]).mean() > 0.99
    with pytest.raises(ValueError, match="no sheet stands out"):
        height_field_from_image(rng.normal(0, 1, SHAPE).astype(np.float32))


def test_image_from_dask_is_the_numpy_result():
    img = image_volume()
    ref = height_field_from_image(img, scale=SCALE)
    surf = height_field_from_image(da.from_array(img, chunks=(16, 40, 50)), scale=SCALE)
    np.testing.assert_allclose(surf.heights, ref.heights, atol=1e-5, equal_nan=True)
    assert surf.info["chunks"] == 3 * 3 * 2  # every chunk exactly once


def test_bad_image_input():
    with pytest.raises(ValueError, match="method must be"):
        height_field_from_image(image_volume(), method="mean")
    with pytest.raises(ValueError, match="mincost"):
        height_field_from_image(np.zeros((200, 200, 200), np.float32), method="mincost")
    with pytest.raises(ValueError, match="scale must be positive"):
        height_field_from_image(image_volume(), scale=(-1, 1, 1))


def test_spline_derivatives_are_analytic():
    n1, n2 = 40, 50
    i, j = np.mgrid[0:n1, 0:n2]
    hh = 10 + 0.002 * (i - 20) ** 3 / 10 + 0.05 * j
    s = HeightFieldSurface(hh, smoothing=0)
    u, v = np.array([7.3, 20.1]), np.array([11.2, 33.9])
    pu, pv, puu, puv, _ = s.derivatives(u, v)
    np.testing.assert_allclose(pu[:, 0], 0.0006 * (u - 20) ** 2, rtol=2e-2)
    np.testing.assert_allclose(pv[:, 0], 0.05, atol=1e-6)
    np.testing.assert_allclose(puu[:, 0], 0.0012 * (u - 20), atol=2e-3)
    np.testing.assert_allclose(puv[:, 0], 0.0, atol=1e-6)
    np.testing.assert_allclose(pu[:, 1:], [[1, 0]] * 2)
    # an affine places the surface: points and derivatives transform together
    rot = np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1.0]])
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rot, (5, 6, 7)
    sa = HeightFieldSurface(hh, smoothing=0, affine=m)
    np.testing.assert_allclose(sa(u, v), s(u, v) @ rot.T + (5, 6, 7))
    np.testing.assert_allclose(sa.derivatives(u, v)[0], pu @ rot.T)
