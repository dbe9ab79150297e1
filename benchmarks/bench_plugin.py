"""Plugin latency in a real viewer (Xvfb): live Coons edit, and opening the large sample.

Rows:

* ``plugin: 6-patch Coons edit → textured`` — move one control point of a 7-curve (6-patch)
  Coons surface on the small phantom; time from the edit (``layer.data = ...``) until the
  textured Surface layer holds the new mesh and texture and the canvas has processed its
  repaint, in the demo's 3D layout (CT drawn as a plane) in a 1024 × 768 window. Edits
  are spaced past the 50 ms throttle window, as separate user edits are.
  Peer: the same rebuild done synchronously on the UI thread with a full-volume
  ``numpy.asarray(float64)`` copy and ``scipy.ndimage.map_coordinates`` for the texture
  (what a naive plugin does).
* ``plugin: open large sample → first slice`` — ``viewer.open_sample(..., "phantom_large")``
  until the first 2D slice is drawn (non-blank canvas). Peer: the small sample.

Needs a display: without ``DISPLAY`` the measurement re-runs itself under ``xvfb-run -a``.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from benchmarks._harness import Row, with_display

_PLUGIN = "napari-curved-sections"
# window of the edit benchmark: software OpenGL (llvmpipe) repaint cost grows with it
_WINDOW = (1024, 768)


def run(quick: bool) -> list[Row]:
    """Benchmark rows (see the module docstring)."""
    res = with_display("benchmarks.bench_plugin", "_measure", quick)
    return [
        Row(
            "plugin: 6-patch Coons edit → textured",
            res["edit"],
            "sync + map_coordinates",
            res["edit_peer"],
            f"median of {res['n_edits']}, incl. repaint; p95 {res['edit_p95'] * 1e3:.0f} ms; "
            f"layer updated after {res['ready'] * 1e3:.0f} ms; {res['n_vertices']} vertices; "
            f"{_WINDOW[0]}x{_WINDOW[1]} window; target ≤ 100 ms",
        ),
        Row(
            "plugin: edit vs one repaint of the canvas",
            res["edit"],
            "canvas repaint (floor)",
            res["repaint"],
            "speedup < 1: how many repaints' worth an edit takes",
        ),
        Row(
            "plugin: open large sample → first slice",
            res["open_large"],
            "open small sample",
            res["open_small"],
            "target ≤ 5 s (11.5 GB virtual pyramid)",
        ),
    ]


def _six_patch_curves(curves: dict) -> list[np.ndarray]:
    """7 boundary curves: the sample's 4 chest-wall curves and the midway ones."""
    base = [np.asarray(curves[f"coons_{i}"], dtype=float) for i in range(1, 5)]
    out = []
    for a, b in itertools.pairwise(base):
        out += [a, 0.5 * (a + b)]
    return out + [base[-1]]


def _measure(quick: bool) -> dict:
    import napari
    import scipy.ndimage as ndi
    from qtpy.QtWidgets import QApplication

    from napari_curved_sections.geometry.meshes import build_surface, grid_shape_for_spacing
    from napari_curved_sections.plugin import viewer_api as api
    from napari_curved_sections.sample_data import make_phantom

    app = QApplication.instance() or QApplication([])
    res = {}

    # -- opening: small (peer), then large, to the first drawn slice ------------------
    for key, sample in (("open_small", "phantom_small"), ("open_large", "phantom_large")):
        viewer = napari.Viewer(show=True)
        app.processEvents()
        t0 = time.perf_counter()
        viewer.open_sample(_PLUGIN, sample)
        from napari_curved_sections.plugin.samples import wait_for_sample

        wait_for_sample(viewer)  # the curves come one per event-loop turn
        ct = viewer.layers["phantom CT"]
        while time.perf_counter() - t0 < 60:
            app.processEvents()
            if ct.loaded:
                shot = viewer.screenshot(canvas_only=True, flash=False)
                if shot[..., :3].std() > 5:
                    break
        res[key] = time.perf_counter() - t0
        viewer.close()
        app.processEvents()

    # -- live edit of a 6-patch Coons surface -----------------------------------------
    viewer = napari.Viewer(show=True)
    viewer.window.resize(*_WINDOW)
    viewer.open_sample(_PLUGIN, "phantom_small")
    from napari_curved_sections.plugin.samples import wait_for_sample

    wait_for_sample(viewer)  # the curves come one per event-loop turn
    ct = viewer.layers["phantom CT"]
    curves = _six_patch_curves(make_phantom("small").curves)
    layers = [api.add_marker_curve(viewer, c, name=f"row {i}") for i, c in enumerate(curves)]
    viewer.dims.ndisplay = 3
    ct.depiction = "plane"  # the demo's 3D layout: the CT slice as a plane in the scene
    link = api.add_coons_surface(viewer, layers, ct)
    res["n_vertices"] = int(link.layer.vertices.shape[0])
    edited = layers[3]
    done = []
    link.events.rebuilt.connect(lambda e: done.append(time.perf_counter()))
    n = 10 if quick else 30
    times, ready = [], []
    for i in range(n + 2):
        time.sleep(0.06)  # a separate edit: past the throttle window
        app.processEvents()
        data = np.asarray(edited.data).copy()
        data[3, 1] += 2.0 if i % 2 else -2.0
        done.clear()
        t0 = time.perf_counter()
        edited.data = data
        while not done and time.perf_counter() - t0 < 10:
            app.processEvents()
            time.sleep(0.0005)
        app.processEvents()  # the repaint of the new mesh
        if i >= 2 and done:  # warm-up: worker thread pool, numba
            times.append(time.perf_counter() - t0)
            ready.append(done[0] - t0)
    res["edit"] = float(np.median(times))
    res["edit_p95"] = float(np.percentile(times, 95))
    res["n_edits"] = n
    res["ready"] = float(np.median(ready))

    # -- peer: synchronous rebuild with a full-volume float copy + map_coordinates ----
    from napari_curved_sections.plugin.curves import world_points

    scale, translate = np.asarray(ct.scale), np.asarray(ct.translate)
    peer = []
    for i in range(max(3, n // 3)):
        data = np.asarray(edited.data).copy()
        data[3, 1] += 2.0 if i % 2 else -2.0
        t0 = time.perf_counter()
        edited.data = data
        pts = [world_points(ly) for ly in layers]
        surface, _ = build_surface("coons", pts)
        nu, nv = grid_shape_for_spacing(surface, float(scale.min()))
        verts, faces, _ = surface.mesh(nu, nv)
        vol = np.asarray(ct.data, dtype=np.float64)
        vox = ((verts - translate) / scale).T
        values = ndi.map_coordinates(vol, vox, order=1, mode="constant")
        link.layer.data = (verts.astype(np.float32), faces, values)
        app.processEvents()
        peer.append(time.perf_counter() - t0)
    res["edit_peer"] = float(np.median(peer))
    link.wait()
    # the floor: one repaint of the same canvas (an edit needs at least one)
    canvas = viewer.window._qt_viewer.canvas._scene_canvas
    paints = []
    for _ in range(max(5, n // 3)):
        app.processEvents()
        t0 = time.perf_counter()
        canvas.update()
        canvas.native.repaint()
        app.processEvents()
        paints.append(time.perf_counter() - t0)
    res["repaint"] = float(np.median(paints))
    viewer.close()
    app.processEvents()
    return res
