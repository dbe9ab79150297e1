"""The workspace: one panel for every Plugins-menu entry, fitting a 1600x1000 screen."""

import numpy as np
import pytest
from qtpy.QtWidgets import QApplication

from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin.panel import ENTRIES, CurvedSectionsPanel
from napari_curved_sections.plugin.viewer_api_flat import flat_views

PLUGIN = "napari-curved-sections"


def _settle(qtbot, ms=50):
    qtbot.wait(ms)
    QApplication.processEvents()


@pytest.fixture
def sized(viewer):
    viewer.window.resize(1600, 1000)
    return viewer


def _sheet(viewer):
    """Three alike curves of one sheet added out of order, and a far distractor."""
    y = np.linspace(0.0, 40.0, 5)
    rows = {k: np.column_stack([np.full(5, 8.0 + 6 * k), 5 + y, 10 + 0.3 * y]) for k in range(3)}
    c1 = api.add_marker_curve(viewer, rows[1], name="mid")
    c0 = api.add_marker_curve(viewer, rows[0][::-1], name="low")
    c2 = api.add_marker_curve(viewer, rows[2], name="high")
    far = api.add_marker_curve(viewer, [[2, 0, 0], [2, 0, 3]], name="tiny")
    return c0, c1, c2, far


def test_every_entry_opens_the_one_panel(sized, volume_layer, qtbot):
    panels = []
    for name in ENTRIES:
        _, widget = sized.window.add_plugin_dock_widget(PLUGIN, name)
        _settle(qtbot)
        assert isinstance(widget, CurvedSectionsPanel)
        assert widget.current is widget.page(name)
        panels.append(widget)
    assert all(p is panels[0] for p in panels)
    docks = [d for d in sized.window._wrapped_dock_widgets.values() if d.widget() is panels[0]]
    assert len(docks) == 1


def test_window_fits_the_screen_with_a_flat_view(sized, volume_layer, curve_points, qtbot):
    curve = api.add_marker_curve(sized, curve_points, name="c")
    link = api.add_ruled_surface(sized, curve, volume_layer, width=10.0)
    for name in ENTRIES:
        sized.window.add_plugin_dock_widget(PLUGIN, name)
        _settle(qtbot)
    _, panel = sized.window.add_plugin_dock_widget(PLUGIN, "Flatten surface")
    panel.surface.value = link.layer
    ctl = panel.flatten_widget.flatten()
    assert ctl is not None
    _settle(qtbot, 200)
    win = sized.window._qt_window
    assert win.width() <= 1600 and win.height() <= 1000, (win.width(), win.height())
    canvas = sized.window._qt_viewer.canvas.native
    assert canvas.width() >= 1600 / 3, canvas.width()
    flat = ctl.flat_viewer  # the flat canvas sits beside the main canvas, not under it
    from napari_curved_sections.plugin.viewer_api_flat import flat_canvas

    fc = flat_canvas(sized)
    main_pos = canvas.mapTo(win, canvas.rect().topLeft())
    flat_pos = fc.mapTo(win, fc.rect().topLeft())
    assert flat_pos.x() >= main_pos.x() + canvas.width() - 5
    assert flat is fc.flat_viewer


def test_defaults_follow_the_data(sized, volume_layer, qtbot):
    c0, c1, c2, _ = _sheet(sized)
    _, panel = sized.window.add_plugin_dock_widget(PLUGIN, "Coons surface")
    _settle(qtbot)
    assert panel.ruled.volume.value is volume_layer
    assert panel.coons.volume.value is volume_layer
    assert list(panel.coons.curves.value) in ([c0, c1, c2], [c2, c1, c0])
    sized.layers.selection.active = c2
    assert panel.ruled.curve.value is c2
    # the user's own list is kept when curves change
    panel.coons.curves.value = [c2, c0]
    api.add_marker_curve(sized, [[30, 1, 1], [30, 9, 9]], name="later")
    _settle(qtbot)
    assert list(panel.coons.curves.value) == [c2, c0]
    # a straight 5-point curve: length sqrt(40² + 12²) = 41.76, unitless volume: px
    assert f"mid: {np.hypot(40, 12):.1f} px" in panel.lengths.text()
    c1.data = np.asarray(c1.data)[:2]  # an edit: the status bar gives the new length
    assert sized.status.startswith(f"curve mid: {np.hypot(10, 3):.1f} px")


def test_every_input_has_a_tooltip_with_units(sized, volume_layer, qtbot):
    volume_layer.units = ("um", "um", "um")
    _, panel = sized.window.add_plugin_dock_widget(PLUGIN, "Ruled surface")
    _settle(qtbot)
    from magicgui.widgets.bases import ButtonWidget, ValueWidget

    inputs = []
    for page in (panel.marker, panel.from_path, panel.ruled, panel.coons, panel.flatten_widget):
        for w in page:
            if not isinstance(w, (ValueWidget, ButtonWidget)) or w.name == "viewer":
                continue  # the viewer argument is hidden
            if w is getattr(page, "_result_widget", None):
                continue  # hidden: a wrapping label shows the result
            if type(w).__name__ != "Label":  # outputs
                inputs.append(w)
    assert len(inputs) >= 28
    missing = [f"{w.name}" for w in inputs if not w.tooltip]
    assert missing == []
    assert "µm" in panel.ruled["width"].tooltip
    assert "µm" in panel.flatten_widget.pixel_size.tooltip
    assert "µm" in panel.flatten_widget.thickness.tooltip


def test_build_and_flatten_show_progress_and_say_what_runs(
    sized, volume_layer, curve_points, qtbot, monkeypatch
):
    import napari.utils

    bars = []

    class Recording(napari.utils.progress):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            bars.append(self)
            self.closed = False

        def close(self):
            self.closed = True
            super().close()

    monkeypatch.setattr(napari.utils, "progress", Recording)
    curve = api.add_marker_curve(sized, curve_points, name="c")
    _, panel = sized.window.add_plugin_dock_widget(PLUGIN, "Ruled surface")
    _settle(qtbot)
    panel.ruled["curve"].value = curve
    panel.ruled["width"].value = 8.0
    panel.ruled()
    assert bars and "ruled surface" in bars[0].desc
    (link,) = api.links(sized)
    qtbot.waitUntil(lambda: bars[0].closed, timeout=20000)
    assert panel.activity.text() == f"{link.layer.name}: built"
    panel.flatten_widget.surface.value = link.layer
    panel.flatten_widget.run.native.click()  # the Flatten button
    assert "flattening" in bars[-1].desc and bars[-1].closed
    assert panel.activity.text().endswith("flat view ready (parallel)")
    # the Measure tab (made with the panel, before the view) follows the new view
    (ctl,) = flat_views(sized)
    flat = ctl.result.flat
    lo, hi = flat.xy.min(axis=0), flat.xy.max(axis=0)
    a, b = lo + 0.4 * (hi - lo), lo + 0.6 * (hi - lo)
    ctl.layers["measure"].add_lines(np.array([a, b]))
    assert panel.measure_table.table.rowCount() == len(ctl.measurements) == 1
    assert ctl.measurements[0]["unit"] == "px"  # a unit symbol (the volume has none)
