"""Interactive flat view (issue 6): a replayed focus drag in a real, shown napari viewer.

A Coons surface of about 20k triangles through a 128³ volume is flattened (parallel
planes) into the docked flat canvas at a pixel size giving a flat image of about
1024 × 1024 (512 × 512 with ``--quick``). The drag is replayed as focus moves along a
line; one *frame* is ``FlatView.render(preview=True)`` (coarse steps, atlas texture, no
volume read) + drawing the layers + one canvas repaint. Rows:

* ``drag frame`` (preview_factor 1) — the median frame; the note gives the 95th
  percentile and frames/s. Peer: the release frame (exact render: full steps + fresh
  extraction from the volume) of the same position, drawn the same way.
* ``drag frame, preview at 2× pixel`` — drag frames rasterized at twice the pixel size
  (a quarter of the pixels; the release frame is always at full resolution).

Needs a display (run under ``xvfb-run -a`` headless). Run:
``python -m benchmarks flatview`` (``--quick`` for the small size).
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks._harness import Row


def _setup(size: int):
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
    return viewer, link, extent / size


def _replay(ctl, n: int, preview: bool):
    from qtpy.QtWidgets import QApplication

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
    return np.asarray(times)


def _flat_canvas(ctl):
    from napari_curved_sections.plugin.viewer_api_flat import flat_canvas

    return flat_canvas(ctl.viewer).qt_viewer.canvas._scene_canvas


def run(quick: bool) -> list[Row]:
    from napari_curved_sections.plugin import viewer_api_flat as fa

    size = 512 if quick else 1024
    n = 20 if quick else 60
    viewer, link, px = _setup(size)
    rows = []
    try:
        for factor in (1.0, 2.0):
            ctl = fa.flatten_surface(
                viewer, link.layer, method="parallel", pixel_size=px, preview_factor=factor
            )
            shape = ctl.result.image.shape
            faces = ctl.result.flat.n_faces
            _replay(ctl, 3, True)  # warm up (atlas, compiled kernels)
            drag = _replay(ctl, n, True)
            release = _replay(ctl, max(n // 6, 3), False)
            med, p95 = float(np.median(drag)), float(np.percentile(drag, 95))
            rows.append(
                Row(
                    f"drag frame {shape[0]}×{shape[1]} px, {faces} tri"
                    + ("" if factor == 1 else f", preview at {factor:g}× pixel"),
                    med,
                    "release frame (exact)",
                    float(np.median(release)),
                    f"p95 {p95 * 1e3:.1f} ms, {1 / med:.0f} frames/s, {n} frames",
                )
            )
        # the floor: napari itself replacing one Image layer of the drag frame's size and
        # repainting, in the same run (no flattening, no texture lookup)
        floor = _napari_image_floor(shape, n)
        rows.append(
            Row(
                f"drag frame vs napari floor {shape[0]}×{shape[1]}",
                float(np.median(drag)),
                "napari image set + repaint",
                floor,
                "speedup < 1: how far above napari's own update cost a frame is",
            )
        )
    finally:
        fa.close_flat_views(viewer)
        viewer.close()
    return rows


def _napari_image_floor(shape, n: int) -> float:
    """Median time for napari to take new data for one float32 Image layer and repaint."""
    import napari
    from qtpy.QtWidgets import QApplication

    viewer = napari.Viewer(show=True)
    viewer.window.resize(1600, 1000)
    data = np.random.default_rng(0).random(shape).astype(np.float32)
    layer = viewer.add_image(data, contrast_limits=(0, 1))
    canvas = viewer.window._qt_viewer.canvas._scene_canvas
    times = []
    try:
        for k in range(n // 2 + 3):
            QApplication.processEvents()
            t0 = time.perf_counter()
            layer.data = data + np.float32(1e-3 * k)
            canvas.native.repaint()
            QApplication.processEvents()
            times.append(time.perf_counter() - t0)
    finally:
        viewer.close()
    return float(np.median(times[3:]))


if __name__ == "__main__":  # pragma: no cover
    from benchmarks._harness import format_table

    print(format_table(run(quick=False)))
