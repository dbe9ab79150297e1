"""Drag frames on the GPU (issue 15): the textured flat mesh shows the atlas, picking keeps
answering, the exact raster follows on release. References: the core's atlas lookup and
extraction run independently, and the texture-coordinate formula of the atlas."""

import numpy as np
import pytest

from napari_curved_sections import extract_texture, flatten_parallel, optimal_plane
from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin.flat.gpu_frame import AtlasImage
from napari_curved_sections.sampling import texture_from_atlas

SCALE = (2.0, 1.0, 1.25)
TRANSLATE = (5.0, -3.0, 2.0)


@pytest.fixture
def ctl(make_napari_viewer):
    viewer = make_napari_viewer(show=True)
    z, y, x = np.meshgrid(*(np.arange(n) for n in (30, 40, 48)), indexing="ij")
    vol = (50 * np.sin(z / 5.0) + 30 * np.cos(x / 6.0) + 2.0 * y).astype(np.float32)
    layer = viewer.add_image(vol, scale=SCALE, translate=TRANSLATE, name="vol")
    curves = []
    for i, zz in enumerate((15.0, 25.0, 35.0, 45.0)):
        xs = np.linspace(10.0, 50.0, 6)
        pts = np.stack([np.full_like(xs, zz), 15.0 + 5.0 * np.sin(xs / 8.0 + i), xs], 1)
        curves.append(api.add_marker_curve(viewer, pts, name=f"k{i}"))
    link = api.add_coons_surface(viewer, curves, layer, name="sheet")
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel", pixel_size=0.5)
    yield ctl
    fa.close_flat_views(viewer)


def _shot(ctl):
    from qtpy.QtWidgets import QApplication

    QApplication.processEvents()
    return fa.flat_canvas(ctl.viewer).qt_viewer.screenshot(flash=False)[..., :3].astype(float)


def test_drag_frame_is_the_textured_mesh_then_the_exact_raster(ctl):
    exact = _shot(ctl)
    start = ctl.anchor + ctl.result.flat.focus_xy
    assert ctl.drag_to(start + np.array([1.0, 1.5]), preview=True, sync=True)
    r = ctl.result
    gpu = ctl.gpu_frame
    # the frame is the mesh on the GPU: no CPU raster, the image layer stands aside
    assert r.preview and isinstance(r.image, AtlasImage) and not r.image.rasterized
    assert gpu.visible and not ctl.layers["image"].visible
    # vertices: flat xy on the canvas, as vispy (x, y) = (col, row)
    verts = gpu.mesh.mesh_data.get_vertices()
    np.testing.assert_allclose(verts[:, [1, 0]], r.flat.xy + ctl.anchor, rtol=1e-6, atol=1e-4)
    np.testing.assert_array_equal(gpu.mesh.mesh_data.get_faces(), r.flat.faces)
    # texture: the atlas through the image layer's colormap and contrast limits
    atlas = ctl.view.atlas()
    ly = ctl.layers["image"]
    lo, hi = ly.contrast_limits
    expect = ly.colormap.map(np.clip((atlas.atlas.ravel() - lo) / (hi - lo), 0, 1))
    np.testing.assert_allclose(gpu.texture.reshape(-1, 4) / 255.0, expect, atol=0.5 / 255 + 1e-9)
    # texture coordinates: texel (i, j) centre is ((j + .5) / Hv, 1 - (i + .5) / Hu)
    (u0, u1), (v0, v1) = atlas.u_range, atlas.v_range
    uv = r.flat.uv
    ref_tc = np.stack([(uv[:, 1] - v0) / (v1 - v0), 1 - (uv[:, 0] - u0) / (u1 - u0)], 1)
    np.testing.assert_allclose(gpu.texcoords, ref_tc, atol=1e-12)
    # on screen: the frame looks like the exact image it moved from (same volume)
    frame = _shot(ctl)
    assert frame.std() > 5
    c = np.corrcoef(frame.ravel(), exact.ravel())[0, 1]
    assert c > 0.8, c
    # hover and pick answer from the frame (its pixels rasterized on demand, same as the
    # CPU atlas lookup)
    ref = texture_from_atlas(r.flat, atlas, pixel_size=r.image.pixel_size)
    np.testing.assert_allclose(r.image.origin, ref.origin)
    assert r.image.shape == ref.shape
    rows, cols = np.nonzero(ref.mask)
    rc = (int(rows[len(rows) // 2]), int(cols[len(rows) // 2]))
    info = ctl.inspect(ctl.anchor + ref.origin + np.asarray(rc) * ref.pixel_size)
    assert info["pixel"] == rc
    np.testing.assert_allclose(info["world"], ref.to_world(*rc))
    # a later frame refills the mesh's buffers in place: on screen it matches the same
    # frame rasterized on the CPU into the image layer
    far = start + np.array([6.0, -5.0])
    ctl.drag_to(far, preview=True, sync=True)
    gpu_shot = _shot(ctl)
    draw = gpu.draw
    gpu.draw = lambda *a, **k: False  # the CPU route, same focus
    try:
        ctl.drag_to(far, preview=True, sync=True)
        assert not gpu.visible and ctl.layers["image"].visible
        cpu_shot = _shot(ctl)
    finally:
        gpu.draw = draw
    c = np.corrcoef(gpu_shot.ravel(), cpu_shot.ravel())[0, 1]
    assert c > 0.9, c
    # release: the exact raster replaces the mesh
    end = start + np.array([2.0, 3.0])
    ctl.drag_to(end, preview=False, sync=True)
    assert not gpu.visible and ctl.layers["image"].visible
    final = ctl.result
    surf = ctl.view.surface
    fresh = flatten_parallel(surf, final.spec.focus, normal=optimal_plane(surf))
    ref = extract_texture(
        fresh,
        ctl.view.volume,
        pixel_size=0.5,
        scale=SCALE,
        translate=TRANSLATE,
        fill_value=ctl.view.fill_value,
    )
    np.testing.assert_allclose(ctl.layers["image"].data, ref.data.astype(np.float32))


def test_distortion_colours_follow_the_faces_when_shown(ctl):
    # the defaults: the distortion layer is shown, and drag frames colour it
    assert ctl.gpu_frame.distortion and ctl.layers["distortion"].visible
    ctl.render_now(True, phi=35.0)  # off the optimal plane: distortion appears
    r = ctl.result
    shading = ctl.gpu_frame.shading
    assert shading.visible
    d = r.distortion
    colors = shading.mesh_data.get_face_colors()
    # brighter faces are the more distorted ones (gray level ∝ D - 1)
    ok = ~r.flat.flipped() & np.isfinite(d.per_face)
    order = np.argsort(d.per_face[ok])
    assert np.all(np.diff(colors[ok][order, 0]) >= -1e-6)
    assert colors[:, 0].max() > colors[:, 0].min()
    ctl.render_now(False)  # release: the distortion layer is back, the mesh hidden
    assert ctl.layers["distortion"].visible and not shading.visible
    ctl.layers["distortion"].visible = False
    ctl.render_now(True)
    assert not shading.visible and ctl.gpu_frame.mesh.visible
    ctl.layers["distortion"].visible = True
    ctl.gpu_frame.distortion = False  # opted out: the distortion hides during the drag
    ctl.render_now(True, phi=20.0)
    assert not shading.visible and not ctl.layers["distortion"].visible
    ctl.render_now(False)
    assert ctl.layers["distortion"].visible
