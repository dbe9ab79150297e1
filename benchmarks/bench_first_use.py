"""First use and live edits at napari's floor (issue 15), in a real viewer (Xvfb).

Rows:

* ``first use: compile every kernel (CPU)`` / ``(wall)`` — the plugin's warm-up (every
  default stage, in its order: every kernel the plugin uses, the package's, then napari's
  Shapes kernels, given apart in the note) in ONE fresh process on an EMPTY numba cache
  (a fresh temporary ``NUMBA_CACHE_DIR``); CPU is the child's user + system time
  (``resource.getrusage``), which a shared machine inflates much less than wall time; the
  note gives the 1-minute load average before and after. Peer: the goal of issue 23 (60 s
  of CPU; 226 s before). ``BENCH_FIRST_USE_COMPILE_ONLY=1`` prints only the compile rows.
* ``first use: compile stage <stage>`` — the same run, stage by stage
  (``time.process_time`` in the process: the kernels that stage is the first to need;
  ``import``: importing the package and napari's Shapes module); the note gives its wall
  time. ``BENCH_FIRST_USE_STAGES=0`` leaves these rows out.
* ``first use: longest stall, first <step>`` — on an EMPTY numba cache (a fresh
  temporary ``NUMBA_CACHE_DIR``, a fresh process): the first Build (asynchronous Coons
  surface, as the widget does) until the textured surface is drawn, then the first
  Flatten (as the widget does), a drag frame and its release, while a 20 ms QTimer
  records its ticks: the longest gap between ticks in each step. Ours: the plugin as
  shipped (the panel starts the background warm-up process). Peer: the same with the
  warm-up disabled (the kernels compile in the napari process, as before issue 15). The
  note gives the same step on the warm cache the peer run left (a second process).
* ``first use: time to first surface`` — the same runs, from the Build to the textured
  surface drawn; the note counts the kernels compiled in the napari process.
* ``θ change → textured surface`` — a ruled surface on the small phantom: set θ, until
  the Surface layer holds the new mesh and texture and the canvas has repainted. Peer:
  napari's floor, one mesh update of the same size (``layer.data = ...``) + repaint.

Needs a display: without ``DISPLAY`` the measurement re-runs itself under ``xvfb-run -a``.
Run: ``python -m benchmarks first_use``.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np

from benchmarks._harness import Row

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

_FIRST_USE = textwrap.dedent(
    """
    import json, sys, time
    import numpy as np
    import napari
    from qtpy.QtCore import QTimer
    from qtpy.QtWidgets import QApplication
    from napari_curved_sections import _warmup
    from napari_curved_sections.plugin import first_use
    from napari_curved_sections.plugin import viewer_api as api
    from napari_curved_sections.plugin import viewer_api_flat as fa

    warm = sys.argv[1] == "warmup"
    if not warm:
        first_use._state["disabled"] = True  # as before issue 15: no warm-up process
    app = QApplication.instance() or QApplication([])
    viewer = napari.Viewer(show=True)
    z, y, x = np.mgrid[0:64, 0:64, 0:64]
    vol = viewer.add_image((np.sin(x / 5.0) + y / 9.0 + z / 7.0).astype(np.float32))
    curves = []
    for i, zz in enumerate((5.0, 22.0, 39.0, 56.0)):
        xs = np.linspace(5.0, 58.0, 6)
        pts = np.stack([np.full_like(xs, zz), 30 + 6 * np.sin(xs / 8 + i), xs], 1)
        curves.append(api.add_marker_curve(viewer, pts, name=f"c{i}"))
    for _ in range(20):
        app.processEvents()
    if warm:
        first_use.start_warmup(viewer)  # the plugin's panel opening
    ticks = []
    timer = QTimer()
    timer.timeout.connect(lambda: ticks.append(time.perf_counter()))
    timer.start(20)
    out = {}

    def phase(name, step, busy):
        del ticks[:]
        t0 = time.perf_counter()
        ticks.append(t0)
        obj = step()
        while busy(obj) and time.perf_counter() - t0 < 1800:
            app.processEvents()
            time.sleep(0.002)
        viewer.window._qt_viewer.canvas._scene_canvas.native.repaint()
        out[name] = time.perf_counter() - t0
        app.processEvents()
        ticks.append(time.perf_counter())
        out[name + " stall"] = float(np.diff(ticks).max())
        return obj

    # Build (asynchronous, as the widget), Flatten (as the widget), a drag frame, release
    link = phase("build", lambda: api.add_coons_surface(viewer, curves, vol, asynchronous=True),
                 lambda link: link.busy)
    ctl = phase("flatten", lambda: fa.flatten_surface(viewer, link.layer, method="parallel"),
                lambda ctl: ctl.busy)
    start = ctl.anchor + ctl.result.flat.focus_xy
    phase("drag", lambda: ctl.drag_to(start + 2.0, preview=True), lambda _: ctl.busy)
    phase("release", lambda: ctl.drag_to(start + 2.0, preview=False), lambda _: ctl.busy)
    out["compiled here"] = sum(sum(d._cache_misses.values()) for _n, d in _warmup.kernels())
    print(json.dumps(out))
    if _warmup._proc is not None:
        _warmup._proc.terminate()
    """
)


def run(quick: bool) -> list[Row]:
    """Benchmark rows (see the module docstring)."""
    rows = _compile_rows()
    if os.environ.get("BENCH_FIRST_USE_COMPILE_ONLY"):
        return rows
    after = _first_use("warmup")
    before, warm = _first_use("none", again=True)
    for phase in ("build", "flatten", "drag", "release"):
        rows.append(
            Row(
                f"first use: longest stall, first {phase}",
                after[f"{phase} stall"],
                "kernels compiled in-process",
                before[f"{phase} stall"],
                f"empty numba cache; warm cache: {warm[f'{phase} stall'] * 1e3:.0f} ms; "
                "20 ms timer",
            )
        )
    rows.append(
        Row(
            "first use: time to first surface",
            after["build"],
            "kernels compiled in-process",
            before["build"],
            f"empty numba cache; warm cache: {warm['build']:.2f} s; kernels compiled in "
            f"the napari process: ours {after['compiled here']}, "
            f"in-process {before['compiled here']}",
        )
    )
    theta = _theta(quick)
    rows.append(
        Row(
            "θ change → textured surface",
            theta["edit"],
            "napari mesh update + repaint",
            theta["floor"],
            f"ratio {theta['edit'] / theta['floor']:.2f} (goal <= 2); "
            f"{theta['n_vertices']} vertices; median of {theta['n']}",
        )
    )
    return rows


def compile_cost(src: str | None = None) -> dict:
    """What the plugin's warm-up costs on an EMPTY numba cache, in one fresh process.

    The process runs every default stage in the plugin's order (``_warmup.run_stage``, as
    ``python -m napari_curved_sections.plugin.warmup`` does, without its marker files), so
    napari's Shapes stage is included. Returns ``cpu`` and ``wall`` (the whole process:
    the child's user + system time from ``resource.getrusage``, interpreter start and
    imports included), ``stages`` (``{stage: [CPU s, wall s]}``, ``"import"`` for
    importing the package and napari's Shapes module), ``ours`` / ``napari`` (the CPU of
    the package's stages and imports / of napari's Shapes stage) and ``load`` (1-minute
    load average before and after).

    ``src``: the package's source folder to run (default: this checkout's ``src``; an
    older checkout gives the "before" figure on the same machine).
    """
    src = src or os.path.join(_ROOT, "src")
    out = {"load": [os.getloadavg()[0]]}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": src}
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        res = subprocess.run(
            [sys.executable, "-c", _STAGES],
            check=True,
            env=env,
            cwd=_ROOT,
            capture_output=True,
            text=True,
        )
        out["wall"] = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    out["cpu"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    out["stages"] = json.loads(res.stdout.strip().splitlines()[-1])
    out["napari"] = out["stages"].get("napari-shapes", [0.0])[0]
    out["ours"] = out["cpu"] - out["napari"]
    out["load"].append(os.getloadavg()[0])
    return out


_STAGES = textwrap.dedent(
    """
    import json, time
    t0, w0 = time.process_time(), time.perf_counter()
    from napari_curved_sections import _warmup
    from napari_curved_sections.plugin import warmup  # noqa: F401 - napari's Shapes stage
    out = {"import": [time.process_time() - t0, time.perf_counter() - w0]}
    for stage in _warmup._default_stages():
        t, w = time.process_time(), time.perf_counter()
        _warmup.run_stage(stage)
        out[stage] = [time.process_time() - t, time.perf_counter() - w]
    print(json.dumps(out))
    """
)


def _compile_rows() -> list[Row]:
    c = compile_cost()
    load = f"load {c['load'][0]:.1f} -> {c['load'][1]:.1f} (uptime, 1 min)"
    rows = [
        Row(
            "first use: compile every kernel (CPU)",
            c["cpu"],
            "goal (issue 23; 226 s before)",
            60.0,
            f"empty numba cache, the plugin's warm-up in one fresh process, child CPU: the "
            f"package's stages and the process {c['ours']:.1f} s + napari's Shapes kernels "
            f"{c['napari']:.1f} s; {load}",
        ),
        Row(
            "first use: compile every kernel (wall)",
            c["wall"],
            "CPU time of the same run",
            c["cpu"],
            f"wall grows with the machine's load; {load}",
        ),
    ]
    if os.environ.get("BENCH_FIRST_USE_STAGES", "1") == "0":
        return rows
    total = sum(cpu for cpu, _wall in c["stages"].values())
    rows += [
        Row(
            f"first use: compile stage {stage} (CPU)",
            cpu,
            "",
            None,
            f"the same run; wall {wall:.1f} s; {100 * cpu / total:.0f}% of all stages' CPU",
        )
        for stage, (cpu, wall) in c["stages"].items()
    ]
    return rows


def _display_cmd() -> list[str]:
    if not os.environ.get("DISPLAY") and shutil.which("xvfb-run"):
        return ["xvfb-run", "-a"]
    return []


def _first_use(mode: str, *, again: bool = False):
    """One run on an empty cache (and, with ``again``, a second one on the cache it left)."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        env["PYTHONPATH"] = os.pathsep.join(
            p for p in (os.path.join(_ROOT, "src"), env.get("PYTHONPATH")) if p
        )
        runs = []
        for _ in range(2 if again else 1):
            out = subprocess.run(
                [*_display_cmd(), sys.executable, "-c", _FIRST_USE, mode],
                capture_output=True,
                text=True,
                check=True,
                env=env,
                cwd=_ROOT,
            ).stdout
            runs.append(json.loads(out.strip().splitlines()[-1]))
    return runs if again else runs[0]


def _theta(quick: bool) -> dict:
    if _display_cmd():
        code = (
            f"import json, benchmarks.bench_first_use as b; print(json.dumps(b._theta({quick})))"
        )
        out = subprocess.run(
            [*_display_cmd(), sys.executable, "-c", code],
            capture_output=True,
            text=True,
            check=True,
            cwd=_ROOT,
        ).stdout
        return json.loads(out.strip().splitlines()[-1])
    import napari
    from qtpy.QtWidgets import QApplication

    from napari_curved_sections.plugin import first_use
    from napari_curved_sections.plugin import viewer_api as api
    from napari_curved_sections.sample_data import make_phantom

    first_use._state["disabled"] = True  # steady state: no warm-up process running
    app = QApplication.instance() or QApplication([])
    viewer = napari.Viewer(show=True)
    viewer.window.resize(1024, 768)
    viewer.open_sample("napari-curved-sections", "phantom_small")
    from napari_curved_sections.plugin.samples import wait_for_sample

    wait_for_sample(viewer)  # the curves come one per event-loop turn
    ct = viewer.layers["phantom CT"]
    ph = make_phantom("small")
    curve = api.add_marker_curve(viewer, np.asarray(ph.curves["aorta"], float), name="aorta")
    viewer.dims.ndisplay = 3
    link = api.add_ruled_surface(viewer, curve, ct, width=50.0)
    canvas = viewer.window._qt_viewer.canvas._scene_canvas
    done = []
    link.events.rebuilt.connect(lambda e: done.append(1))
    n = 8 if quick else 20
    edits = []
    for i in range(n + 2):
        time.sleep(0.06)
        app.processEvents()
        done.clear()
        t0 = time.perf_counter()
        link.set_params(theta=10.0 * (i % 2))
        while not done and time.perf_counter() - t0 < 30:
            app.processEvents()
            time.sleep(0.0005)
        canvas.native.repaint()
        app.processEvents()
        if i >= 2:
            edits.append(time.perf_counter() - t0)
    layer = link.layer
    verts, faces, values = (np.asarray(a) for a in layer.data[:3])
    floor = []
    for i in range(n + 2):
        app.processEvents()
        t0 = time.perf_counter()
        layer.data = (verts + np.float32(0.01 * (i % 2)), faces, values)
        canvas.native.repaint()
        app.processEvents()
        if i >= 2:
            floor.append(time.perf_counter() - t0)
    viewer.close()
    return {
        "edit": float(np.median(edits)),
        "floor": float(np.median(floor)),
        "n": n,
        "n_vertices": len(verts),
    }
