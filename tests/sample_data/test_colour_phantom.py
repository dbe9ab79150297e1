"""The colour phantom: chunks equal the point evaluation, the sample opens as RGB, and a
surface on it is coloured with the aorta's red (the colour path through the plugin)."""

import numpy as np
import pytest

from napari_curved_sections.plugin.samples import wait_for_sample
from napari_curved_sections.sample_data import LABEL_NAMES, make_phantom
from napari_curved_sections.sample_data._contrib import colour_phantom
from napari_curved_sections.sample_data.colour import LABEL_COLOURS, colour_levels, evaluate_rgb


def test_every_label_has_a_colour_and_they_differ():
    assert set(LABEL_COLOURS) == set(LABEL_NAMES)
    assert len(set(LABEL_COLOURS.values())) == len(LABEL_COLOURS)


def test_chunks_equal_the_point_evaluation():
    p = make_phantom("small")
    rgb = colour_levels(p)[0]
    assert rgb.shape == (*p.levels[0].shape, 3) and rgb.dtype == np.uint8
    # a block across chunk borders through the aorta and the spine
    z0, y0, x0 = 60, 120, 120
    block = rgb[z0 : z0 + 6, y0 : y0 + 20, x0 : x0 + 20].compute()
    idx = np.stack(np.meshgrid(*(np.arange(a, a + n) for a, n in ((z0, 6), (y0, 20), (x0, 20))),
                               indexing="ij"), -1)  # fmt: skip
    world = p.translate + idx * p.scale
    np.testing.assert_array_equal(block, evaluate_rgb(world))
    # the base colours are visible: each label's pixels are its colour shaded by 0.8 .. 1
    labels = p.labels[0][z0 : z0 + 6, y0 : y0 + 20, x0 : x0 + 20].compute()
    for lab in np.unique(labels):
        base = np.array(LABEL_COLOURS[int(lab)], float)
        px = block[labels == lab].astype(float)
        assert (px >= np.floor(0.8 * base) - 0.5).all() and (px <= base + 0.5).all()


def test_sample_tuples_are_rgb():
    tuples = colour_phantom()
    data, kw, kind = tuples[0]
    assert kind == "image" and kw["rgb"] and data.shape[-1] == 3 and data.dtype == np.uint8
    assert "colormap" not in kw
    kinds = [t[2] for t in tuples[1:]]
    assert kinds[0] == "labels" and "points" in kinds  # the curves (and their splines)


@pytest.fixture
def viewer(make_napari_viewer):
    return make_napari_viewer(show=True)


def test_colour_sample_through_manifest_gives_a_red_aorta_surface(viewer):
    from napari_curved_sections.plugin import viewer_api as api

    viewer.open_sample("napari-curved-sections", "phantom_colour")
    wait_for_sample(viewer)  # the labels and curves come one per event-loop turn
    layer = viewer.layers["phantom colour"]
    assert layer.rgb
    link = api.add_ruled_surface(viewer, "aorta curve", layer, width=8.0, theta=90.0)
    colours = np.asarray(link.layer.vertex_colors)
    verts = np.asarray(link.layer.data[0], float)
    # nearest-voxel colours of the phantom (independent of our sampling) around the curve:
    # most of a narrow band around the aorta centreline is the aorta's dark red
    labels = np.asarray(api._layer(viewer, "phantom labels").data)
    p = make_phantom("small")
    idx = np.clip(np.rint((verts - p.translate) / p.scale).astype(int), 0,
                  np.array(labels.shape) - 1)  # fmt: skip
    in_aorta = labels[tuple(idx.T)] == 6
    assert in_aorta.mean() > 0.3
    aorta = np.array(LABEL_COLOURS[6]) / 255.0
    near = np.abs(colours[in_aorta, :3] - aorta).max(axis=1) < 0.12
    assert near.mean() > 0.7


def test_colour_session_round_trip(make_napari_viewer, tmp_path):
    from napari_curved_sections.plugin import viewer_api as api
    from napari_curved_sections.plugin import viewer_api_flat as fa

    v1 = make_napari_viewer(show=True)
    v1.open_sample("napari-curved-sections", "phantom_colour")
    wait_for_sample(v1)
    link = api.add_ruled_surface(v1, "aorta curve", "phantom colour", width=30.0, name="cpr")
    ctl = fa.flatten_surface(v1, link.layer, method="ruled", pixel_size=1.5)
    path = str(tmp_path / "colour.curved.json")
    v1.layers.selection = {link.layer, v1.layers["aorta curve"]}
    assert v1.layers.save(path, selected=True, plugin="napari-curved-sections") == [path]
    v2 = make_napari_viewer(show=True)
    assert v2.open(path, plugin="napari-curved-sections") == []
    vol = v2.layers["phantom colour"]  # reopened from the sample: RGB again
    assert vol.rgb
    new = api.get_link(v2.layers["cpr"])
    np.testing.assert_array_equal(new.layer.vertex_colors, link.layer.vertex_colors)
    ctl2 = fa.flat_views(v2)[0]
    assert ctl2.layers["image"].rgb
    np.testing.assert_array_equal(ctl2.layers["image"].data, ctl.layers["image"].data)
    fa.close_flat_views(v1)
    fa.close_flat_views(v2)
