"""Issue 23: the Build and the Flatten return a handle at once and never freeze the window
for their whole work: the computing runs in worker threads, the canvas is docked and the
flat view's layers are added over several event-loop turns, and what is drawn equals a
synchronous flatten of the same surface."""

import itertools
import threading

import numpy as np
from _plugin_refs import threads_of_calls

from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin._qt.turns import Turns
from napari_curved_sections.plugin._util import text_overlay
from napari_curved_sections.plugin.flat import controller as controller_mod
from napari_curved_sections.plugin.flat import drawing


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
    ref_text = text_overlay(reference.flat_viewer).text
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
    added, shown, texts = [], {}, []

    def on_insert(e):
        ly = e.value
        added.append((ly.name, turn_counter["n"]))
        ly.events.visible.connect(
            lambda ev: shown.setdefault(ly.name, turn_counter["n"]) if ly.visible else None
        )

    canvas.flat_viewer.layers.events.inserted.connect(on_insert)
    overlay = text_overlay(canvas.flat_viewer)
    overlay.events.text.connect(lambda value: texts.append((str(value), turn_counter["n"])))
    assert ctl.wait(120)
    assert canvas._docked and canvas.isVisible() and canvas.updatesEnabled()
    assert set(ctl.layers) == ref_kinds
    # the Points and Shapes layers are added hidden and drawn (shaders) on a later turn
    inserted = dict(added)
    for kind in ("focus", "overlays", "roi", "measure"):
        name = ctl.layers[kind].name
        assert ctl.layers[kind].visible and shown[name] > inserted[name], kind
    # the orientation text grows over turns (its glyphs), ending as a synchronous one
    assert texts[-1][0] == ref_text and ref_text
    assert len(texts) >= 2 and all(b[1] > a[1] for a, b in itertools.pairwise(texts))
    assert all(b[0].startswith(a[0]) for a, b in itertools.pairwise(texts))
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


def _on_steps(viewer) -> bool:
    """True when the dims point is on every slider's step (nothing left to snap)."""
    d = viewer.dims
    return all(
        p == r.start + k * (r.step or 1)
        for p, r, k in zip(d.point, d.range, d.current_step, strict=True)
    )


def test_the_pick_marker_comes_with_the_flat_view_and_a_click_moves_the_slice_after(
    viewer, volume_layer, qtbot, turn_counter
):
    link = _surface(viewer, volume_layer)
    active = viewer.layers.selection.active
    main_added, flat_added, shown = [], [], []

    def on_main(e):
        main_added.append((e.value.name, turn_counter["n"]))
        e.value.events.visible.connect(lambda ev: shown.append(turn_counter["n"]))

    viewer.layers.events.inserted.connect(on_main)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel", asynchronous=True)
    ctl.flat_viewer.layers.events.inserted.connect(lambda e: flat_added.append(turn_counter["n"]))
    assert ctl.wait(120)
    # the marker: empty, shown, not selected, on turns after the flat view's layers
    assert [name for name, _ in main_added] == ["sheet pick"]
    marker = viewer.layers["sheet pick"]
    assert type(marker).__name__ == "Points" and len(marker.data) == 0 and marker.visible
    assert viewer.layers.selection.active is active
    assert main_added[0][1] > max(flat_added) and shown and shown[0] > main_added[0][1]
    # a click: the marks now, the slice on a later turn, once, on the sliders' steps
    main_added.clear()
    marked, moved, picks = [], [], []
    marker.events.data.connect(lambda e: marked.append(turn_counter["n"]))
    viewer.dims.events.point.connect(lambda e: moved.append(turn_counter["n"]))
    ctl.events.picked.connect(lambda e: picks.append(e.value))
    before = tuple(viewer.dims.point)
    ctl._pick_click(ctl.anchor + np.asarray(ctl.result.flat.focus_xy) + 0.5)
    assert marked and not moved and not picks and tuple(viewer.dims.point) == before
    assert len(ctl.layers["focus"].data) == 2  # the flat mark is drawn at once too
    qtbot.waitUntil(lambda: bool(picks), timeout=5000)
    world = picks[0]["world"]
    assert main_added == [] and viewer.layers["sheet pick"] is marker
    np.testing.assert_array_equal(marker.data, world[None])
    assert len(moved) == 1 and moved[0] > marked[0]  # napari re-sliced once, later
    step = np.array([r.step for r in viewer.dims.range])
    assert np.all(np.abs(np.asarray(viewer.dims.point) - world) <= step / 2 + 1e-9)
    assert _on_steps(viewer)


def test_a_pick_moves_the_slice_once_and_a_click_in_3d_is_one_turn(viewer, volume_layer):
    link = _surface(viewer, volume_layer)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")
    assert len(viewer.layers["sheet pick"].data) == 0  # a synchronous flatten makes it too
    moved = []
    viewer.dims.events.point.connect(lambda e: moved.append(tuple(e.value)))
    pos = ctl.anchor + np.asarray(ctl.result.flat.focus_xy)
    info = ctl.pick_flat(pos + 0.7)
    assert len(moved) == 1 and _on_steps(viewer)  # the sliders snapped nothing after
    np.testing.assert_array_equal(viewer.layers["sheet pick"].data[0], info["world"])
    viewer.dims.ndisplay = 3
    picks = []
    ctl.events.picked.connect(lambda e: picks.append(e.value))
    ctl._pick_click(pos - 0.7)
    assert len(picks) == 1  # at once: a second turn would draw the volume again
    np.testing.assert_array_equal(viewer.layers["sheet pick"].data[0], picks[0]["world"])


def test_a_view_closed_before_its_clicks_slice_move_moves_nothing(viewer, volume_layer, qtbot):
    link = _surface(viewer, volume_layer)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")
    before = tuple(viewer.dims.point)
    picks = []
    ctl.events.picked.connect(lambda e: picks.append(e.value))
    ctl._pick_click(ctl.anchor + np.asarray(ctl.result.flat.focus_xy) + 0.5)
    fa.close_flat_views(viewer)
    qtbot.wait(150)
    assert picks == [] and tuple(viewer.dims.point) == before
    assert "sheet pick" not in viewer.layers


def test_a_workers_exact_frame_lands_over_turns_and_equals_a_synchronous_render(
    viewer, volume_layer, qtbot, turn_counter
):
    link = _surface(viewer, volume_layer)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")
    seen = {}
    for kind in ("image", "overlays"):
        ctl.layers[kind].events.data.connect(
            lambda e, kind=kind: seen.setdefault(kind, turn_counter["n"])
        )
    ctl.request(False, phi=15.0)
    assert ctl.wait(60)
    assert seen["overlays"] > seen["image"]  # the marks on a later turn than the textures
    reference = ctl.view.render(spec=ctl.spec)  # the core, on this thread
    np.testing.assert_allclose(
        np.asarray(ctl.layers["image"].data), reference.image.data.astype(np.float32), rtol=1e-6
    )
    assert ctl.result.spec.phi == 15.0


def test_turning_the_display_updates_the_flat_dims_once(viewer, volume_layer):
    link = _surface(viewer, volume_layer)
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel")
    fv = ctl.flat_viewer
    ranges = []
    fv.dims.events.range.connect(lambda e: ranges.append(e.value))
    ctl.set_display(90)
    assert len(ranges) <= 1
    assert tuple(fv.dims.range) == tuple(fv.layers._ranges)  # as napari computes it
    m = np.asarray(ctl.layers["focus"].affine.affine_matrix)[-3:, -3:]
    np.testing.assert_allclose(m[:2, :2], [[0.0, -1.0], [1.0, 0.0]], atol=1e-12)
