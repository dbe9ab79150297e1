"""Clicks that pick (flat views, the CPR, the 3D surface): a press and release in place
picks at the press position; a drag (pan, turn) or a layer in a drawing mode does not.
The handlers are driven as napari drives a drag callback: next() on press, each move and
the release."""

from types import SimpleNamespace

import numpy as np
import pytest

from napari_curved_sections.plugin.cpr_link import CPRLinking
from napari_curved_sections.plugin.flat.picking import Picking


def _drive(handler, viewer, moves):
    """Press at (1, 2), ``moves`` mouse moves, release elsewhere."""
    event = SimpleNamespace(type="mouse_press", position=(1.0, 2.0), view_direction=(0, 0, 1))
    gen = handler(viewer, event)
    try:
        next(gen)
        for _ in range(moves):
            event.type, event.position = "mouse_move", (5.0, 6.0)
            next(gen)
        event.type = "mouse_release"
        next(gen)
    except StopIteration:
        return
    pytest.fail("the handler kept waiting after the release")


class _Flat(Picking):
    """A flat view reduced to what a click reads: its result; picks are recorded."""

    def __init__(self, result, seen):
        self.result, self._pick_click = result, seen.append


class _CPR(CPRLinking):
    """A CPR reduced to what a click reads: its layer's visibility."""

    def __init__(self, visible, seen):
        self.layer, self._pick_click = SimpleNamespace(visible=visible), seen.append


def _viewer(mode=None, ndisplay=2):
    active = None if mode is None else SimpleNamespace(mode=mode)
    return SimpleNamespace(
        layers=SimpleNamespace(selection=SimpleNamespace(active=active)),
        dims=SimpleNamespace(ndisplay=ndisplay),
    )


@pytest.mark.parametrize(
    ("mode", "moves", "picked"),
    [(None, 0, True), ("pan_zoom", 0, True), (None, 3, False), ("add_line", 0, False)],
)
def test_flat_and_cpr_clicks_pick_only_in_place_and_in_pan_zoom(mode, moves, picked):
    seen = []
    result = SimpleNamespace(image=object())
    _drive(_Flat(result, seen)._on_flat_click, _viewer(mode), moves)
    _drive(_CPR(True, seen)._on_flat_click, _viewer(mode), moves)
    assert len(seen) == (2 if picked else 0)
    for pos in seen:
        np.testing.assert_array_equal(pos, [1.0, 2.0])  # the press position


def test_flat_click_without_a_result_and_hidden_cpr_pick_nothing():
    seen = []
    _drive(_Flat(None, seen)._on_flat_click, _viewer(), 0)
    _drive(_CPR(False, seen)._on_flat_click, _viewer(), 0)
    assert seen == []


@pytest.mark.parametrize(("moves", "picked"), [(0, True), (2, False)])
def test_3d_click_casts_the_press_ray_only_in_place(moves, picked):
    seen = []
    layer = object()
    main = SimpleNamespace(surface_layer=layer, pick_ray=lambda p, d: seen.append((p, d)))
    viewer = _viewer(ndisplay=3)
    viewer.layers = [layer]
    _drive(Picking._on_main_click.__get__(main), viewer, moves)
    assert len(seen) == (1 if picked else 0)
    if picked:
        np.testing.assert_array_equal(seen[0][0], [1.0, 2.0])
        assert seen[0][1] == (0, 0, 1)
