"""A surface too curved for the method: folded triangles are flagged, never hidden."""

import numpy as np

from napari_curved_sections import CoonsSurface, flatten_bennis
from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa


def _mix(x, y):
    """Bump + saddle height field (the thesis's mixed surface), mm."""
    bump = 25.0 * np.exp(-((x + 45.0) ** 2 + y**2) / 20.0**2)
    saddle = 0.01 * ((x - 30.0) ** 2 - y**2) * 0.5 * (1.0 + np.tanh(x / 15.0))
    return bump + saddle


def test_folded_triangles_are_flagged_on_the_map_and_notified(viewer, notifications):
    xs = np.linspace(-90, 90, 13)
    rows = [np.stack([_mix(xs, y), np.full_like(xs, y), xs], 1) for y in np.linspace(-45, 45, 7)]
    # independent expectation: the core Bennis marching folds this surface over
    assert flatten_bennis(CoonsSurface(rows), (0.5, 3.0)).flipped().any()

    vol = viewer.add_image(
        np.zeros((40, 100, 190), np.float32), translate=(-10.0, -50.0, -95.0), name="vol"
    )
    curves = [api.add_marker_curve(viewer, r, name=f"row {i}") for i, r in enumerate(rows)]
    link = api.add_coons_surface(viewer, curves, vol, name="mix")
    ctl = fa.flatten_surface(viewer, link.layer, method="bennis", focus=(0.5, 3.0))
    try:
        res = ctl.result
        assert res.n_flipped > 0 and res.flipped_map.any()
        # flagged pixels carry more than any honest face's D; the folded overlay shows them
        honest = np.isfinite(res.distortion.per_face) & ~res.flat.flipped()
        assert (
            res.display_distortion[res.flipped_map].min() > res.distortion.per_face[honest].max()
        )
        rgba = np.asarray(ctl.layers["distortion"].data)
        red = (rgba[..., 0] == 1) & (rgba[..., 1] == 0)  # folds are pure red, D is gray
        np.testing.assert_array_equal(red, res.flipped_map)
        assert any("folded-over" in w for w in notifications["warning"]), notifications
        assert ctl.meta("image").n_flipped == res.n_flipped
    finally:
        fa.close_flat_views(viewer)
