"""First use on an empty numba cache (issues 15, 23, 27): the kernels are compiled by one
warm-up process, never in the napari process; its markers are private and bounded, and
two processes compile each stage once."""

import json
import os
import stat
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import numpy as np
import pytest

from napari_curved_sections import _warmup
from napari_curved_sections.plugin.warmup import NAPARI_SHAPES

SRC = str(Path(__file__).resolve().parents[2] / "src")

_FIRST_USE = textwrap.dedent(
    """
    import json
    import numpy as np
    import napari
    from napari_curved_sections import _warmup
    from napari_curved_sections.plugin import viewer_api as api
    from napari_curved_sections.plugin import viewer_api_flat as fa
    from napari_curved_sections.plugin.first_use import start_warmup

    assert not _warmup.is_warm()
    viewer = napari.Viewer(show=True)
    z, y, x = np.mgrid[0:30, 0:40, 0:48]
    vol = viewer.add_image((np.sin(x / 5.0) + y / 9.0 + z / 7.0).astype(np.float32))
    curves = []
    for i, zz in enumerate((5.0, 12.0, 19.0, 26.0)):
        xs = np.linspace(5.0, 40.0, 6)
        pts = np.stack([np.full_like(xs, zz), 15 + 4 * np.sin(xs / 8 + i), xs], 1)
        curves.append(api.add_marker_curve(viewer, pts, name=f"c{i}"))
    # what the plugin's first widget does, then the Build at once: the warm-up process has
    # not compiled the Build's stage yet (on an idle machine it can finish it while napari
    # adds layers, and the Build would then rightly run at once)
    started = start_warmup()
    link = api.add_coons_surface(viewer, curves, vol, asynchronous=True)  # Build
    handle_first = link.result is None  # returned before the surface existed
    assert link.wait(900)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")  # Flatten
    assert ctl.wait(900)
    start = ctl.anchor + ctl.result.flat.focus_xy
    for k in range(1, 4):  # drag
        ctl.drag_to(start + k, preview=True)
        assert ctl.wait(300)
    ctl.drag_to(start + 4, preview=False)
    assert ctl.wait(300)
    stats = {name: (sum(d._cache_hits.values()), sum(d._cache_misses.values()))
             for name, d in _warmup.kernels()}
    needed = [*_warmup.stages_for("flatten", "float32"), "napari-shapes"]
    print(json.dumps({"started": started, "missing": _warmup.missing(needed),
                      "stats": stats, "handle_first": handle_first}))
    _warmup._proc.terminate()  # the other dtypes' stages are not needed here
    viewer.close()
    """
)


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_first_use_loads_kernels_compiled_by_the_warmup_process(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}  # empty cache
    out = subprocess.run(
        [sys.executable, "-c", _FIRST_USE],
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["started"] and res["missing"] == [] and res["handle_first"]
    stats = res["stats"]
    compiled_here = {name: m for name, (_h, m) in stats.items() if m}
    assert compiled_here == {}  # nothing compiled in the napari process
    loaded = {name for name, (h, _m) in stats.items() if h}
    # the Build (Coons geometry, sampling), Flatten and drag kernels came from the cache
    assert "sampling._kernels._rasterize" in loaded
    for module in ("geometry._kernels", "flatten._kernels", "sampling._kernels"):
        assert any(name.startswith(module) for name in loaded), module


_SAMPLE_AFTER_SHAPES_STAGE = textwrap.dedent(
    """
    import json
    import napari
    from numba.core.registry import CPUDispatcher
    from napari.layers.shapes import _accelerated_triangulate_numba as tri
    from napari_curved_sections import _warmup
    from napari_curved_sections.plugin import first_use
    from napari_curved_sections.plugin.samples import wait_for_sample

    first_use._state["disabled"] = True  # no warm-up process: napari compiles what it lacks
    viewer = napari.Viewer(show=True)
    viewer.open_sample("napari-curved-sections", "phantom_small")
    wait_for_sample(viewer)  # the curves' spline displays: 3D paths, drawn in 2D
    viewer.window._qt_viewer.canvas.native.repaint()
    viewer.dims.ndisplay = 3
    viewer.window._qt_viewer.canvas.native.repaint()
    napari_stats = {name: (sum(d._cache_hits.values()), sum(d._cache_misses.values()))
                    for name, d in vars(tri).items() if isinstance(d, CPUDispatcher)}
    ours = {name: sum(d._cache_misses.values()) for name, d in _warmup.kernels()}
    print(json.dumps({"napari": napari_stats, "ours": ours, "layers": len(viewer.layers)}))
    viewer.close()
    """
)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_the_sample_compiles_nothing_after_the_napari_shapes_stage(tmp_path):
    """Issue 23: on an empty cache, once the warm-up's ``napari-shapes`` stage has run (in
    its own process), opening the sample in napari compiles no kernel: napari's Shapes
    kernels for the curves' spline displays come from numba's cache. napari's own warm-up
    skipped the edge-mesh kernel, which then compiled on the UI thread (19.5 s)."""
    from napari_curved_sections.sample_data._contrib import small_phantom

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}  # empty cache
    stage = "from napari_curved_sections.plugin.warmup import warm_napari_shapes as w; w()"
    for script in (stage, _SAMPLE_AFTER_SHAPES_STAGE):
        out = subprocess.run(
            [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=900
        )
        assert out.returncode == 0, out.stderr[-3000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["layers"] == len(small_phantom())  # every layer of the sample is in
    compiled = {name: m for name, (_h, m) in res["napari"].items() if m}
    assert compiled == {}  # nothing of napari's compiled in the napari process
    assert res["napari"]["generate_2D_edge_meshes"][0] > 0  # the edges: from the cache
    assert {name: m for name, m in res["ours"].items() if m} == {}


def test_worker_jobs_wait_for_the_warmup_off_the_ui_thread(monkeypatch, qtbot):
    from napari_curved_sections.plugin import worker as worker_mod

    seen = []

    def request(stages):
        seen.append(("request", tuple(stages), threading.current_thread()))
        return False  # not cached yet

    monkeypatch.setattr(worker_mod.first_use, "request", request)
    monkeypatch.setattr(
        worker_mod._warmup,
        "wait",
        lambda stages, **k: seen.append(("wait", tuple(stages), threading.current_thread())),
    )
    results = []
    w = worker_mod.SingleWorker(
        results.append, lambda msg: results.append(msg), warm=lambda: ["build-float32"]
    )
    w.start(np.add, 2, 3)
    qtbot.waitUntil(lambda: bool(results), timeout=30000)
    assert results == [5]
    # asked on the UI thread (it may show a progress bar), waited in the worker
    assert seen[0] == ("request", ("build-float32",), threading.main_thread())
    assert seen[1][:2] == ("wait", ("build-float32",))
    assert seen[1][2] is not threading.main_thread()


@pytest.fixture
def markers(tmp_path, monkeypatch):
    """The warm-up's marker directory in ``tmp_path`` (private, as :func:`_dir` makes it)."""
    d = tmp_path / "markers"
    d.mkdir(mode=0o700)
    monkeypatch.setattr(_warmup, "_dir", lambda: d)
    return d


def test_requested_stages_jump_the_queue(markers, monkeypatch, capsys):
    """The process runs what a job asked for first, re-reading the requests between stages,
    and prints one progress line per stage (what scripts/dev.sh shows)."""
    ran = []

    def run_stage(stage):
        ran.append(stage)
        if stage == "build-float32":  # a job asks for int16 while the first stage runs
            assert not _warmup.need(["build-int16", "flatten"])

    monkeypatch.setattr(_warmup, "run_stage", run_stage)
    monkeypatch.setattr(_warmup, "start", lambda keys=(): None)
    assert _warmup.main(["--dtype", "float32"]) == 0
    assert ran[:3] == ["build-float32", "build-int16", "flatten"]
    assert len(ran) == len(set(ran))  # each stage once
    assert set(_warmup._default_stages(["float32"])) <= set(ran)
    assert _warmup.is_warm() and not _warmup.missing(_warmup.stages_for("flatten", "uint8x3"))
    rgb = ["build-uint8x3", "flatten", "render-uint8x3"]
    assert _warmup.stages_for("flatten", "uint8x3") == rgb
    assert NAPARI_SHAPES in ran  # the plugin's own stage runs in the same queue
    radial = _warmup.stages_for("flatten", "int16", chunked=True, method="radial")
    assert {"flatten-radial", "chunked", "build-int16"} <= set(radial)
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"warm-up 1/{len(ran)} 0% build-float32"
    assert lines[1].startswith(f"warm-up 2/{len(ran)} ") and lines[1].endswith("% build-int16")
    assert lines[-1] == "warm-up 100% done"


def test_a_failing_stage_does_not_stop_the_rest(markers, monkeypatch, capsys):
    def run_stage(stage):
        if stage == "flatten":
            raise RuntimeError("boom")

    monkeypatch.setattr(_warmup, "run_stage", run_stage)
    assert _warmup.main([]) == 0
    assert _warmup.missing(["flatten", "build-float32"]) == ["flatten"]
    assert not _warmup.is_warm()  # not all done: the next start tries again
    assert "flatten failed" in capsys.readouterr().err


def test_warm_cache_starts_no_process(monkeypatch):
    monkeypatch.setattr(_warmup, "is_warm", lambda: True)
    monkeypatch.setattr(_warmup, "_proc", None)
    assert _warmup.start() is None and _warmup.wait(timeout=0)


_RACER = textwrap.dedent(
    """
    import os, sys, time
    from pathlib import Path
    from napari_curved_sections import _warmup

    _warmup._dir = lambda: Path(sys.argv[1])

    def run_stage(stage):
        with open(sys.argv[2], "a") as f:
            f.write(f"{os.getpid()} {stage}\\n")
        time.sleep(0.05)

    _warmup.run_stage = run_stage
    sys.exit(_warmup.main([]))
    """
)


def test_two_processes_run_each_stage_once(markers, tmp_path):
    """Two napari processes start their warm-ups at once: the lock lets one compile, the
    other waits and then finds every stage done."""
    log = tmp_path / "ran.log"
    env = {**os.environ, "PYTHONPATH": SRC}
    procs = [
        subprocess.Popen([sys.executable, "-c", _RACER, str(markers), str(log)], env=env)
        for _ in range(2)
    ]
    assert [p.wait(timeout=600) for p in procs] == [0, 0]
    ran = [line.split()[1] for line in log.read_text().splitlines()]
    core = [s for s in _warmup._default_stages() if s not in _warmup._EXTRA]
    assert sorted(ran) == sorted(core)  # each stage once, in all
    assert not _warmup.missing(core)


def test_markers_are_private_and_bounded(markers, monkeypatch):
    """Issue 27: nothing is followed through a symlink, the request file feeds at most
    REQUEST_MAX bytes of known stage names, marker files are 0600."""
    key = _warmup._key()
    victim = markers.parent / "victim.txt"
    victim.write_text("mine")
    (markers / f"{key}.flatten").symlink_to(victim)  # a planted marker is not "done"
    assert _warmup.missing(["flatten"]) == ["flatten"]
    _warmup._create("flatten")  # O_EXCL | O_NOFOLLOW: the victim is not written
    assert victim.read_text() == "mine"
    (markers / f"{key}.current").symlink_to(victim)
    _warmup._write_current("5 flatten")  # replaces the link, never writes through it
    assert victim.read_text() == "mine"
    assert (markers / f"{key}.current").read_text() == "5 flatten"
    req = markers / f"{key}.request"
    req.write_bytes(b"build-int16 rm-rf " + b"x" * (10 << 20) + b" vessel")
    assert _warmup._requests() == ["build-int16"]  # 4 KiB read, unknown names dropped
    _warmup._create("vessel")
    mode = (markers / f"{key}.vessel").stat().st_mode
    assert stat.S_IMODE(mode) == 0o600


def test_marker_dir_is_beside_numbas_cache_and_private(tmp_path):
    """Markers go where numba caches the kernels (here NUMBA_CACHE_DIR), in a 0700
    directory; a directory of the wrong mode or a symlink there disables them."""
    code = (
        "from napari_curved_sections import _warmup\n"
        "from napari_curved_sections.sampling import _kernels\n"
        "print(_warmup._dir(), _kernels._rasterize._cache._cache_path)\n"
    )
    env = {**os.environ, "PYTHONPATH": SRC, "NUMBA_CACHE_DIR": str(tmp_path / "c")}
    run = lambda: subprocess.run(  # noqa: E731
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    marker_dir, cache = run()
    assert Path(marker_dir).parent == Path(cache) and Path(cache).is_relative_to(tmp_path)
    assert stat.S_IMODE(Path(marker_dir).stat().st_mode) == 0o700
    os.chmod(marker_dir, 0o777)  # someone opened it up: not trusted any more
    assert run()[0] == "None"
    os.rmdir(marker_dir)
    os.symlink(tmp_path, marker_dir)
    assert run()[0] == "None"
