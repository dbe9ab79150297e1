"""The five-minute tutorial, scripted, in a real viewer (Xvfb): each step's longest UI stall.

A 20 ms QTimer counts the event loop's gaps while each step runs until its result is on
screen; a row per step gives the longest gap, cold (a fresh process on an EMPTY numba
cache: the panel starts the background warm-up) and warm (a second process on the cache
the first left). Steps: open the small sample, dock the panel, Build (ruled surface on
the aorta curve, asynchronous as the widget), Flatten (asynchronous), a live curve edit
(move one control point), a θ change, a click on the flat canvas's middle (a Qt mouse
press and release on its GL widget, the main view in 2D, then in 3D), Show cross-sections
(the "Cross-sections" dock widget on the aorta curve with the sample's labels: lumen
contour and profile plot), four steps of the section panel's slider, Centerline from
labels (its dock widget, the structure it guesses: the aorta), and the session saved
then reopened by ``viewer.open(path)`` in a fresh viewer (napari's File ▸ Open: our
reader). Where napari's own work for the layers a step adds is long, the note gives
napari's floor measured in the same run: ``viewer.add_surface`` of the same mesh (Build),
a new ``QtViewer`` of an empty model, the flat canvas's one indivisible step (Flatten),
the sample's layer tuples added by napari alone to a fresh viewer (open sample), the
same move of the slice (``viewer.dims.point``) by napari alone (the picks), the new
curve's layers added again by napari (centerline), the reopened viewer's layer tuples
added by napari alone to a fresh viewer (session reopen). A step that fails prints its
traceback (to ``$BENCH_TUTORIAL_LOG`` when set) and its row says so; the other steps
still run.

Needs a display: without ``DISPLAY`` each run re-runs itself under ``xvfb-run -a``.
Run: ``python -m benchmarks tutorial`` (``--quick``: the warm run only, on the caller's
``NUMBA_CACHE_DIR``). Goal (issue 23): every warm step ≤ 250 ms.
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
STEPS = (
    "open sample",
    "dock panel",
    "build",
    "flatten",
    "curve edit",
    "theta change",
    "pick flat (2D)",
    "pick flat (3D)",
    "show cross-sections",
    "cross-section step",
    "curve edit (sections open)",
    "centerline",
    "session reopen",
)
#: what napari's own floor of a step is, where it has one
FLOORS = {
    "open sample": "the same layer tuples added to a fresh viewer",
    "dock panel": "a plain magicgui Container of the panel's size docked; the same "
    "slice-crossings layer added",
    "build": "add_surface, same mesh",
    "flatten": "a new canvas: QtViewer of an empty ViewerModel",
    "pick flat (2D)": "the same slice move, dims.point",
    "pick flat (3D)": "the same slice move, dims.point",
    "show cross-sections": "longest of: a bare canvas, same layers, docked; an empty "
    "QtViewer; the marker added; the plot in a bare FigureCanvasQTAgg docked; a progress bar",
    "centerline": "the same curve and spline layers added by napari",
    "session reopen": "the reopened layer tuples added to a fresh viewer",
}

_SCRIPT = textwrap.dedent(
    """
    import json, os, sys, tempfile, time, traceback
    import numpy as np
    import napari
    from qtpy.QtCore import QPoint, Qt, QTimer
    from qtpy.QtTest import QTest
    from qtpy.QtWidgets import QApplication
    from napari_curved_sections.plugin import viewer_api as api
    from napari_curved_sections.plugin import viewer_api_flat as fa

    PLUGIN = "napari-curved-sections"
    app = QApplication.instance() or QApplication([])
    viewer = napari.Viewer(show=True)
    viewer.window.resize(1024, 768)
    ticks, out, env = [], {}, {}
    timer = QTimer()
    timer.timeout.connect(lambda: ticks.append(time.perf_counter()))
    timer.start(20)

    def native(v):
        return v.window._qt_viewer.canvas._scene_canvas.native

    canvas = native(viewer)

    def settle(n=5):
        for _ in range(n):
            app.processEvents()

    def timed(action, busy=lambda obj: False, limit=900.0, canvases=()):
        settle()
        del ticks[:]
        t0 = time.perf_counter()
        ticks.append(t0)
        obj = action()
        while busy(obj) and time.perf_counter() - t0 < limit:
            app.processEvents()
            time.sleep(0.002)
        for c in (canvas, *canvases):
            c.repaint()
        app.processEvents()
        ticks.append(time.perf_counter())
        return obj, {"stall": float(np.diff(ticks).max()), "total": ticks[-1] - t0}

    def step(name, action, busy=lambda obj: False, limit=900.0, canvases=()):
        # a step that fails prints its error; the others still run
        try:
            obj, out[name] = timed(action, busy, limit, canvases)
            return obj
        except Exception as exc:
            traceback.print_exc()
            out[name] = {"error": f"{type(exc).__name__}: {exc}"}
            return None

    def floor(name, action, canvases=()):
        try:
            _, res = timed(action, canvases=canvases)
            out[name]["floor"] = res["stall"]
        except Exception:
            traceback.print_exc()

    def click(widget, pos):
        # a still click, as a user's: press, release at the same pixel
        QTest.mousePress(widget, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pos)
        QTest.mouseRelease(widget, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pos)

    from napari_curved_sections.plugin.samples import sample_pending
    # until every layer of the sample is in (they come one per event-loop turn)
    step("open sample", lambda: viewer.open_sample(PLUGIN, "phantom_small"),
         lambda _: sample_pending(viewer))
    ct = viewer.layers["phantom CT"]
    # until docking's later steps (layout, forms, curve manager) ran, one per turn
    docked = step("dock panel",
                  lambda: viewer.window.add_plugin_dock_widget(PLUGIN, "Ruled surface"),
                  lambda res: getattr(res[1], "turns", None) is not None and res[1].turns.pending)
    if docked is not None:  # napari's floor: the same dock and layer work by napari alone
        from magicgui.widgets import ComboBox, Container, FloatSpinBox, PushButton
        from napari_curved_sections.plugin.viewer_api import curve_manager

        size = docked[1].size()
        box = Container(widgets=[ComboBox(), ComboBox()] + [FloatSpinBox() for _ in range(6)]
                        + [PushButton()])
        box.native.setMinimumSize(size)
        floor("dock panel", lambda: env.setdefault(
            "box", viewer.window.add_dock_widget(box, name="floor", area="right")))
        viewer.window.remove_dock_widget(env.pop("box"))
        settle(20)
        crossings = curve_manager(viewer).crossings
        if crossings is not None:
            data, kwargs, _ = crossings.as_layer_data_tuple()
            kwargs = {k: kwargs[k] for k in ("name", "symbol", "size", "border_width",
                                             "face_color", "border_color", "units")}
            docked_floor = out["dock panel"].get("floor", 0.0)
            floor("dock panel", lambda: env.setdefault(
                "pts", viewer.add_points(data, ndim=3, **kwargs)))
            viewer.layers.remove(env.pop("pts"))
            out["dock panel"]["floor"] = max(docked_floor, out["dock panel"].get("floor", 0.0))
            settle(20)
    curve = [ly for ly in viewer.layers
             if ly.name.startswith("aorta") and type(ly).__name__ == "Points"][0]
    link = step("build", lambda: api.add_ruled_surface(viewer, curve, ct, width=50.0,
                                                      asynchronous=True),
                lambda link: link.busy or link.result is None)

    def surface_floor():
        verts, faces, values = (np.asarray(a) for a in link.layer.data[:3])
        env["floor"] = viewer.add_surface((verts, faces, values), name="floor")

    floor("build", surface_floor)
    if "floor" in env:
        viewer.layers.remove(env.pop("floor"))
    ctl = step("flatten", lambda: fa.flatten_surface(viewer, link.layer, method="parallel",
                                                      asynchronous=True),
               lambda ctl: ctl.busy or ctl.result is None)

    def canvas_floor():  # the flat canvas's one indivisible napari step: a new QtViewer
        from napari.components import ViewerModel
        from napari.qt import QtViewer

        env["canvas floor"] = QtViewer(ViewerModel(title="floor"))

    if ctl is not None:
        floor("flatten", canvas_floor)
        if "canvas floor" in env:
            env.pop("canvas floor").close()
    pts = np.asarray(curve.data).copy()
    pts[len(pts) // 2, 1] += 2.0

    def edit():
        curve.data = pts

    step("curve edit", edit, lambda _: link.busy)
    step("theta change", lambda: link.set_params(theta=10.0), lambda _: link.busy)
    flat_native = None
    if ctl is not None:
        flat = fa.flat_canvas(viewer)
        flat_native = flat.qt_viewer.canvas._scene_canvas.native
        flat.flat_viewer.reset_view()
        settle(20)
    for nd in (2, 3):  # a click on the flat canvas's middle (the fitted image)
        viewer.dims.ndisplay = nd
        settle(20)
        canvas.repaint()
        settle()
        picks = []
        before_pick = tuple(viewer.dims.point)
        if ctl is not None:
            ctl.events.picked.connect(lambda e: picks.append(e.value))
        step(f"pick flat ({nd}D)",
             lambda: click(flat_native, QPoint(flat_native.width() // 2,
                                               flat_native.height() // 2)),
             lambda _: not picks, limit=60.0, canvases=(flat_native,))
        if ctl is not None:
            ctl.events.picked.disconnect()
        if not picks and "error" not in out[f"pick flat ({nd}D)"]:
            out[f"pick flat ({nd}D)"]["error"] = "the click picked nothing"
        elif picks:  # napari's floor: the same slice move (dims point) by napari alone
            picked = tuple(viewer.dims.point)
            viewer.dims.point = before_pick
            settle(20)
            canvas.repaint()

            def move_back():
                viewer.dims.point = picked

            floor(f"pick flat ({nd}D)", move_back)
    viewer.dims.ndisplay = 2
    settle(20)
    labels = viewer.layers["phantom labels"]
    xs_widget = None
    try:
        _, xs_widget = viewer.window.add_plugin_dock_widget(PLUGIN, "Cross-sections")
        xs_widget.reset_choices()
        xs_widget["curve"].value, xs_widget["volume"].value = curve, ct
        xs_widget["labels"].value = labels
        settle(20)
    except Exception:
        traceback.print_exc()
    from napari_curved_sections.plugin.state import state_of

    def sections():
        return [x for x in state_of(viewer).sections if not x.closed]

    def xs_busy(view):
        if view is not None:  # the widget returns the view at once, docked when ready
            return view.busy
        return not sections() or sections()[-1].busy

    step("show cross-sections", lambda: xs_widget(), xs_busy, limit=300.0)
    if sections():
        xs = sections()[-1]
        sec_native = xs.canvas.qt_viewer.canvas._scene_canvas.native
        settle(20)
        runs = []
        for k in range(1, 5):  # a few steps of the panel's slider
            res = step("cross-section step",
                       lambda: xs.slider.setValue(xs.slider.value() + 25),
                       lambda _: xs.busy, canvases=(sec_native,))
            runs.append(out["cross-section step"])
        good = [r for r in runs if "stall" in r]
        if good:
            out["cross-section step"] = {
                "stall": max(r["stall"] for r in good),
                "total": max(r["total"] for r in good),
            }
        # the same curve edit (the point moved back) with the panel open: its profile and
        # section follow the curve too (compare with "curve edit", the panel closed)
        back = np.asarray(curve.data).copy()
        back[len(back) // 2, 1] -= 2.0

        def edit_back():
            curve.data = back

        step("curve edit (sections open)", edit_back, lambda _: link.busy or xs.busy,
             canvases=(sec_native,))
        # napari's (and matplotlib's) floor of Show cross-sections: its parts made by them
        # alone, each as one step: a bare napari canvas with the same two layers and its
        # scale bar docked, the same marker added, the same plot in a bare FigureCanvasQTAgg
        try:
            if "stall" in out.get("show cross-sections", {}):
                from matplotlib.backends.backend_qtagg import FigureCanvasQTAgg
                from napari.components import ViewerModel
                from napari.qt import QtViewer
                from napari_curved_sections.plugin._qt.section_panel import ProfileFigure

                docked, parts = [], {}

                def bare_canvas(dock=True):
                    model = ViewerModel()
                    model.canvas.overlays.scale_bar.visible = True
                    for ly in xs.view_layers() if dock else ():
                        model._add_layer_from_data(*ly.as_layer_data_tuple())
                    qv = QtViewer(model)
                    docked.append((qv, viewer.window.add_dock_widget(qv, area="right")
                                   if dock else None))  # fmt: skip

                def bare_progress():
                    from napari.utils import progress

                    env["xs progress"] = progress(total=0, desc="floor")

                def bare_marker():
                    m = xs.marker_layer
                    env["xs marker"] = viewer.add_points(
                        m.data, size=m.size, face_color="red", ndim=3, units=m.units)

                def bare_plot():
                    plot = FigureCanvasQTAgg(ProfileFigure.of(xs.profile).figure)
                    plot.setMinimumHeight(150)
                    docked.append((plot, viewer.window.add_dock_widget(plot, area="right")))

                made = (("canvas", bare_canvas), ("empty QtViewer", lambda: bare_canvas(False)),
                        ("marker", bare_marker), ("plot", bare_plot),
                        ("progress bar", bare_progress))  # fmt: skip
                for part, make in made:
                    floor("show cross-sections", make)
                    parts[part] = out["show cross-sections"].pop("floor", float("nan"))
                    for widget, dock in docked:
                        if dock is not None:
                            viewer.window.remove_dock_widget(dock)
                        widget.close()
                    del docked[:]
                    if "xs marker" in env:
                        viewer.layers.remove(env.pop("xs marker"))
                    if "xs progress" in env:
                        env.pop("xs progress").close()
                    settle(20)
                out["show cross-sections"]["floor"] = max(parts.values())
                out["show cross-sections"]["floor parts"] = parts
        except Exception:
            traceback.print_exc()
    try:
        _, cl_widget = viewer.window.add_plugin_dock_widget(PLUGIN, "Centerline from labels")
        cl_widget.reset_choices()
        cl_widget["labels"].value = labels
        settle(20)
    except Exception:
        traceback.print_exc()
        cl_widget = None
    n_layers = len(viewer.layers)
    step("centerline", lambda: cl_widget(),
         # the widget returns its job at once (the curve is added when it is done)
         lambda res: res.busy if hasattr(res, "busy") else len(viewer.layers) == n_layers,
         limit=300.0)
    new_layers = list(viewer.layers)[n_layers:]
    if new_layers:  # napari's floor: the same layers (curve, its spline) added by napari
        tuples = [ly.as_layer_data_tuple() for ly in new_layers]
        for ly in new_layers:
            ly.visible = False

        def add_curve_layers():
            env["curve floor"] = [viewer._add_layer_from_data(*t) for t in tuples]

        floor("centerline", add_curve_layers)
        for ly in env.pop("curve floor", []):
            for one in ly if isinstance(ly, list) else [ly]:
                viewer.layers.remove(one)
        for ly in new_layers:
            ly.visible = True
    # session: save, then File > Open of it in a fresh viewer (napari's reader path)
    from napari_curved_sections.plugin.persistence import save_session

    path = os.path.join(tempfile.mkdtemp(), "tutorial.curved.json")
    third = None
    try:
        save_session(viewer, path)
        third = napari.Viewer(show=True)
        third.window.resize(1024, 768)
        settle(20)
    except Exception:
        traceback.print_exc()

    def reopen():
        third.open(path, plugin=PLUGIN)

    def reopen_busy(_):
        from napari_curved_sections.plugin import persistence

        wait = getattr(persistence, "reopening", None)
        return bool(wait is not None and wait(third))

    step("session reopen", reopen, reopen_busy,
         canvases=() if third is None else (native(third),))
    if third is not None:
        out["session reopen"]["layers"] = len(third.layers)
        tuples = [ly.as_layer_data_tuple() for ly in third.layers]
        fourth = napari.Viewer(show=True)
        fourth.window.resize(1024, 768)
        settle(20)

        def add_all():
            for data, kwargs, kind in tuples:
                fourth._add_layer_from_data(data, kwargs, kind)

        floor("session reopen", add_all, canvases=(native(fourth),))
    # napari's floor of "open sample": the same 14 layer tuples (made beforehand) added
    # to a second, fresh viewer by napari alone
    from napari_curved_sections.sample_data._contrib import small_phantom
    tuples = small_phantom()
    second = napari.Viewer(show=True)
    second.window.resize(1024, 768)
    settle()

    def add_sample():
        for data, kwargs, kind in tuples:
            second._add_layer_from_data(data, kwargs, kind)

    floor("open sample", add_sample, canvases=(native(second),))
    print(json.dumps(out))
    sys.stdout.flush()
    from napari_curved_sections import _warmup
    if _warmup._proc is not None:
        _warmup._proc.terminate()
    """
)


def run(quick: bool) -> list[Row]:
    """Benchmark rows (see the module docstring); ``quick``: the warm run only, on the
    caller's ``NUMBA_CACHE_DIR`` (no cold run)."""
    cold, warm = _runs(quick)
    rows = []
    for name in STEPS:
        w, c = warm.get(name, {"error": "not run"}), cold.get(name, {"error": "not run"})
        note = "cold (empty cache) "
        if "stall" in c:
            note += f"{c['stall'] * 1e3:.0f} ms stall, {c['total']:.1f} s to the result"
        else:
            note += c["error"][:80]
        if "stall" not in w:
            rows.append(Row(f"tutorial: longest stall, {name}", float("nan"), "goal", 0.25,
                            f"warm FAILED: {w['error'][:120]}; {note}"))  # fmt: skip
            continue
        note += f"; warm total {w['total']:.2f} s"
        if "floor" in w:
            note += f"; napari's floor ({FLOORS[name]}) {w['floor'] * 1e3:.0f} ms"
            if "floor parts" in w:
                note += (
                    " ("
                    + ", ".join(f"{k} {v * 1e3:.0f}" for k, v in w["floor parts"].items())
                    + ")"
                )
        rows.append(Row(f"tutorial: longest stall, {name}", w["stall"], "goal", 0.25, note))
    return rows


def _runs(quick: bool = False):
    cmd = ["xvfb-run", "-a"] if not os.environ.get("DISPLAY") and shutil.which("xvfb-run") else []
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        if quick:
            env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(
            p for p in (os.path.join(_ROOT, "src"), env.get("PYTHONPATH")) if p
        )
        out = [] if not quick else [{}]
        for _ in range(1 if quick else 2):
            res = subprocess.run(
                [*cmd, sys.executable, "-c", _SCRIPT],
                capture_output=True,
                text=True,
                env=env,
                cwd=_ROOT,
            )
            if os.environ.get("BENCH_TUTORIAL_LOG"):  # the runs' tracebacks, to read
                with open(os.environ["BENCH_TUTORIAL_LOG"], "a") as log:
                    log.write(res.stderr)
            try:
                out.append(json.loads(res.stdout.strip().splitlines()[-1]))
            except (IndexError, ValueError):
                tail = (res.stderr.strip().splitlines() or ["no output"])[-1]
                out.append({name: {"error": f"run failed ({tail})"} for name in STEPS})
    return out
