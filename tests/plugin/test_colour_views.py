"""RGB volumes end to end in a real viewer: coloured 3D surfaces, uint8 RGB flat views,
status text, slabs, drawn colours; bad colour input refused with nothing added.
References are scipy's map_coordinates per channel at the layers' own 3D points."""

import numpy as np
import pytest
from _plugin_refs import coons_sheet
from scipy import ndimage as ndi

from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa

SCALE = np.array([2.0, 1.0, 1.25])
TRANSLATE = np.array([5.0, -3.0, 2.0])


def colour_volume(shape=(30, 40, 48)):
    """A known colour field: strong red everywhere, green rising with y, blue with x."""
    z, y, x = np.indices(shape, dtype=float)
    r = 190 + 40 * np.sin(z / 4.0)
    g = 20 + 80 * y / shape[1]
    b = 10 + 60 * x / shape[2] + 10 * np.cos(z / 3.0 + y / 5.0)
    return np.clip(np.rint(np.stack([r, g, b], -1)), 0, 255).astype(np.uint8)


def per_channel(vol, world):
    vox = ((np.asarray(world, float) - TRANSLATE) / SCALE).T
    return np.stack(
        [ndi.map_coordinates(vol[..., c].astype(float), vox, order=1) for c in range(3)], -1
    )


@pytest.fixture
def env(make_napari_viewer):
    viewer = make_napari_viewer(show=True)
    vol = viewer.add_image(
        colour_volume(), rgb=True, scale=SCALE, translate=TRANSLATE, name="colour"
    )
    yield viewer, vol
    fa.close_flat_views(viewer)


def test_rgb_surface_vertex_colours_equal_scipy_and_follow_edits(env):
    viewer, vol = env
    curve = api.add_marker_curve(
        viewer, np.array([[31.0, 5.0, 6.0], [31.0, 20.0, 25.0], [31.0, 28.0, 45.0]]), name="c"
    )
    link = api.add_ruled_surface(viewer, curve, vol, width=20.0)
    layer = link.layer
    verts = np.asarray(layer.data[0], float)
    assert layer.data[2].shape == (len(verts),)  # values are scalar: no time axis
    colours = np.asarray(layer.vertex_colors)
    assert colours.shape == (len(verts), 4)
    inside = link.result.mask
    assert inside.mean() > 0.5
    ref = per_channel(vol.data, verts[inside])
    np.testing.assert_allclose(colours[inside, :3] * 255.0, ref, atol=1e-3)
    np.testing.assert_array_equal(colours[~inside, :3], 0.0)
    viewer.dims.ndisplay = 3
    shot = viewer.screenshot(canvas_only=True, flash=False)[..., :3].astype(int)
    reddish = (shot[..., 0] > 120) & (shot[..., 0] > shot[..., 1] + 60)
    assert reddish.mean() > 0.01  # the red surface is drawn in colour
    # live: a curve edit rebuilds the colours for the new vertex count
    curve.data = np.array([[31.0, 5.0, 6.0], [31.0, 12.0, 30.0], [31.0, 30.0, 52.0]])
    assert link.wait(30)
    verts2 = np.asarray(layer.data[0], float)
    colours2 = np.asarray(layer.vertex_colors)
    assert len(colours2) == len(verts2) != len(verts)  # the mesh size changed
    m = link.result.mask
    ref2 = per_channel(vol.data, verts2[m])
    np.testing.assert_allclose(colours2[m, :3] * 255.0, ref2, atol=1e-3)
    # contrast: the colours are stretched like napari draws the RGB image
    vol.contrast_limits = (0.0, 127.5)
    np.testing.assert_allclose(
        np.asarray(layer.vertex_colors)[m, :3],
        np.clip(per_channel(vol.data, verts2[m]) / 127.5, 0, 1),
        atol=1e-5,
    )


def test_rgb_flat_view_is_uint8_rgb_equal_to_scipy_and_drawn_in_colour(env):
    viewer, vol = env
    link = coons_sheet(viewer, vol)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel", pixel_size=0.8)
    img = ctl.result.image
    layer = ctl.layers["image"]
    assert layer.rgb and layer.data.dtype == np.uint8 and layer.data.shape == (*img.shape, 3)
    ref = per_channel(vol.data, img.coords[img.mask])
    assert np.abs(layer.data[img.mask].astype(float) - ref).max() <= 0.5 + 1e-9
    # status bar: R, G, B of the volume at the pixel's 3D point
    rows, cols = np.nonzero(img.mask)
    rc = (int(rows[len(rows) // 2]), int(cols[len(rows) // 2]))
    canvas = ctl.anchor + img.origin + np.asarray(rc) * img.pixel_size
    text = ctl.status_at(canvas)
    r, g, b = per_channel(vol.data, img.to_world(*rc)[None])[0]
    assert f"R {r:.4g} G {g:.4g} B {b:.4g}" in text
    # drawn: the texture's colours, not clipped white (overlays hidden)
    for kind, ly in ctl.layers.items():
        ly.visible = kind == "image"
    from qtpy.QtWidgets import QApplication

    canvas_widget = fa.flat_canvas(viewer)
    canvas_widget.flat_viewer.reset_view()
    QApplication.processEvents()
    shot = canvas_widget.qt_viewer.canvas._scene_canvas.render()[..., :3].astype(int)
    white = (shot > 245).all(axis=-1)
    reddish = (shot[..., 0] > 150) & (shot[..., 1] < 130) & (shot[..., 2] < 110)
    assert reddish.mean() > 0.2 and white.mean() < 0.01
    # drag frame keeps the dtype too
    ctl.render_now(True, focus=(0.4, 0.6))
    assert ctl.layers["image"].data.dtype == np.uint8


def test_rgb_slab_measure_and_roi(env):
    viewer, vol = env
    link = coons_sheet(viewer, vol)
    ctl = fa.flatten_surface(
        viewer, link.layer, method="parallel", pixel_size=1.0, thickness=4.0, slab="max"
    )
    data = ctl.layers["image"].data
    assert data.dtype == np.uint8 and data.shape[-1] == 3
    thin = fa.flatten_surface(viewer, link.layer, method="parallel", pixel_size=1.0)
    m = thin.result.image.mask & (np.asarray(ctl.result.image.face) >= 0)
    assert (thin.layers["image"].data[m] <= data[m]).all()  # the 0 layer is in the slab
    flat = thin.result.flat
    lo, hi = flat.bounds()
    a, b = lo + 0.3 * (hi - lo), lo + 0.7 * (hi - lo)
    thin.layers["measure"].add_lines(np.array([a, b]))
    assert thin.measurements[-1]["on_surface"] > 0
    thin.layers["roi"].add_ellipses(np.array([0.5 * (a + b), [4.0, 5.0]]))
    assert thin.wait(60)
    assert thin.roi_report is not None
    assert thin.layers["image"].data.dtype == np.uint8


def test_bad_colour_layers_are_refused_and_nothing_is_added(env):
    viewer, _ = env
    curve = api.add_marker_curve(
        viewer, np.array([[31.0, 5.0, 6.0], [31.0, 20.0, 25.0], [31.0, 28.0, 45.0]]), name="c"
    )
    rgba = np.concatenate([colour_volume(), np.full((30, 40, 48, 1), 255, np.uint8)], -1)
    bad = viewer.add_image(rgba, rgb=True, scale=SCALE, translate=TRANSLATE, name="rgba")
    n = len(viewer.layers)
    with pytest.raises(ValueError, match=r"4 channels.*RGB needs exactly 3"):
        api.add_ruled_surface(viewer, curve, bad)
    assert len(viewer.layers) == n
    stack = viewer.add_image(
        np.moveaxis(colour_volume(), -1, 0).copy(), scale=(1, *SCALE), name="czyx"
    )
    n = len(viewer.layers)
    with pytest.raises(ValueError, match="channel_axis"):
        api.add_ruled_surface(viewer, curve, stack)
    assert len(viewer.layers) == n


def two_channels(shape=(30, 40, 48)):
    z, y, x = np.indices(shape, dtype=float)
    a = 1000 + 800 * np.sin(z / 4.0) * np.cos(x / 7.0)
    b = 300 + 20 * y + 5 * x
    return np.rint(np.stack([a, b])).astype(np.uint16)


def test_channel_axis_layers_flatten_together_and_stay_aligned(env):
    viewer, _ = env
    data = two_channels()
    ch0, ch1 = viewer.add_image(
        data, channel_axis=0, name=["nuclei", "actin"], colormap=["cyan", "magenta"],
        scale=SCALE, translate=TRANSLATE,
    )  # fmt: skip
    link = coons_sheet(viewer, ch0)
    n = len(fa.flat_canvas(viewer).flat_viewer.layers)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel", channels=["actin"])
    assert len(ctl.flat_viewer.layers) > n
    img = ctl.result.image
    assert img.data.shape == (*img.shape, 2) and img.data.dtype == np.uint16
    shown = {"image": ctl.layers["image"], "channel 1": ctl.layers["channel 1"]}
    assert shown["channel 1"].colormap.name == ch1.colormap.name
    assert shown["channel 1"].blending == "additive"
    vox = ((img.coords[img.mask] - TRANSLATE) / SCALE).T
    for c, ly in enumerate(shown.values()):
        ref = ndi.map_coordinates(data[c].astype(float), vox, order=1)
        assert np.abs(np.asarray(ly.data)[img.mask] - ref).max() <= 0.5 + 1e-6
    rows, cols = np.nonzero(img.mask)
    rc = (int(rows[len(rows) // 2]), int(cols[len(rows) // 2]))
    text = ctl.status_at(ctl.anchor + img.origin + np.asarray(rc) * img.pixel_size)
    assert "nuclei " in text and "actin " in text
    # a drag frame moves both channels together
    ctl.render_now(True, focus=(0.4, 0.6))
    assert ctl.layers["channel 1"].data.shape == ctl.layers["image"].data.shape
    np.testing.assert_array_equal(ctl.layers["channel 1"].scale, ctl.layers["image"].scale)


def test_bad_channels_are_refused_and_nothing_is_added(env):
    viewer, _ = env
    data = two_channels()
    ch0, _ = viewer.add_image(
        data, channel_axis=0, name=["a", "b"], scale=SCALE, translate=TRANSLATE
    )
    viewer.add_image(data[1].astype(np.float32), scale=SCALE, translate=TRANSLATE, name="float")
    viewer.add_image(data[1], scale=SCALE * 2, translate=TRANSLATE, name="moved")
    link = coons_sheet(viewer, ch0)
    fv = fa.flat_canvas(viewer).flat_viewer
    for bad, msg in (
        ("float", r"same dtype.*'float' float32"),
        ("moved", "placed differently"),
        ("colour", "RGB"),
        ("a", "listed twice"),
    ):
        n = len(fv.layers)
        with pytest.raises(ValueError, match=msg):
            fa.flatten_surface(viewer, link.layer, channels=[bad])
        assert len(fv.layers) == n and not fa.flat_views(viewer)


def test_flatten_widget_channel_choice(env):
    from napari_curved_sections.plugin._qt.flatten_widget import FlattenWidget

    viewer, _ = env
    ch0, ch1 = viewer.add_image(
        two_channels(), channel_axis=0, name=["c0", "c1"], scale=SCALE, translate=TRANSLATE
    )
    w = FlattenWidget(viewer)
    link = coons_sheet(viewer, ch0)
    w.surface.reset_choices()
    w.surface.value = link.layer
    choices = list(w.channels.choices)
    assert ch1 in choices and ch0 not in choices  # the RGB layer is no channel either
    assert viewer.layers["colour"] not in choices
    w.channels.value = [ch1]
    ctl = w.flatten()
    assert ctl.wait(60)  # the widget returns at once, the render runs in a worker
    assert ctl.channel_layers == [ch1] and "channel 1" in ctl.layers
    w.channels.value = []
    ctl2 = w.flatten()
    assert ctl2.wait(60)
    assert ctl2 is not ctl and "channel 1" not in ctl2.layers


def test_rgb_drag_frame_is_the_colour_atlas_on_the_gpu(env):
    """Issue 15: a colour view's drag frame is the textured mesh with the atlas's own
    colours (RGB through the layer's 0-255 contrast, opaque); the exact uint8 RGB raster
    follows on release."""
    viewer, vol = env
    link = coons_sheet(viewer, vol)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel", pixel_size=0.5)
    ctl.render_now(True, focus=(0.4, 0.6))
    gpu = ctl.gpu_frame
    assert gpu.visible and not ctl.layers["image"].visible
    atlas = np.asarray(ctl.view.atlas().atlas, float)
    assert atlas.shape[-1] == 3
    np.testing.assert_allclose(gpu.texture[..., :3], np.clip(atlas, 0, 255), atol=0.5 + 1e-6)
    assert (gpu.texture[..., 3] == 255).all()
    # its pixels, rasterized on demand (hover, picks), are the colour volume's uint8
    frame = ctl.result.image
    assert not frame.rasterized and frame.data.dtype == np.uint8
    ctl.render_now(False)
    image = ctl.layers["image"]
    assert not gpu.visible and image.visible and image.rgb and image.data.dtype == np.uint8
