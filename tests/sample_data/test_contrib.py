"""The sample-data contributions: LayerDataTuples and loading through the npe2 manifest."""

import numpy as np
import pytest

from napari_curved_sections.plugin.metadata import role_of
from napari_curved_sections.plugin.samples import wait_for_sample
from napari_curved_sections.sample_data import make_phantom
from napari_curved_sections.sample_data._contrib import (
    MARKER_ROLE,
    METADATA_KEY,
    large_phantom,
    small_phantom,
)


def test_small_layer_data_tuples():
    tuples = small_phantom()
    p = make_phantom("small")
    kinds = [t[2] for t in tuples]
    assert kinds[:2] == ["image", "labels"]
    # per curve: its spline display (shown at once), then its points
    assert kinds[2:] == ["shapes", "points"] * len(p.curves)
    data, kw, _ = tuples[0]
    assert data.shape == p.levels[0].shape and not kw["multiscale"]
    np.testing.assert_allclose(kw["scale"], p.scale)
    points = tuples[3::2]
    for data, kw, _ in points:
        assert data.shape[1] == 3 and kw["ndim"] == 3
        assert kw["metadata"][METADATA_KEY]["role"] == MARKER_ROLE
    for (spline, skw, _), (pts, kw, _) in zip(tuples[2::2], points, strict=True):
        assert skw["metadata"][METADATA_KEY]["curve_layer"] == kw["name"]
        (path,) = spline
        # the spline interpolates the points: each lies on the path within its tolerance
        d = np.linalg.norm(pts[:, None, :] - path[None], axis=-1).min(axis=1)
        assert d.max() < 1.0
    colours = [kw["face_color"] for _, kw, _ in points]
    assert len(set(colours)) == len(colours)


def test_large_layer_data_tuples_are_lazy_pyramids():
    tuples = large_phantom()
    levels, kw, _ = tuples[0]
    assert kw["multiscale"] and len(levels) >= 4
    assert levels[0].nbytes >= 10e9
    for lvl, arr in enumerate(levels):  # 2x downsampled per level, every axis
        assert arr.shape == tuple(-(-s // 2**lvl) for s in levels[0].shape)
    assert tuples[1][1]["multiscale"] and len(tuples[1][0]) == len(levels)


@pytest.fixture
def viewer(make_napari_viewer):
    return make_napari_viewer(show=True)


def test_open_sample_through_manifest(viewer):
    p = make_phantom("small")
    viewer.open_sample("napari-curved-sections", "phantom_small")
    wait_for_sample(viewer)  # the labels and curves come one per event-loop turn
    ct = viewer.layers["phantom CT"]
    labels = viewer.layers["phantom labels"]
    np.testing.assert_allclose(ct.scale, p.scale)
    np.testing.assert_allclose(labels.scale, p.scale)
    np.testing.assert_allclose(ct.translate, p.translate)
    assert ct.data.shape == p.levels[0].shape
    assert not labels.visible
    # the features table names each label id
    names = dict(zip(labels.features["index"], labels.features["structure"], strict=True))
    assert names == p.label_names
    for name, pts in p.curves.items():
        layer = viewer.layers[f"{name} curve"]
        np.testing.assert_allclose(layer.data, pts)
        assert layer.metadata[METADATA_KEY]["role"] == MARKER_ROLE
    # the splines show at once; adopted by the plugin, no extra layer per curve
    n_layers = len(viewer.layers)
    assert sum(role_of(ly) == "curve_display" for ly in viewer.layers) == len(p.curves)
    from napari_curved_sections.plugin.viewer_api import curve_manager

    mgr = curve_manager(viewer)
    assert len(viewer.layers) == n_layers + 1  # the shared slice-crossings layer only
    for name in p.curves:
        assert (
            mgr.display_layer(viewer.layers[f"{name} curve"])
            is viewer.layers[f"{name} curve · spline"]
        )
    # the value under a curve point is the phantom's value there (world → voxel mapping)
    point = p.curves["aorta"][3]
    idx = tuple(np.round((point - p.translate) / p.scale).astype(int))
    viewer.dims.set_point(range(3), point)
    assert ct.get_value(point, world=True) == p.levels[0][idx].compute()
