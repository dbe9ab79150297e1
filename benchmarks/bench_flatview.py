"""Interactive flat view (issues 6, 15): a replayed focus drag in a real, shown napari viewer.

A Coons surface of about 20k triangles through a 128³ volume is flattened (parallel
planes) into the docked flat canvas at pixel sizes giving flat images of about 512 × 512
(~0.25 M px) and 1024 × 1024 (~1 M px), in the same run (``--quick``: 512 only). The drag
is replayed as focus moves along a line; one *frame* is the controller's drag frame
(coarse flattening; issue 15: the flat mesh drawn on the GPU textured by the (u, v) atlas)
+ drawing + one canvas repaint. Rows per size:

* ``drag frame (GPU mesh)`` — the median frame; the note gives the 95th percentile and
  frames/s. Peer: the release frame (exact render: full steps + fresh extraction from
  the volume) of the same position, drawn the same way.
* ``drag frame GPU vs CPU raster`` — peer: the same frames rasterized from the atlas on
  the CPU into the Image layer (the drag frame before issue 15).
* ``drag frame + distortion colouring`` — the same frames with the distortion layer shown:
  each face coloured by its ``D`` on a second mesh (additive, as the layer). Peer: the
  napari floor below.
* ``drag frame vs napari floor`` — peer: napari itself replacing one float32 Image layer
  of the frame's size and repainting, in the same flat canvas (no flattening, no lookup).

The three kinds run in interleaved blocks (GPU, CPU, floor, GPU, …) so that the load of
a shared machine drifts over all of them alike; the first frame of a block is dropped.

Needs a display (run under ``xvfb-run -a`` headless). Run:
``python -m benchmarks flatview`` (``--quick`` for the small size).
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks._harness import Row


def _setup():
    import napari

    from napari_curved_sections.plugin import viewer_api as api

    z, y, x = np.mgrid[0:128, 0:128, 0:128]
    vol = (np.sin(x / 5.0) + np.cos(y / 7.0) + z / 40.0).astype(np.float32)
    viewer = napari.Viewer(show=True)
    viewer.window.resize(1600, 1000)
    layer = viewer.add_image(vol, name="vol")
    curves = []
    for i, zz in enumerate((4.0, 44.0, 84.0, 124.0)):
        xs = np.linspace(4, 124, 8)
        pts = np.stack([np.full_like(xs, zz), 60 + 15 * np.sin(xs / 20 + 0.3 * i), xs], 1)
        curves.append(api.add_marker_curve(viewer, pts, name=f"c{i}"))
    link = api.add_coons_surface(viewer, curves, layer, name="sheet")
    extent = 130.0  # about the flat extent of this sheet (world units)
    return viewer, link, extent


def _replay(ctl, n: int, preview: bool, *, cpu: bool = False, shaded: bool = False):
    from qtpy.QtWidgets import QApplication

    gpu_draw = ctl.gpu_frame.draw
    if cpu:  # the CPU route: the image layer takes the frame rasterized from the atlas
        ctl.gpu_frame.draw = lambda *a, **k: False
    ctl.gpu_frame.distortion = shaded  # colour the frames by distortion (layer shown)

    start = ctl.anchor + ctl.result.flat.focus_xy
    times = []
    canvas = None
    for k in range(n):
        pos = start + np.array([0.6, 0.9]) * (k % 20)
        t0 = time.perf_counter()
        ctl.drag_to(pos, preview=preview, sync=True)
        if canvas is None:
            canvas = _flat_canvas(ctl)
        canvas.native.repaint()  # draw the frame now
        QApplication.processEvents()
        times.append(time.perf_counter() - t0)
    ctl.gpu_frame.draw = gpu_draw
    ctl.gpu_frame.distortion = True
    ctl.drag_to(ctl.anchor + ctl.result.flat.focus_xy, preview=False, sync=True)
    return np.asarray(times)


def _flat_canvas(ctl):
    from napari_curved_sections.plugin.viewer_api_flat import flat_canvas

    return flat_canvas(ctl.viewer).qt_viewer.canvas._scene_canvas


def run(quick: bool) -> list[Row]:
    from napari_curved_sections.plugin import viewer_api_flat as fa

    sizes = (512,) if quick else (512, 1024)
    n, blocks = (6, 2) if quick else (8, 4)
    viewer, link, extent = _setup()
    rows = []
    try:
        for size in sizes:
            px = extent / size
            ctl = fa.flatten_surface(viewer, link.layer, method="parallel", pixel_size=px)
            shape = ctl.result.image.shape
            faces = ctl.result.flat.n_faces
            label = f"{shape[0]}×{shape[1]} px"
            _replay(ctl, 3, True)  # warm up (atlas, compiled kernels, the GPU mesh)
            _replay(ctl, 3, True, cpu=True)
            # blocks of each kind in turn, so that the load of a shared machine drifts
            # over all three alike; the first frame of a block (it hides/shows layers)
            # is not counted
            drag, shaded, cpu, floor = [], [], [], []
            for _ in range(blocks):
                drag += list(_replay(ctl, n + 1, True)[1:])
                shaded += list(_replay(ctl, n + 1, True, shaded=True)[1:])
                cpu += list(_replay(ctl, n + 1, True, cpu=True)[1:])
                floor += list(_napari_image_floor(ctl, shape, n + 1)[1:])
            release = _replay(ctl, 3, False)
            med, p95 = float(np.median(drag)), float(np.percentile(drag, 95))
            fl = float(np.median(floor))
            rows += [
                Row(
                    f"drag frame (GPU mesh) {label}, {faces} tri",
                    med,
                    "release frame (exact)",
                    float(np.median(release)),
                    f"p95 {p95 * 1e3:.1f} ms, {1 / med:.0f} frames/s, {len(drag)} frames",
                ),
                Row(
                    f"drag frame GPU vs CPU raster {label}",
                    med,
                    "CPU-rasterized atlas frame",
                    float(np.median(cpu)),
                    "the drag frame before issue 15 (atlas lookup per pixel + Image update)",
                ),
                Row(
                    f"drag frame + distortion colouring {label}",
                    float(np.median(shaded)),
                    "napari image set + repaint",
                    fl,
                    f"ratio {np.median(shaded) / fl:.2f}: the distortion layer shown, its "
                    "colours per face on a second mesh (D of the coarse mesh each frame)",
                ),
                Row(
                    f"drag frame vs napari floor {label}",
                    med,
                    "napari image set + repaint",
                    fl,
                    f"ratio frame/floor {med / fl:.2f} (goal <= 1.3); CPU frame/floor "
                    f"{np.median(cpu) / fl:.2f}; same flat canvas, interleaved blocks",
                ),
            ]
    finally:
        fa.close_flat_views(viewer)
        viewer.close()
    return rows


def _napari_image_floor(ctl, shape, n: int) -> np.ndarray:
    """Times for napari to take new data for one float32 Image layer and repaint.

    In the same flat canvas (same size, same OpenGL), with the flat view's layers hidden.
    """
    from qtpy.QtWidgets import QApplication

    fv = ctl.flat_viewer
    shown = {ly: ly.visible for ly in fv.layers}
    for ly in fv.layers:
        ly.visible = False
    data = np.random.default_rng(0).random(shape).astype(np.float32)
    layer = fv.add_image(data, contrast_limits=(0, 1), scale=(ctl.result.image.pixel_size,) * 2)
    canvas = _flat_canvas(ctl)
    times = []
    try:
        QApplication.processEvents()
        for k in range(n):
            # timed as the drag frames are: back to back, so that the work napari defers
            # to the event loop after one frame is counted (in the next), not left out
            t0 = time.perf_counter()
            layer.data = data + np.float32(1e-3 * k)
            canvas.native.repaint()
            QApplication.processEvents()
            times.append(time.perf_counter() - t0)
    finally:
        fv.layers.remove(layer)
        for ly, vis in shown.items():
            ly.visible = vis
    return np.asarray(times)


if __name__ == "__main__":  # pragma: no cover
    from benchmarks._harness import format_table

    print(format_table(run(quick=False)))
