"""The workspace: one panel for every Plugins-menu entry, fitting a 1600x1000 screen."""

import numpy as np
import pytest
from qtpy.QtWidgets import QApplication

from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin._qt.panel import ENTRIES, CurvedSectionsPanel
from napari_curved_sections.plugin.samples import wait_for_sample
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
    assert ctl is not None and ctl.wait(60)  # returns at once, renders in a worker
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
    assert panel.wait()  # docking's later steps: the forms, the curve lengths followed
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
    panel.flatten_widget.run.native.click()  # the Flatten button: returns at once
    assert "flattening" in bars[-1].desc and not bars[-1].closed
    (ctl,) = flat_views(sized)
    assert ctl.wait(60)  # rendered in a worker, its layers added over a few turns
    assert bars[-1].closed
    assert panel.activity.text().endswith("flat view ready (parallel)")
    # the Measure tab (made with the panel, before the view) follows the new view
    flat = ctl.result.flat
    lo, hi = flat.xy.min(axis=0), flat.xy.max(axis=0)
    a, b = lo + 0.4 * (hi - lo), lo + 0.6 * (hi - lo)
    ctl.layers["measure"].add_lines(np.array([a, b]))
    assert panel.measure_table.table.rowCount() == len(ctl.measurements) == 1
    assert ctl.measurements[0]["unit"] == "px"  # a unit symbol (the volume has none)


# ---- room at 1600x1000 with a flat view, a CPR and a cross-section (issue 22) -----------
@pytest.fixture
def phantom_room(sized, qtbot):
    """The small phantom with a flat view, a straightened CPR and a cross-section panel,
    all made from the panel as a person would."""
    import warnings

    from napari_curved_sections.plugin._qt.panel import panel_of

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        sized.open_sample(PLUGIN, "phantom_small")
        wait_for_sample(sized)  # the curves come one per event-loop turn
        ct, aorta = sized.layers["phantom CT"], sized.layers["aorta curve"]
        link = api.add_ruled_surface(sized, aorta, ct, width=40.0)
        _, panel = sized.window.add_plugin_dock_widget(PLUGIN, "Flatten surface")
        panel.surface.value = link.layer
        ctl = panel.flatten_widget.flatten()
        assert ctl is not None and ctl.wait(60)  # returns at once, renders in a worker
        _settle(qtbot, 100)
        _, panel = sized.window.add_plugin_dock_widget(PLUGIN, "Straightened CPR")
        _settle(qtbot, 100)
        assert panel.cpr["curve"].value is aorta  # the first (active) curve, the only CT
        assert panel.cpr["volume"].value is ct
        panel.cpr()
        _settle(qtbot, 100)
        sections = panel.sections
        assert sections["labels"].value is sized.layers["phantom labels"]
        assert sections["label"].value == 6  # by name: the aorta, for the "aorta curve"
        view = sections()  # the panel docks when its first section is ready
        assert view is not None and view.wait(120.0)
        _settle(qtbot, 300)
        sized.window._qt_window.resize(1600, 1000)  # a re-layout, as a user would do
        _settle(qtbot, 300)
    assert panel_of(sized) is panel
    yield panel, [str(w.message) for w in seen]
    from napari_curved_sections.plugin.state import state_of
    from napari_curved_sections.plugin.viewer_api_flat import close_flat_views

    for view in list(state_of(sized).sections):
        if not view.closed:
            view.close()
    close_flat_views(sized)


def _room_for_the_panel_the_canvas_and_the_tools(sized, phantom_room):
    from qtpy.QtWidgets import QToolButton

    from napari_curved_sections.plugin._qt.flat_toolbar import FlatToolbar
    from napari_curved_sections.plugin._qt.section_panel import ProfilePlot

    panel, seen = phantom_room
    win = sized.window._qt_window
    assert win.width() <= 1600 and win.height() <= 1000
    assert panel.height() >= 450, panel.height()
    canvas = sized.window._qt_viewer.canvas.native
    assert canvas.width() >= 1600 / 3, canvas.width()
    assert win.minimumSizeHint().height() <= 900, win.minimumSizeHint().height()
    bars = [b for b in win.findChildren(FlatToolbar) if b.isVisible()]
    assert len(bars) == 2  # the flat canvas's and the cross-section's
    for bar in bars:
        chevron = bar.findChild(QToolButton, "qt_toolbar_ext_button")
        assert chevron is None or not chevron.isVisible(), (bar.width(), bar.sizeHint())
        assert bar.width() >= bar.sizeHint().width()
    (plot,) = [p for p in win.findChildren(ProfilePlot) if p.isVisible()]  # the lumen plot
    assert plot.height() >= 150, plot.height()
    assert not [m for m in seen if "layout not applied" in m.lower()], seen


def _measure_table_shows_the_3d_value_first(sized, phantom_room):
    from napari_curved_sections.plugin._qt.measure_table import COLUMNS, SHOWN

    panel, _ = phantom_room
    table = panel.measure_table
    assert table.visible_columns() == list(SHOWN) == ["on_surface", "unit", "quantity"]
    (ctl,) = flat_views(sized)
    m = ctl.layers["measure"]
    img = ctl.result.image
    c = ctl.anchor + img.origin + 0.5 * np.asarray(img.shape) * img.pixel_size
    m.add_lines(np.array([c - [0, 10], c + [0, 10]]) - np.asarray(m.translate))
    panel.show_entry("Flat measurements")
    QApplication.processEvents()
    assert table.table.rowCount() >= 1
    header = table.table.horizontalHeader()
    for j, key in enumerate(COLUMNS):  # what is shown is on screen, not scrolled away
        if key in SHOWN:
            assert header.sectionViewportPosition(j) + header.sectionSize(j) <= (
                table.table.viewport().width() + 1
            )
    table.show_columns("flat", "perimeter")
    assert table.visible_columns() == ["on_surface", "unit", "quantity", "flat", "perimeter"]
    assert table.copy().splitlines()[0].split(",") == list(COLUMNS)  # copy: every column


def _every_control_of_the_panel_has_a_tooltip(sized, phantom_room):
    from qtpy.QtWidgets import (
        QAbstractButton,
        QAbstractSlider,
        QAbstractSpinBox,
        QComboBox,
        QLineEdit,
        QTabBar,
    )

    panel, _ = phantom_room
    panel.forms()  # every tab's forms (a tab's are made when it is first shown)
    kinds = (QAbstractButton, QAbstractSpinBox, QComboBox, QLineEdit, QAbstractSlider)
    controls = [w for w in panel.findChildren(kinds) if not isinstance(w.parent(), QTabBar)]
    controls = [w for w in controls if not _inner(w) and not _hidden(w, panel)]
    assert len(controls) >= 40

    def tip(w):  # Qt shows the nearest ancestor's tooltip for a child without one
        while w is not None and w is not panel:
            if w.toolTip():
                return w.toolTip()
            w = w.parentWidget()
        return ""

    missing = [_describe(w) for w in controls if not tip(w)]
    assert missing == []
    for tabs in (panel.tabs, panel.vessel_tabs):
        assert all(tabs.tabToolTip(i) for i in range(tabs.count()))


def _hidden(w, panel) -> bool:
    """Hidden on purpose (a result box replaced by a wrapping label), not just on another tab."""
    from qtpy.QtWidgets import QStackedWidget

    while w is not None and w is not panel:
        parent = w.parentWidget()
        if w.isHidden() and not isinstance(parent, QStackedWidget):
            return True
        w = parent
    return False


def _describe(w) -> str:
    p, names = w, []
    while p is not None:
        names.append(type(p).__name__ + (f"({p.objectName()})" if p.objectName() else ""))
        p = p.parentWidget()
    return " < ".join(names[:5])


def _inner(w) -> bool:
    """Qt's own sub-controls (a scroll area's bars, a spin box's line edit, a combo's view)."""
    from qtpy.QtWidgets import QAbstractScrollArea, QAbstractSpinBox, QComboBox

    p = w.parentWidget()
    while p is not None:
        if isinstance(p, (QAbstractSpinBox, QComboBox)):
            return True
        if isinstance(p, QAbstractScrollArea) and w in (
            p.horizontalScrollBar(),
            p.verticalScrollBar(),
        ):
            return True
        p = p.parentWidget()
    from qtpy.QtWidgets import QScrollBar

    return isinstance(w, QScrollBar)


def _each_vessel_tool_is_on_screen_without_scrolling(sized, phantom_room):
    from qtpy.QtWidgets import QScrollArea

    panel, _ = phantom_room
    for name in ("Straightened CPR", "Cross-sections", "Centerline from labels"):
        page = panel.show_entry(name)
        QApplication.processEvents()
        area = page.native.parentWidget()
        while area is not None and not isinstance(area, QScrollArea):
            area = area.parentWidget()
        assert area is not None
        assert not area.verticalScrollBar().isVisible(), name
        button = page._call_button.native
        assert button.isVisible() and button.visibleRegion().boundingRect().height() > 0
    # every tab title is on screen (no tab behind the tab bar's scroll arrows)
    for tabs in (panel.tabs, panel.vessel_tabs):
        bar = tabs.tabBar()
        assert bar.tabRect(tabs.count() - 1).right() <= tabs.width(), tabs.tabText(
            tabs.count() - 1
        )
    # the CPR's export folds out under its form
    from superqt import QCollapsible

    panel.show_entry("Straightened CPR")
    (fold,) = [
        c for c in panel.findChildren(QCollapsible) if c.isAncestorOf(panel.cpr_export.native)
    ]
    assert not fold.isExpanded()
    fold.expand(animate=False)
    QApplication.processEvents()
    assert panel.cpr_export._call_button.native.isVisible()
    fold.collapse(animate=False)
    # structures by name, from the labels layer's features
    box = panel.sections.structure_box
    names = [box.itemText(i) for i in range(box.count())]
    assert "aorta (6)" in names and box.currentText() == "aorta (6)"
    box.setCurrentIndex(box.findData(10))
    assert panel.sections["label"].value == 10  # heart


def _a_plain_points_layer_takes_the_scene_unit(sized, phantom_room):
    points = sized.add_points()  # napari's default unit: pixel
    assert all(str(u) == "millimeter" for u in points.units)
    # what napari's canvas checks before printing "Inconsistent units across layers"
    assert sized.layers.extent.units is not None
    image = sized.add_image(np.zeros((4, 4, 4)), units="um")  # a unit of its own is kept
    assert all(str(u) == "micrometer" for u in image.units)


def test_the_workspace_of_a_phantom_session(sized, phantom_room):
    """A session made from the panel as a person would (a flat view, a straightened CPR,
    cross-sections), then each check of its workspace in turn, the layout first (later
    checks open tabs and add layers). Making the session is most of the time, so it is
    made once."""
    _room_for_the_panel_the_canvas_and_the_tools(sized, phantom_room)
    _every_control_of_the_panel_has_a_tooltip(sized, phantom_room)
    _each_vessel_tool_is_on_screen_without_scrolling(sized, phantom_room)
    _measure_table_shows_the_3d_value_first(sized, phantom_room)
    _a_plain_points_layer_takes_the_scene_unit(sized, phantom_room)


def test_the_flat_view_path_calls_nothing_deprecated(sized, volume_layer, curve_points):
    """No DeprecationWarning attributed to our code (napari 0.9 moved text_overlay)."""
    import warnings

    curve = api.add_marker_curve(sized, curve_points, name="c")
    link = api.add_ruled_surface(sized, curve, volume_layer, width=10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        warnings.filterwarnings(
            "error", category=DeprecationWarning, module="napari_curved_sections"
        )
        warnings.filterwarnings(
            "error", category=PendingDeprecationWarning, module="napari_curved_sections"
        )
        from napari_curved_sections.plugin.viewer_api_flat import flatten_surface

        ctl = flatten_surface(sized, link.layer, method="ruled")
        QApplication.processEvents()
        ctl.fit()
    from napari_curved_sections.plugin._util import text_overlay

    overlay = text_overlay(ctl.flat_viewer)
    assert overlay.visible and overlay.text.startswith(f"{link.layer.name}: ↓ ")


def test_notifications_lead_with_a_line_a_toast_shows_whole(notifications):
    from napari_curved_sections.plugin.feedback import HEADLINE, headline, notify

    short = "chest wall: built"
    assert headline(short) == short
    long = "chest_wall: 3 patch(es); auto-orientation reversed coons_2 curve and coons_4 curve"
    first, *rest = headline(long).split("\n")
    assert len(first) <= HEADLINE and first == "chest_wall: 3 patch(es)"
    assert rest == ["auto-orientation reversed coons_2 curve and coons_4 curve"]
    coons = headline("chest wall (Coons): 3 patch(es); no curve reversed")
    assert coons == "chest wall (Coons): 3 patch(es)\nno curve reversed"
    notify("error", ValueError("width=0 is not positive; pass a width > 0 in mm " + "x" * 80))
    assert notifications["error"][-1].split("\n")[0] == "width=0 is not positive"


def test_docking_makes_the_entrys_tab_only_the_others_when_shown(viewer, qtbot):
    """Issue 23: the panel's forms are made per tab, when the tab is first shown (or a
    page is asked for), so docking costs one tab's forms."""
    from napari_curved_sections.plugin._qt.panel import PAGES, TABS

    _, panel = viewer.window.add_plugin_dock_widget(PLUGIN, "Ruled surface")
    surfaces = {a for a, _ in PAGES["Surfaces"]}
    assert panel.built_forms() == []  # docking returns first: the forms come on later turns
    assert panel.wait()
    assert {n for n in panel.FORMS if panel.built(n) is not None} == surfaces
    assert panel["width"].value > 0  # the entry's page
    panel.tabs.setCurrentIndex(TABS.index("Flatten"))  # a click on the tab
    assert panel.wait()
    assert panel.built("flatten_widget") is not None
    assert panel.flatten_widget.native.isVisible()
    assert panel.built("cpr") is None and panel.built("marker") is None
    assert panel.sections["curve"] is not None  # asked for: made on demand, no tab switch
    assert panel.tabs.tabText(panel.tabs.currentIndex()) == "Flatten"
    forms = panel.forms()  # every form, in tab order
    assert all(f is getattr(panel, n) for f, n in zip(forms, panel.FORMS, strict=True))
    assert all(panel.built(n) is not None for n in panel.FORMS)


def test_a_page_asked_for_right_after_docking_is_made_at_once(viewer):
    _, panel = viewer.window.add_plugin_dock_widget(PLUGIN, "Ruled surface")
    assert panel["width"].value > 0  # a script's next line: the form, made on demand
    assert panel.built("ruled") is not None and panel.built("coons") is None
    assert panel.wait()
    assert panel.built("coons") is not None


def test_docking_runs_its_steps_one_per_event_loop_turn(viewer, qtbot, monkeypatch, turn_counter):
    """Issue 23: docking returns before any form or layer is made. The entry's form, the
    curve manager's crossings layer (added hidden, then shown) and the tab's other forms
    follow, each on an event-loop turn of its own (the turn counter ticks between any two),
    and the panel ends tabbed with napari's layer controls on the left."""
    from qtpy.QtCore import Qt

    from napari_curved_sections.plugin._qt import panel as panel_module
    from napari_curved_sections.plugin._qt.docks import dock_of
    from napari_curved_sections.plugin._qt.panel import PAGES
    from napari_curved_sections.plugin.curves import CROSSINGS_LAYER_NAME
    from napari_curved_sections.plugin.state import state_of
    from napari_curved_sections.sample_data._contrib import small_phantom

    for data, kwargs, kind in small_phantom():  # the sample's curves, no curve manager yet
        viewer._add_layer_from_data(data, kwargs, kind)
    assert state_of(viewer).curves is None
    ticks = turn_counter
    seen = []  # (what, tick)
    real = panel_module._maker
    monkeypatch.setattr(
        panel_module, "_maker", lambda name: seen.append((name, ticks["n"])) or real(name)
    )

    def inserted(event):
        seen.append(("inserted " + event.value.name, ticks["n"]))
        event.value.events.visible.connect(
            lambda e: seen.append((f"visible={e.source.visible}", ticks["n"]))
        )

    viewer.layers.events.inserted.connect(inserted)
    _, panel = viewer.window.add_plugin_dock_widget(PLUGIN, "Ruled surface")
    assert seen == [] and state_of(viewer).curves is None
    assert panel.wait()
    names = [what for what, _ in seen]
    made = [a for a, _ in PAGES["Surfaces"] if a not in ("ruled",)]
    assert names == ["ruled", f"inserted {CROSSINGS_LAYER_NAME}", "visible=True", *made]
    turns = [tick for _, tick in seen]
    assert turns == sorted(turns) and len(set(turns)) == len(turns), seen
    crossings = viewer.layers[CROSSINGS_LAYER_NAME]
    assert crossings.visible and state_of(viewer).curves.crossings is crossings
    win = viewer.window._qt_window
    pdock = dock_of(panel)
    assert win.dockWidgetArea(pdock) == Qt.DockWidgetArea.LeftDockWidgetArea
    assert viewer.window._qt_viewer.dockLayerControls in win.tabifiedDockWidgets(pdock)


def test_a_manager_made_without_crossings_adds_them_when_asked(viewer, volume_layer):
    """``crossings=False`` (the panel's first curve turn) leaves the slice-crossings layer
    to a later call, which adds it with the crossings of the current slice: a straight
    curve through the slice crosses it at its middle."""
    from _plugin_refs import SLICE_Z

    from napari_curved_sections.plugin.curves import CROSSINGS_LAYER_NAME
    from napari_curved_sections.sample_data._contrib import curve_layer_data

    viewer.dims.set_point(0, SLICE_Z)
    ends = np.array([[SLICE_Z - 6, 10, 10], [SLICE_Z + 6, 12, 30]], dtype=float)
    data, kwargs, kind = curve_layer_data({"tilted": ends})[1]  # its Points layer
    kwargs.pop("units")
    viewer._add_layer_from_data(data, kwargs, kind)
    mgr = api.curve_manager(viewer, crossings=False)
    assert [ly.name for ly in mgr.curve_layers()] == ["tilted curve"]
    assert mgr.crossings is None and CROSSINGS_LAYER_NAME not in viewer.layers
    mgr.add_crossings(visible=False)
    crossings = viewer.layers[CROSSINGS_LAYER_NAME]
    assert not crossings.visible
    np.testing.assert_allclose(crossings.data, [[SLICE_Z, 11, 20]])
    crossings.visible = True
    assert api.curve_manager(viewer).crossings is crossings  # added once
    viewer.dims.set_point(0, SLICE_Z + 3)  # a quarter of the way up
    np.testing.assert_allclose(crossings.data, [[SLICE_Z + 3, 11.5, 25]])


def test_a_plain_call_adds_the_crossings_a_staged_manager_left_out(viewer, volume_layer):
    from napari_curved_sections.plugin.curves import CROSSINGS_LAYER_NAME
    from napari_curved_sections.sample_data._contrib import curve_layer_data

    data, kwargs, kind = curve_layer_data({"c": np.array([[1.0, 2, 3], [9, 8, 7]])})[1]
    kwargs.pop("units")
    viewer._add_layer_from_data(data, kwargs, kind)
    api.curve_manager(viewer, crossings=False)
    assert CROSSINGS_LAYER_NAME not in viewer.layers
    mgr = api.curve_manager(viewer)  # any other caller: the manager is whole again
    assert mgr.crossings is viewer.layers[CROSSINGS_LAYER_NAME] and mgr.crossings.visible
