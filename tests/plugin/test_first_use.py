"""First use on an empty numba cache (issue 15): the kernels are compiled by the warm-up
process, never in the napari process — its Build, Flatten and drag only load them."""

import json
import os
import subprocess
import sys
import textwrap
import threading

import numpy as np

from napari_curved_sections import _warmup
from napari_curved_sections.plugin.warmup import NAPARI_SHAPES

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
    started = start_warmup()  # what the plugin's first widget does
    curves = []
    for i, zz in enumerate((5.0, 12.0, 19.0, 26.0)):
        xs = np.linspace(5.0, 40.0, 6)
        pts = np.stack([np.full_like(xs, zz), 15 + 4 * np.sin(xs / 8 + i), xs], 1)
        curves.append(api.add_marker_curve(viewer, pts, name=f"c{i}"))
    link = api.add_coons_surface(viewer, curves, vol, asynchronous=True)  # Build
    assert link.wait(900)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")  # Flatten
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
                      "stats": stats}))
    _warmup._proc.terminate()  # the other dtypes' stages are not needed here
    viewer.close()
    """
)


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
    assert res["started"] and res["missing"] == []
    stats = res["stats"]
    compiled_here = {name: m for name, (_h, m) in stats.items() if m}
    assert compiled_here == {}  # nothing compiled in the napari process
    loaded = {name for name, (h, _m) in stats.items() if h}
    # the Build (Coons geometry, sampling), Flatten and drag kernels came from the cache
    assert "sampling._kernels.rasterize" in loaded
    for module in ("geometry._kernels", "flatten._kernels", "sampling._kernels"):
        assert any(name.startswith(module) for name in loaded), module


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


def test_requested_stages_jump_the_queue(tmp_path, monkeypatch):
    """The process runs what a job asked for first, re-reading the requests between stages."""
    monkeypatch.setattr(_warmup, "_stamp", lambda: tmp_path / "warm")
    ran = []

    def run_stage(stage):
        ran.append(stage)
        if stage == "build-float32":  # a job asks for int16 while the first stage runs
            (tmp_path / "warm.request").write_text("build-int16\nflatten\n")

    monkeypatch.setattr(_warmup, "run_stage", run_stage)
    assert _warmup.main(["--dtype", "float32"]) == 0
    assert ran[:3] == ["build-float32", "build-int16", "flatten"]
    assert len(ran) == len(set(ran))  # each stage once
    assert set(_warmup._default_stages(["float32"])) <= set(ran)
    assert _warmup.is_warm() and not _warmup.missing(_warmup.stages_for("flatten", "uint8x3"))
    rgb = ["build-uint8x3", "flatten", "render-uint8x3"]
    assert _warmup.stages_for("flatten", "uint8x3") == rgb
    assert NAPARI_SHAPES in ran  # the plugin's own stage runs in the same queue
    radial = _warmup.stages_for("flatten", "int16", chunked=True, method="radial")
    assert {"flatten-radial", "chunked-int16", "build-int16"} <= set(radial)


def test_a_failing_stage_does_not_stop_the_rest(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(_warmup, "_stamp", lambda: tmp_path / "warm")

    def run_stage(stage):
        if stage == "flatten":
            raise RuntimeError("boom")

    monkeypatch.setattr(_warmup, "run_stage", run_stage)
    assert _warmup.main([]) == 0
    assert _warmup.missing(["flatten", "build-float32"]) == ["flatten"]
    assert not _warmup.is_warm()  # not all done: the next start tries again
    assert "flatten failed" in capsys.readouterr().err


def test_warm_cache_starts_no_process(tmp_path, monkeypatch):
    monkeypatch.setattr(_warmup, "is_warm", lambda: True)
    monkeypatch.setattr(_warmup, "_proc", None)
    assert _warmup.start() is None and _warmup.wait(timeout=0)
