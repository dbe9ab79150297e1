import numpy as np
import pytest

from napari_curved_sections import (
    CoonsSurface,
    FlattenSpec,
    RuledSurface,
    distortion,
    extract_texture,
    flatten_parallel,
    flatten_radial,
    optimal_plane,
)
from napari_curved_sections.flatview import FlatView


def volume_and_surface():
    z, y, x = np.mgrid[0:40, 0:50, 0:60]
    vol = (np.sin(x / 5.0) + np.cos(y / 7.0) + z / 40.0).astype(np.float32)
    scale = (1.5, 1.0, 1.0)
    curves = [
        np.array([[zz, 20 + 5 * np.sin(xx / 12), xx] for xx in np.linspace(5, 55, 6)])
        for zz in (6.0, 18.0, 30.0, 42.0, 54.0)
    ]
    return vol, scale, CoonsSurface(curves)


@pytest.mark.parametrize("method", ["parallel", "radial", "bennis"])
def test_drag_replay_final_equals_fresh_flatten_and_extract(method):
    vol, scale, surf = volume_and_surface()
    view = FlatView(surf, vol, scale=scale, spec=FlattenSpec(method=method, pixel_size=1.0))
    for focus in [(0.3, 1.0), (0.5, 2.0), (0.7, 2.5)]:
        frame = view.render(preview=True, focus=focus)
        assert frame.preview and frame.image.mask.any()
        assert np.isfinite(frame.image.data[frame.image.mask]).all()
    final = view.render(focus=(0.6, 2.2))
    if method == "parallel":
        fresh = flatten_parallel(surf, (0.6, 2.2), normal=optimal_plane(surf))
    elif method == "radial":
        fresh = flatten_radial(surf, (0.6, 2.2))
    else:
        from napari_curved_sections import flatten_bennis

        fresh = flatten_bennis(surf, (0.6, 2.2))
    ref = extract_texture(fresh, vol, pixel_size=1.0, scale=scale)
    np.testing.assert_array_equal(final.image.mask, ref.mask)
    np.testing.assert_allclose(final.image.data, ref.data, rtol=1e-12, atol=1e-12)
    assert final.distortion.mean == pytest.approx(distortion(fresh).mean, rel=1e-12)
    assert np.isfinite(final.display_distortion).all()
    assert (final.display_distortion >= 1.0 - 1e-9).all()
    # the one meaning of a distortion map: D per pixel, NaN off the mesh
    on = final.image.face >= 0
    np.testing.assert_array_equal(
        final.distortion_map[on], final.distortion.per_face[final.image.face[on]]
    )
    assert np.isnan(final.distortion_map[~on]).all()


def test_preview_texture_is_close_to_the_volume():
    vol, scale, surf = volume_and_surface()
    view = FlatView(surf, vol, scale=scale, spec=FlattenSpec(pixel_size=1.0))
    exact = view.render()
    prev = view.render(preview=True)
    both = exact.image.mask & prev.image.mask
    assert both.mean() > 0.5 * exact.image.mask.mean()
    # the atlas is sampled at about the pixel size: bilinear lookups agree to a few %
    err = np.abs(exact.image.data[both] - prev.image.data[both])
    assert np.median(err) < 0.05 * np.ptp(vol)


def test_ruled_view_is_isometric():
    vol, scale, _ = volume_and_surface()
    curve = np.array([[10, 20, 5], [14, 30, 25], [12, 22, 45], [16, 28, 55]], float)
    view = FlatView(RuledSurface(curve, 20.0), vol, scale=scale, spec=FlattenSpec(method="ruled"))
    res = view.render()
    assert res.distortion.max == pytest.approx(1.0, abs=1e-6)
    assert res.n_flipped == 0


def test_bad_settings():
    vol, _scale, surf = volume_and_surface()
    with pytest.raises(ValueError, match="method"):
        FlattenSpec(method="mercator")
    with pytest.raises(ValueError, match="RuledSurface"):
        FlatView(surf, vol, spec=FlattenSpec(method="ruled"))
