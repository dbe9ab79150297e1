"""Opening a sample (issue 23): the warm-up starts when the plugin first meets a viewer,
the sample's volume comes at once and its other layers one per event-loop turn, and on an
empty cache the curves wait for napari's Shapes kernels instead of compiling them on the
UI thread."""

import importlib.resources

import numpy as np
import pytest

from napari_curved_sections import _warmup
from napari_curved_sections.plugin import first_use
from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin.metadata import role_of
from napari_curved_sections.plugin.samples import sample_pending, wait_for_sample
from napari_curved_sections.plugin.warmup import NAPARI_SHAPES
from napari_curved_sections.sample_data._contrib import small_phantom

PLUGIN = "napari-curved-sections"
ANATOMICAL = str(importlib.resources.files("nibabel") / "tests" / "data" / "anatomical.nii")


@pytest.fixture
def fake_warmup(monkeypatch):
    """The warm-up as a recorder: no process, no compiling; ``cold`` says whether the
    napari-shapes stage is missing."""
    rec = {"starts": [], "cold": False, "requests": []}
    monkeypatch.setattr(first_use, "_state", {})
    monkeypatch.setattr(first_use, "_show_progress", lambda: None)
    monkeypatch.setattr(_warmup, "start", lambda keys=(): rec["starts"].append(list(keys)))
    monkeypatch.setattr(_warmup, "running", lambda: True)
    monkeypatch.setattr(
        _warmup,
        "missing",
        lambda stages: [s for s in stages if rec["cold"] and s == NAPARI_SHAPES],
    )

    def need(stages):
        rec["requests"].append(list(stages))
        return not _warmup.missing(stages)

    monkeypatch.setattr(_warmup, "need", need)
    return rec


def test_opening_the_sample_starts_the_warmup_with_its_volume_kind(viewer, fake_warmup, qtbot):
    viewer.open_sample(PLUGIN, "phantom_small")
    qtbot.waitUntil(lambda: bool(fake_warmup["starts"]), timeout=5000)
    wait_for_sample(viewer)
    assert fake_warmup["starts"] == [["int16"]]  # once, the CT's int16 kernels first


def test_opening_a_scan_starts_the_warmup(viewer, fake_warmup, qtbot):
    layers = viewer.open(ANATOMICAL, plugin=PLUGIN)
    qtbot.waitUntil(lambda: bool(fake_warmup["starts"]), timeout=5000)
    key = first_use.layer_key(layers[0])
    assert fake_warmup["starts"] == [[key]]


def _names():
    return [kw["name"] for _, kw, _ in small_phantom()]


def test_the_volume_comes_at_once_the_rest_one_per_turn(viewer, fake_warmup, qtbot):
    added = viewer.open_sample(PLUGIN, "phantom_small")
    assert [ly.name for ly in added] == ["phantom CT"]
    assert [ly.name for ly in viewer.layers] == ["phantom CT"]
    assert sample_pending(viewer)
    seen = []
    viewer.layers.events.inserted.connect(lambda e: seen.append(e.value.name))
    qtbot.waitUntil(lambda: not sample_pending(viewer), timeout=120000)
    assert [ly.name for ly in viewer.layers] == _names()  # nothing lost, same order
    assert seen == _names()[1:]
    for ly in viewer.layers:
        assert ly.source.sample == (PLUGIN, "phantom_small")


def test_wait_for_sample_adds_the_rest_now(viewer, fake_warmup):
    viewer.open_sample(PLUGIN, "phantom_small")
    rest = wait_for_sample(viewer)
    assert [ly.name for ly in rest] == _names()[1:]
    assert [ly.name for ly in viewer.layers] == _names()
    assert not sample_pending(viewer)
    assert wait_for_sample(viewer) == []


def test_a_console_call_naming_a_layer_still_to_come_waits_for_it(viewer, fake_warmup):
    viewer.open_sample(PLUGIN, "phantom_small")
    link = api.add_ruled_surface(viewer, "aorta curve", "phantom CT", width=20.0)
    assert link.layer in viewer.layers
    assert not sample_pending(viewer)


def test_cold_cache_the_curves_wait_for_naparis_shapes_kernels(viewer, fake_warmup, qtbot):
    fake_warmup["cold"] = True
    viewer.open_sample(PLUGIN, "phantom_small")
    qtbot.waitUntil(lambda: bool(fake_warmup["starts"]), timeout=10000)
    assert fake_warmup["starts"] == [["int16"]]  # started with the sample, its kind first
    assert [NAPARI_SHAPES] in fake_warmup["requests"]  # the Shapes stage jumps the queue
    qtbot.waitUntil(lambda: "phantom labels" in viewer.layers, timeout=10000)
    qtbot.wait(600)  # a few polls of the warm-up
    assert [ly.name for ly in viewer.layers] == ["phantom CT", "phantom labels"]
    assert not any(type(ly).__name__ == "Shapes" for ly in viewer.layers)
    assert sample_pending(viewer)
    mgr = api.curve_manager(viewer)  # the panel makes one: it draws no display of its own
    fake_warmup["cold"] = False  # the warm-up process cached the stage
    qtbot.waitUntil(lambda: not sample_pending(viewer), timeout=120000)
    crossings = [ly.name for ly in viewer.layers if ly.name not in _names()]
    assert [ly.name for ly in viewer.layers if ly.name in _names()] == _names()
    assert len(crossings) == 1  # the manager's slice crossings only: no second display
    tuples = {kw["name"]: data for data, kw, _ in small_phantom()}
    for layer in mgr.curve_layers():
        np.testing.assert_allclose(layer.data, tuples[layer.name])
        display = mgr.display_layer(layer)
        assert display.name == f"{layer.name} · spline" and role_of(display) == "curve_display"


def test_cold_cache_wait_for_sample_waits_for_the_stage(viewer, fake_warmup, monkeypatch):
    fake_warmup["cold"] = True
    waited = []

    def wait(stages=None, timeout=None):
        waited.append(stages)
        fake_warmup["cold"] = False
        return True

    monkeypatch.setattr(_warmup, "wait", wait)
    viewer.open_sample(PLUGIN, "phantom_small")
    wait_for_sample(viewer)
    assert waited == [[NAPARI_SHAPES]]
    assert [ly.name for ly in viewer.layers] == _names()
