"""Fixtures of the plugin tests: a shown viewer (Xvfb) and a small synthetic volume."""

import numpy as np
import pytest
from _plugin_refs import SCALE, SLICE_Z, TRANSLATE, make_volume


@pytest.fixture
def viewer(make_napari_viewer):
    return make_napari_viewer(show=True)


@pytest.fixture
def volume_layer(viewer):
    return viewer.add_image(
        make_volume(), scale=SCALE, translate=TRANSLATE, name="vol", colormap="magma"
    )


@pytest.fixture
def curve_points():
    """A planar curve in the axial slice z = SLICE_Z (world)."""
    return np.array(
        [[SLICE_Z, 5.0, 6.0], [SLICE_Z, 20.0, 25.0], [SLICE_Z, 28.0, 45.0]], dtype=float
    )


@pytest.fixture
def notifications(monkeypatch):
    """Capture show_error / show_warning / show_info calls: ``{"error": [...], ...}``."""
    import napari.utils.notifications as nt

    seen = {"error": [], "warning": [], "info": []}
    for kind in seen:
        monkeypatch.setattr(nt, f"show_{kind}", lambda msg, _k=kind: seen[_k].append(str(msg)))
    return seen


@pytest.fixture(autouse=True, scope="session")
def _no_background_warmup():
    """The tests compile kernels in-process, as before: a background warm-up process would
    only make the first jobs wait for it (tests/plugin/test_first_use.py tests it)."""
    from napari_curved_sections.plugin import first_use

    first_use._state["disabled"] = True
    yield


@pytest.fixture
def turn_counter(qtbot):
    from qtpy.QtCore import QTimer

    """A counter a 0 ms repeating timer increments: one step per event-loop turn."""
    box = {"n": 0}
    timer = QTimer()
    timer.timeout.connect(lambda: box.__setitem__("n", box["n"] + 1))
    timer.start(0)
    yield box
    timer.stop()
