"""surface_texture and texture_from_atlas against analytic values on a linear field."""

from __future__ import annotations

import dask.array as da
import numpy as np
import pytest
from _sampling_refs import flat_plane, plane_frame

from napari_curved_sections.sampling import SurfaceTexture, surface_texture, texture_from_atlas

SHAPE = (30, 32, 34)


def linear(p):
    """A linear field of world (= voxel) positions; trilinear sampling is exact on it."""
    p = np.asarray(p, float)
    return 2.0 * p[..., 0] + 3.0 * p[..., 1] - 1.0 * p[..., 2] + 5.0


def linear_volume():
    z, y, x = np.meshgrid(*(np.arange(n, dtype=float) for n in SHAPE), indexing="ij")
    return linear(np.stack([z, y, x], -1))


class PlaneSurface:
    """σ(u, v) = p0 + 16 u e_row + 24 v e_col on [0, 1]²: the plane of ``flat_plane``."""

    u_range = (0.0, 1.0)
    v_range = (0.0, 1.0)

    def __call__(self, u, v):
        p0, er, ec, _ = plane_frame()
        u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
        return p0 + (16 * u)[..., None] * er + (24 * v)[..., None] * ec

    def mesh(self, nu, nv):
        u, v = np.meshgrid(np.linspace(0, 1, nu), np.linspace(0, 1, nv), indexing="ij")
        idx = np.arange(nu * nv).reshape(nu, nv)
        a, b, c, d = (
            idx[:-1, :-1].ravel(),
            idx[1:, :-1].ravel(),
            idx[1:, 1:].ravel(),
            idx[:-1, 1:].ravel(),
        )
        faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
        uv = np.stack([u.ravel(), v.ravel()], 1)
        return self(uv[:, 0], uv[:, 1]), faces, uv


def _texel_centres(hu, hv):
    return (np.arange(hu) + 0.5) / hu, (np.arange(hv) + 0.5) / hv


@pytest.mark.parametrize("kind", ["numpy", "dask"])
def test_surface_values_and_atlas(kind):
    vol = linear_volume()
    src = vol if kind == "numpy" else da.from_array(vol, chunks=7)
    surf = PlaneSurface()
    tex = surface_texture(surf, src, atlas_shape=(20, 30))
    assert isinstance(tex, SurfaceTexture)
    assert tex.mask.all()
    np.testing.assert_allclose(tex.values, linear(tex.vertices), rtol=1e-12)
    uc, vc = _texel_centres(20, 30)
    expected = linear(surf(uc[:, None], vc[None, :]))
    np.testing.assert_allclose(tex.atlas, expected, rtol=1e-12)
    assert tex.atlas_mask.all()
    assert len(tex.vertices) >= 33 * 33


def test_mesh_atlas_by_rasterizing_uv():
    vol = linear_volume()
    surf = PlaneSurface()
    vertices, faces, uv = surf.mesh(5, 7)
    tex = surface_texture((vertices, faces, uv), vol, atlas_shape=(20, 30))
    uc, vc = _texel_centres(20, 30)
    np.testing.assert_allclose(tex.atlas, linear(surf(uc[:, None], vc[None, :])), rtol=1e-12)
    values_only = surface_texture((vertices, faces), vol)
    assert values_only.atlas is None and values_only.texcoords is None
    np.testing.assert_allclose(values_only.values, linear(vertices), rtol=1e-12)
    with pytest.raises(ValueError, match="uv"):
        surface_texture((vertices, faces), vol, atlas_shape=(4, 4))


def test_texcoords_hit_the_right_texel_through_napari_flip():
    """Simulate what napari does: flipud(texture), then GL (s, t) → texel (row, col)."""
    rng = np.random.default_rng(0)
    hu, hv = 12, 17
    tex = surface_texture(PlaneSurface(), rng.random(SHAPE), atlas_shape=(hu, hv))
    gl = np.flipud(tex.atlas)
    uc, vc = _texel_centres(hu, hv)
    i, j = 5, 11
    tc = tex.texcoords[:1].copy()
    # texcoords of the parameter point at texel (i, j)'s centre, by the same formula
    from napari_curved_sections.sampling.atlas import texcoords_for

    s, t = texcoords_for(np.array([[uc[i], vc[j]]]), (0, 1), (0, 1))[0]
    col, row = int(np.floor(s * hv)), int(np.floor(t * hu))
    assert gl[row, col] == tex.atlas[i, j]
    assert np.all((tex.texcoords >= 0) & (tex.texcoords <= 1)) and tc.shape == (1, 2)


def test_texture_from_atlas_matches_direct_extraction():
    vol = linear_volume()
    surf = PlaneSurface()
    tex = surface_texture(surf, vol, atlas_shape=(64, 96))
    flat = flat_plane()
    img = texture_from_atlas(flat, tex, pixel_size=0.4)
    p0, er, ec, _ = plane_frame()
    rows, cols = np.indices(img.face.shape)
    fy, fx = img.origin[0] + rows * 0.4, img.origin[1] + cols * 0.4
    expected = linear(p0 + fy[..., None] * er + fx[..., None] * ec)
    # bilinear lookup of a linear field is exact except in the half-texel edge band
    interior = (
        img.mask
        & (fy > 0.5 * 16 / 64)
        & (fy < 16 - 0.5 * 16 / 64)
        & (fx > 0.5 * 24 / 96)
        & (fx < 24 - 0.5 * 24 / 96)
    )
    assert interior.sum() > 0.8 * img.mask.sum()
    np.testing.assert_allclose(img.data[interior], expected[interior], rtol=1e-10)
    assert np.all(img.data[~img.mask] == 0)
    # a plain array atlas with explicit ranges gives the same
    img2 = texture_from_atlas(flat, tex.atlas, pixel_size=0.4, u_range=(0, 1), v_range=(0, 1))
    np.testing.assert_allclose(img2.data[interior], img.data[interior])


def test_atlas_mask_outside_volume():
    vol = np.ones((10, 10, 10))
    tex = surface_texture(PlaneSurface(), vol, atlas_shape=(16, 16), fill_value=-1)
    assert not tex.atlas_mask.all() and tex.atlas_mask.any()
    assert np.all(tex.atlas[~tex.atlas_mask] == -1)
    img = texture_from_atlas(flat_plane(), tex, pixel_size=0.5, fill_value=-2)
    assert np.all(img.data[~img.mask] == -2) and np.all(img.data[img.mask] == 1)


def test_bad_atlas_arguments():
    with pytest.raises(ValueError, match="atlas_shape"):
        surface_texture(PlaneSurface(), np.zeros(SHAPE), atlas_shape=(0, 4))
    with pytest.raises(ValueError, match="surface_or_mesh"):
        surface_texture(np.zeros((4, 3)), np.zeros(SHAPE))
    with pytest.raises(ValueError, match="pixel_size"):
        texture_from_atlas(flat_plane(), np.zeros((4, 4)), pixel_size=-1)


def test_pyramid_levels_follow_mesh_and_texel_size():
    vol = linear_volume()
    levels = [vol, vol[::2, ::2, ::2].copy()]
    surf = PlaneSurface()
    # 16 x 24 world units: 8 x 12 texels are 2 units apart, so level 1 (2-unit voxels)
    coarse = surface_texture(surf, levels, atlas_shape=(8, 12))
    assert coarse.atlas_level == 1 and coarse.level == 0
    uc, vc = _texel_centres(8, 12)
    expected = linear(surf(uc[:, None], vc[None, :]))
    # level-1 voxel j is level-0 voxel 2j; the field is linear, so sampling is exact
    np.testing.assert_allclose(
        coarse.atlas[coarse.atlas_mask], expected[coarse.atlas_mask], rtol=1e-12
    )
    fine = surface_texture(surf, levels, atlas_shape=(64, 96))
    assert fine.atlas_level == 0
    np.testing.assert_allclose(fine.values, linear(fine.vertices), rtol=1e-12)
