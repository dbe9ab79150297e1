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
    print(json.dumps({"started": started, "rc": _warmup._proc.returncode,
                      "warm": _warmup.is_warm(), "stats": stats}))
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
    assert res["started"] and res["rc"] == 0 and res["warm"]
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
    monkeypatch.setattr(worker_mod, "start_warmup", lambda: seen.append("start"))
    monkeypatch.setattr(
        worker_mod._warmup, "wait", lambda *a, **k: seen.append(threading.current_thread())
    )
    results = []
    w = worker_mod.SingleWorker(results.append, lambda msg: results.append(msg))
    w.start(np.add, 2, 3)
    qtbot.waitUntil(lambda: bool(results), timeout=30000)
    assert results == [5]
    assert seen[0] == "start"
    assert seen[1] is not threading.main_thread()  # the wait runs in the worker


def test_warm_cache_starts_no_process(tmp_path, monkeypatch):
    monkeypatch.setattr(_warmup, "is_warm", lambda: True)
    monkeypatch.setattr(_warmup, "_proc", None)
    assert _warmup.start() is None and _warmup.wait(0)
