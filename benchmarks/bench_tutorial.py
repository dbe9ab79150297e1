"""The five-minute tutorial, scripted, in a real viewer (Xvfb): each step's longest UI stall.

A 20 ms QTimer counts the event loop's gaps while each step runs until its result is on
screen; a row per step gives the longest gap, cold (a fresh process on an EMPTY numba
cache: the panel starts the background warm-up) and warm (a second process on the cache
the first left). Steps: open the small sample, dock the panel, Build (ruled surface on
the aorta curve, asynchronous as the widget), Flatten (asynchronous), a live curve edit
(move one control point), a θ change. Where napari's own work for the layers a step adds
is long, the note gives napari's floor measured in the same run: ``viewer.add_surface``
of the same mesh (Build), the sample's layer tuples added by napari alone to a fresh viewer
(open sample).

Needs a display: without ``DISPLAY`` each run re-runs itself under ``xvfb-run -a``.
Run: ``python -m benchmarks tutorial``. Goal (issue 23): every warm step ≤ 250 ms.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap

from benchmarks._harness import Row

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STEPS = ("open sample", "dock panel", "build", "flatten", "curve edit", "theta change")
#: what napari's own floor of a step is, where it has one
FLOORS = {
    "open sample": "the same layer tuples added to a fresh viewer",
    "build": "add_surface, same mesh",
}

_SCRIPT = textwrap.dedent(
    """
    import json, time
    import numpy as np
    import napari
    from qtpy.QtCore import QTimer
    from qtpy.QtWidgets import QApplication
    from napari_curved_sections.plugin import viewer_api as api
    from napari_curved_sections.plugin import viewer_api_flat as fa

    app = QApplication.instance() or QApplication([])
    viewer = napari.Viewer(show=True)
    viewer.window.resize(1024, 768)
    ticks, out = [], {}
    timer = QTimer()
    timer.timeout.connect(lambda: ticks.append(time.perf_counter()))
    timer.start(20)
    canvas = viewer.window._qt_viewer.canvas._scene_canvas.native

    def step(name, action, busy=lambda obj: False, limit=900.0):
        for _ in range(5):
            app.processEvents()
        del ticks[:]
        t0 = time.perf_counter()
        ticks.append(t0)
        obj = action()
        while busy(obj) and time.perf_counter() - t0 < limit:
            app.processEvents()
            time.sleep(0.002)
        canvas.repaint()
        app.processEvents()
        ticks.append(time.perf_counter())
        out[name] = {"stall": float(np.diff(ticks).max()), "total": ticks[-1] - t0}
        return obj

    from napari_curved_sections.plugin.samples import sample_pending
    # until every layer of the sample is in (they come one per event-loop turn)
    step("open sample", lambda: viewer.open_sample("napari-curved-sections", "phantom_small"),
         lambda _: sample_pending(viewer))
    ct = viewer.layers["phantom CT"]
    step("dock panel", lambda: viewer.window.add_plugin_dock_widget(
        "napari-curved-sections", "Ruled surface"))
    curve = [ly for ly in viewer.layers
             if ly.name.startswith("aorta") and type(ly).__name__ == "Points"][0]
    link = step("build", lambda: api.add_ruled_surface(viewer, curve, ct, width=50.0,
                                                      asynchronous=True),
                lambda link: link.busy or link.result is None)
    verts, faces, values = (np.asarray(a) for a in link.layer.data[:3])
    del ticks[:]
    t0 = time.perf_counter(); ticks.append(t0)
    floor = viewer.add_surface((verts, faces, values), name="floor")
    canvas.repaint(); app.processEvents(); ticks.append(time.perf_counter())
    out["build"]["floor"] = float(np.diff(ticks).max())
    viewer.layers.remove(floor)
    ctl = step("flatten", lambda: fa.flatten_surface(viewer, link.layer, method="parallel",
                                                      asynchronous=True),
               lambda ctl: ctl.busy or ctl.result is None)
    pts = np.asarray(curve.data).copy()
    pts[len(pts) // 2, 1] += 2.0

    def edit():
        curve.data = pts

    step("curve edit", edit, lambda _: link.busy)
    step("theta change", lambda: link.set_params(theta=10.0), lambda _: link.busy)
    # napari's floor of "open sample": the same 14 layer tuples (made beforehand) added
    # to a second, fresh viewer by napari alone
    from napari_curved_sections.sample_data._contrib import small_phantom
    tuples = small_phantom()
    second = napari.Viewer(show=True)
    second.window.resize(1024, 768)
    canvas2 = second.window._qt_viewer.canvas._scene_canvas.native
    for _ in range(5):
        app.processEvents()
    del ticks[:]
    t0 = time.perf_counter(); ticks.append(t0)
    for data, kwargs, kind in tuples:
        second._add_layer_from_data(data, kwargs, kind)
    canvas2.repaint(); app.processEvents(); ticks.append(time.perf_counter())
    out["open sample"]["floor"] = float(np.diff(ticks).max())
    print(json.dumps(out))
    from napari_curved_sections import _warmup
    if _warmup._proc is not None:
        _warmup._proc.terminate()
    """
)


def run(quick: bool) -> list[Row]:
    """Benchmark rows (see the module docstring)."""
    cold, warm = _runs()
    rows = []
    for name in STEPS:
        note = f"cold (empty cache) {cold[name]['stall'] * 1e3:.0f} ms stall, "
        note += (
            f"{cold[name]['total']:.1f} s to the result; warm total {warm[name]['total']:.2f} s"
        )
        if "floor" in warm[name]:
            note += f"; napari's floor ({FLOORS[name]}) {warm[name]['floor'] * 1e3:.0f} ms"
        rows.append(
            Row(f"tutorial: longest stall, {name}", warm[name]["stall"], "goal", 0.25, note)
        )
    return rows


def _runs():
    cmd = ["xvfb-run", "-a"] if not os.environ.get("DISPLAY") and shutil.which("xvfb-run") else []
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        env["PYTHONPATH"] = os.pathsep.join(
            p for p in (os.path.join(_ROOT, "src"), env.get("PYTHONPATH")) if p
        )
        out = []
        for _ in range(2):
            res = subprocess.run(
                [*cmd, sys.executable, "-c", _SCRIPT],
                capture_output=True,
                text=True,
                check=True,
                env=env,
                cwd=_ROOT,
            ).stdout
            out.append(json.loads(res.strip().splitlines()[-1]))
    return out
