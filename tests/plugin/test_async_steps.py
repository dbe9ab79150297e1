"""Issue 23: the Build and the Flatten return a handle at once and never freeze the window
for their whole work: the computing runs in worker threads, the canvas is docked and the
flat view's layers are added over several event-loop turns, and what is drawn equals a
synchronous flatten of the same surface."""

import itertools
import threading

import numpy as np
import pytest
from _plugin_refs import threads_of_calls
from qtpy.QtCore import QTimer

from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin._qt.turns import Turns
from napari_curved_sections.plugin.flat import controller as controller_mod
from napari_curved_sections.plugin.flat import drawing


@pytest.fixture
def turn_counter(qtbot):
    """A counter a 0 ms repeating timer increments: one step per event-loop turn."""
    box = {"n": 0}
    timer = QTimer()
    timer.timeout.connect(lambda: box.__setitem__("n", box["n"] + 1))
    timer.start(0)
    yield box
    timer.stop()


def test_turns_run_one_step_per_turn_in_order(qtbot, turn_counter):
    seen = []
    done = []
    turns = Turns(lambda: done.append(True))
    for k in range(4):
        turns.add(lambda k=k: seen.append((k, turn_counter["n"])))
    assert turns.pending and seen == []  # nothing runs inside add()
    qtbot.waitUntil(lambda: not turns.pending, timeout=5000)
    assert [k for k, _ in seen] == [0, 1, 2, 3] and done == [True]
    ticks = [n for _, n in seen]
    assert all(b > a for a, b in itertools.pairwise(ticks))  # other turns between
    # flush runs the rest now, cancel drops it
    turns.add(lambda: seen.append(("flushed", 0)))
    turns.flush()
    assert seen[-1] == ("flushed", 0) and not turns.pending and done == [True, True]
    turns.add(lambda: seen.append(("cancelled", 0)))
    turns.cancel()
    qtbot.wait(100)
    assert seen[-1] == ("flushed", 0) and not turns.pending


def _surface(viewer, vol):
    t = np.linspace(0.0, 1.0, 7)
    pts = np.stack([np.full_like(t, 12.0), 10 + 12 * t + 3 * np.sin(4 * t), 8 + 30 * t], 1)
    curve = api.add_marker_curve(viewer, pts, name="arc")
    return api.add_ruled_surface(viewer, curve, vol, width=14.0, name="sheet")


def test_asynchronous_build_returns_at_once_and_textures_in_a_worker(
    viewer, volume_layer, monkeypatch, qtbot
):
    from napari_curved_sections.plugin import surfaces

    threads = threads_of_calls(monkeypatch, surfaces, "compute_surface")
    link = _surface(viewer, volume_layer)
    sync_result = link.rebuild()  # the reference: a synchronous rebuild on this thread
    viewer.layers.remove(link.layer)
    threads.clear()
    curve = viewer.layers["arc"]
    link = api.add_ruled_surface(viewer, curve, volume_layer, width=14.0, asynchronous=True)
    # the untextured mesh is on screen, the worker starts only after its first frame
    assert link.layer in viewer.layers and link.busy and not link._jobs.running
    assert threads == []
    assert link.wait(60)
    assert threads and all(t is not threading.main_thread() for t in threads)
    np.testing.assert_allclose(link.layer.vertices, sync_result.vertices)
    np.testing.assert_allclose(link.layer.vertex_values, sync_result.values, rtol=1e-6)


def test_asynchronous_flatten_adds_its_layers_over_turns_from_a_worker(
    viewer, volume_layer, monkeypatch, qtbot, turn_counter
):
    link = _surface(viewer, volume_layer)
    reference = fa.flatten_surface(viewer, link.layer, method="parallel")  # synchronous
    ref_image = np.asarray(reference.layers["image"].data).copy()
    ref_kinds = set(reference.layers)
    ref_overlays = reference.layers["overlays"].nshapes
    fa.close_flat_views(viewer)

    threads = {}
    render, prepare = controller_mod.FlatViewController._render, drawing.prepare

    def rec_render(self, *args, **kwargs):
        threads["render"] = threading.current_thread()
        return render(self, *args, **kwargs)

    def rec_prepare(r):
        threads["prepare"] = threading.current_thread()
        return prepare(r)

    monkeypatch.setattr(controller_mod.FlatViewController, "_render", rec_render)
    monkeypatch.setattr(controller_mod, "prepare", rec_prepare)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel", asynchronous=True)
    # a handle at once: nothing rendered, the canvas made but docked on a later turn
    assert ctl.result is None and ctl.busy and ctl.layers == {}
    canvas = fa.flat_canvas(viewer, dock=False)
    assert not getattr(canvas, "_docked", False)
    added = []
    canvas.flat_viewer.layers.events.inserted.connect(
        lambda e: added.append((e.value.name, turn_counter["n"]))
    )
    assert ctl.wait(120)
    assert canvas._docked and canvas.isVisible()
    assert set(ctl.layers) == ref_kinds
    assert threads["render"] is not threading.main_thread()
    assert threads["prepare"] is not threading.main_thread()  # overlays made off the UI
    # each layer on its own event-loop turn
    ticks = [n for _, n in added]
    assert len(added) == len(ref_kinds)
    assert all(b > a for a, b in itertools.pairwise(ticks)), added
    # the same picture as the synchronous flatten
    np.testing.assert_allclose(np.asarray(ctl.layers["image"].data), ref_image, rtol=1e-6)
    assert ctl.layers["overlays"].nshapes == ref_overlays


def test_a_synchronous_call_during_the_turns_draws_everything_first(viewer, volume_layer, qtbot):
    link = _surface(viewer, volume_layer)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel", asynchronous=True)
    qtbot.waitUntil(lambda: "image" in ctl.layers, timeout=60000)
    r = ctl.render_now(False, phi=15.0)  # a script's call while layers are still coming
    assert {"image", "distortion", "focus", "overlays", "roi", "measure"} <= set(ctl.layers)
    assert ctl.result is r and r.spec.phi == 15.0
    assert ctl.wait(60) and ctl.result is r  # the first frame did not come back over it
