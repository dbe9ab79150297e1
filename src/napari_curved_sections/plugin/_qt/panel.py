"""The one dock of the plugin, "Curved Sections": its widgets as tabs in workflow order.

Tabs: **Curves** (new marker curve, curve from a path, the curve lengths), **Surfaces**
(ruled, Coons), **Flatten**, **Measure**, **Vessels** (straightened CPR, cross-sections,
centerline from labels). Every Plugins-menu entry of the manifest opens
this one panel at its own tab (:func:`open_panel`): the panel moves into the dock napari
makes for the entry and the previous dock is removed, so there is always one. That dock
goes to the left, tabbed with napari's layer controls; the flat canvas docks on the right,
beside the main canvas (:func:`arrange`).

A tab's forms are made the first time the tab is shown, so docking the panel costs the
forms of one tab (issue 23); asking for a page (``panel.ruled``, ``panel.forms()``) makes
it on demand. What docking does after the entry's form (the window's layout, the tab's
other forms, the curve manager and its crossings layer) runs one step per event-loop
turn, in one queue (:attr:`CurvedSectionsPanel.turns`; ``panel.wait()`` for scripts).
Each page scrolls, so the dock asks for little height and the window keeps the screen's
size; :func:`arrange` gives it most of the left column's height. The Vessels tab holds
one sub-tab per tool. The panel forwards item access, calls and unknown attributes to
the page of the entry last opened
(``add_plugin_dock_widget(..., "Ruled surface")[1]["theta"]``).
"""

from __future__ import annotations

from qtpy.QtCore import Qt
from qtpy.QtWidgets import QLabel, QScrollArea, QTabWidget, QVBoxLayout, QWidget

from .._util import unwrap as _unwrap
from .._util import window_open as _window_open
from ..first_use import start_warmup
from ..state import state_of
from .docks import arrange, arrange_soon
from .events import process_events, wait_until
from .turns import Turns

__all__ = ["ENTRIES", "CurvedSectionsPanel", "arrange", "open_panel"]

#: manifest widget display name -> (tab, page attribute)
ENTRIES = {
    "New marker curve": ("Curves", "marker"),
    "Curve from path": ("Curves", "from_path"),
    "Ruled surface": ("Surfaces", "ruled"),
    "Coons surface": ("Surfaces", "coons"),
    "Flatten surface": ("Flatten", "flatten_widget"),
    "Flat measurements": ("Measure", "measure_table"),
    "Straightened CPR": ("Vessels", "cpr"),
    "Cross-sections": ("Vessels", "sections"),
    "Centerline from labels": ("Vessels", "centerline"),
}
TABS = ("Curves", "Surfaces", "Flatten", "Measure", "Vessels")
TAB_TIPS = (
    "Place marker curves on slices, or make one from a drawn path",
    "Build a ruled surface along a curve or a Coons surface through several",
    "Flatten a surface into the flat canvas (parallel, radial, ruled, Bennis)",
    "Lengths and areas drawn on the flat views, measured in 3D",
    "Straightened CPR, cross-sections with the lumen, centerlines, lumen and stenosis",
)
#: the Vessels tab's sub-tabs: (title, tooltip, page attributes with their headings; a
#: heading starting with "+" is a collapsed section)
VESSEL_TABS = (
    (
        "CPR",
        "A straightened curved planar reformation along a curve; the straightened volume "
        "exported to OME-Zarr",
        # the export folds away: the CPR form stays on screen without scrolling
        (("cpr", None), ("cpr_export", "+Export the straightened volume (OME-Zarr)")),
    ),
    (
        "Cross-sections",
        "Sections perpendicular to a curve, with the lumen",
        (("sections", None),),
    ),
    (
        "Centerline",
        "A new marker curve along a vessel: between two clicks on the image, or along the "
        "skeleton of a label",
        (("between", "Between two points (no segmentation)"), ("centerline", "From labels")),
    ),
    (
        "Lumen",
        "The lumen segmented from the image around a curve, and the narrowest section",
        (("segment", "Segment lumen"), ("stenosis", "Stenosis")),
    ),
)


def _scrolled(*widgets) -> QScrollArea:
    inner = QWidget()
    layout = QVBoxLayout(inner)
    layout.setContentsMargins(2, 2, 2, 2)
    for w in widgets:
        layout.addWidget(w)
    layout.addStretch(1)
    area = QScrollArea()
    area.setWidgetResizable(True)
    area.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAsNeeded)
    area.setWidget(inner)
    return area


def _titled(title: str, widget) -> QWidget:
    box = QWidget()
    layout = QVBoxLayout(box)
    layout.setContentsMargins(0, 4, 0, 4)
    head = QLabel(f"<b>{title}</b>")
    layout.addWidget(head)
    layout.addWidget(getattr(widget, "native", widget))
    return box


def _collapsed(title: str, widget) -> QWidget:
    """``widget`` under a heading that unfolds it (folded at first)."""
    from superqt import QCollapsible

    box = QCollapsible(title)
    box.setToolTip(f"Click to show or hide: {title}")
    box.addWidget(getattr(widget, "native", widget))
    box.collapse(animate=False)
    return box


#: tab -> its sections (page attribute, heading: None bare, "+..." folded), in order
PAGES = {
    "Curves": (
        ("marker", "New marker curve"),
        ("from_path", "Curve from a drawn path"),
        ("lengths", "Curve lengths"),
    ),
    "Surfaces": (
        ("ruled", "Ruled surface"),
        ("coons", "Coons surface"),
        ("from_labels", "Surface from labels"),
        ("from_image", "Surface from image"),
        ("from_mesh", "Surface from mesh layer"),
    ),
    "Flatten": (("flatten_widget", None),),
    "Measure": (("measure_table", None),),
}
#: page attribute -> (module, function or class) that makes it: imported when its tab is
#: first made (so docking the panel imports the modules of one tab only)
MAKERS = {
    "marker": ("widgets", "make_marker_curve_widget"),
    "from_path": ("widgets", "make_curve_from_shape_widget"),
    "ruled": ("widgets", "make_ruled_widget"),
    "coons": ("widgets", "make_coons_widget"),
    "from_labels": ("sheet_widgets", "make_labels_surface_widget"),
    "from_image": ("sheet_widgets", "make_image_surface_widget"),
    "from_mesh": ("sheet_widgets", "make_mesh_surface_widget"),
    "flatten_widget": ("flatten_widget", "FlattenWidget"),
    "measure_table": ("measure_table", "MeasureTable"),
    "cpr": ("vessel_widgets", "make_cpr_widget"),
    "cpr_export": ("vessel_widgets", "make_straightened_volume_widget"),
    "sections": ("vessel_widgets", "make_cross_sections_widget"),
    "centerline": ("vessel_widgets", "make_centerline_widget"),
    "between": ("vessel_image_widgets", "make_centerline_between_widget"),
    "segment": ("vessel_image_widgets", "make_segment_lumen_widget"),
    "stenosis": ("vessel_image_widgets", "make_stenosis_widget"),
}
#: labels made with a form: label -> the form
_OWNERS = {"coons_report": "coons", "stenosis_report": "stenosis"}
#: the makers that take the viewer
_TAKE_VIEWER = ("flatten_widget", "measure_table")


def _maker(name: str):
    import importlib

    module, attr = MAKERS[name]
    return getattr(importlib.import_module(f"{__package__}.{module}"), attr)


class _Slot(QWidget):
    """One section of a tab (a form under its heading): made when asked for, when its
    tab is shown (the section wanted first), or on a later event-loop turn (the others)."""

    def __init__(self, make):
        super().__init__()
        self._make = make
        self.queued = False  # queued at the head of its page's queue
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)

    @property
    def made(self) -> bool:
        return self._make is None

    def ensure(self) -> None:
        """Make the section now (once)."""
        make, self._make = self._make, None
        if make is not None:
            self.layout().addWidget(make())


class _LazyPage(QWidget):
    """A tab's page: its sections are laid out the first time it is shown (or asked for),
    then made one per event-loop turn, the one wanted first at the head of the queue (or
    at once, when asked for)."""

    def __init__(self, slots, *, scrolled=True, first=None, turns=None, alive=None):
        super().__init__()
        self._alive = alive  # () -> False once the viewer's window is closed
        self.slots = slots  # name -> _Slot, in order
        self._scrolled = scrolled
        self._first = first  # () -> the name wanted first (or None: the first one)
        self._turns = turns if turns is not None else Turns()  # where the rest are made
        self._laid_out = False
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)

    def ensure(self, name=None, *, now: bool = True) -> None:
        """Lay the page out (once) and queue its sections, one per event-loop turn; make
        section ``name`` (default: the one wanted first) now, or (``now=False``) on the
        queue's next turn."""
        want = name if name is not None else self._first() if self._first else None
        slot = self.slots.get(want) or next(iter(self.slots.values()))
        if not self._laid_out:
            self._laid_out = True
            slots = list(self.slots.values())
            self.layout().addWidget(_scrolled(*slots) if self._scrolled else slots[0])
            for other in slots:  # the others, one per event-loop turn
                if other is not slot and not other.made:
                    self._turns.add(lambda other=other: self._make_queued(other))
        if now:
            slot.ensure()
        elif not slot.made and not slot.queued:
            slot.queued = True
            self._turns.add(lambda: self._make_queued(slot), first=True)

    def showEvent(self, event):
        self.ensure(now=False)  # shown (docked, a tab clicked): made on the next turn
        super().showEvent(event)

    def _make_queued(self, slot: _Slot) -> None:
        """A queued section's turn: made unless the window was closed meanwhile."""
        if self._alive is not None and not self._alive():
            return
        try:
            slot.layout()
        except RuntimeError:  # the panel was deleted (its Qt objects are gone)
            return
        slot.ensure()


class CurvedSectionsPanel(QWidget):
    """The plugin's widgets in one tabbed dock.

    A tab's forms are made the first time the tab is shown (docking the panel makes the
    forms of the entry's tab only); asking for a page (``panel.ruled``, :meth:`forms`)
    makes its tab's forms on demand.

    Parameters
    ----------
    napari_viewer : napari.Viewer

    Attributes
    ----------
    marker, from_path, ruled, coons : magicgui FunctionGui
    flatten_widget : FlattenWidget
    measure_table : MeasureTable
    lengths : QLabel
        The length of every marker curve (also in the status bar after an edit).
    activity : QLabel
        What the plugin is doing (a build, a flattening) or has just done.
    tabs : QTabWidget
    current : object
        The page of the entry last opened.
    turns : Turns
        What docking does after the entry's form, one step per event-loop turn: the
        window's layout, the shown tab's other forms, the curve manager (see :meth:`wait`).
    """

    def __init__(self, napari_viewer, parent=None):
        super().__init__(parent)
        self.viewer = _unwrap(napari_viewer)
        start_warmup(self.viewer)  # first use: compile the kernels in a background process
        self._napari_viewer = self.viewer  # found by the magicgui pages' choice callbacks
        self._entry = "New marker curve"
        self.lengths = QLabel("–")
        self.lengths.setWordWrap(True)
        self.lengths.setTextFormat(Qt.TextFormat.PlainText)  # layer names shown literally
        self.tabs = QTabWidget(self)
        self.turns = Turns()  # docking's later steps, one per event-loop turn
        self._slots: dict = {}  # page attribute -> the _Slot that makes it
        self._pages: dict = {}  # page attribute -> the _LazyPage (tab) holding it
        first = lambda: ENTRIES[self._entry][1]  # noqa: E731 - the entry's section first
        alive = lambda: _window_open(self.viewer)  # noqa: E731
        for tab in TABS[:-1]:
            slots = {a: self._slot(a, head) for a, head in PAGES[tab]}
            page = _LazyPage(
                slots, scrolled=tab != "Measure", first=first, turns=self.turns, alive=alive
            )
            self.tabs.addTab(page, tab)
            self._pages.update(dict.fromkeys(slots, page))
        # one sub-tab per vessel tool: each form is on screen without scrolling
        self.vessel_tabs = QTabWidget()
        for title, tip, pages in VESSEL_TABS:
            slots = {a: self._slot(a, head) for a, head in pages}
            page = _LazyPage(slots, first=first, turns=self.turns, alive=alive)
            self.vessel_tabs.addTab(page, title)
            self.vessel_tabs.setTabToolTip(self.vessel_tabs.count() - 1, tip)
            self._pages.update(dict.fromkeys(slots, page))
        self.tabs.addTab(self.vessel_tabs, "Vessels")
        for extra, owner in _OWNERS.items():
            self._slots[extra] = self._slots[owner]  # made with their form
        for i, tip in enumerate(TAB_TIPS):
            self.tabs.setTabToolTip(i, tip)
        self.activity = QLabel("", self)  # what runs now (see .feedback)
        self.activity.setWordWrap(True)
        self.activity.setTextFormat(Qt.TextFormat.PlainText)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.tabs)
        layout.addWidget(self.activity)
        self.setMinimumWidth(300)
        self.tabs.currentChanged.connect(
            lambda i: (
                self.measure_table.refresh()
                if TABS[i] == "Measure" and self.built("measure_table")
                else None
            )
        )
        from ..defaults import Defaults

        # the curve manager (it adds the crossings layer): a step of its own, after the
        # window's layout and the shown tab's forms (open_panel queues it)
        self.defaults = Defaults(self, follow=False)

    def wait(self, timeout: float = 30.0) -> bool:
        """Process events until docking's later steps (:attr:`turns`) have run and their
        widgets are shown; True if they have. For scripts and tests: docking returns before
        the forms are made (a page asked for is made at once)."""
        done = wait_until(lambda: not self.turns.pending, timeout)
        process_events()  # Qt shows a widget added to a shown layout on the next turn
        return done

    # ---- pages made on demand ---------------------------------------------------------
    def __getattr__(self, name):
        slots = self.__dict__.get("_slots")
        if slots is not None and name in slots and name not in self.__dict__:
            owner = _OWNERS.get(name, name)
            self._pages[owner].ensure(owner)  # the form, made now, in its tab's layout
            return self.__dict__[name]
        if name.startswith("_") or name == "native" or "_entry" not in self.__dict__:
            raise AttributeError(name)
        return getattr(self.current, name)

    def built(self, name: str):
        """The page ``name`` if it was made already, else None (nothing is made)."""
        return self.__dict__.get(name)

    def _slot(self, name: str, head) -> _Slot:
        slot = self._slots[name] = _Slot(lambda: self._make_section(name, head))
        return slot

    def _make_section(self, name: str, head) -> QWidget:
        """Make page ``name`` and its section's widget (``head``: its heading, None for
        none, ``"+…"`` folded)."""
        if name == "lengths":
            return _titled(head, self.lengths)
        make = _maker(name)
        page = make(self.viewer) if name in _TAKE_VIEWER else make()
        setattr(self, name, page)
        if name == "measure_table":
            widget = page
        elif name == "flatten_widget":
            for label in (page.report, page.roi, page.eigen):
                label.native.setWordWrap(True)
            # the table follows flat views made after it (by this tab or the console)
            page.run.changed.connect(
                lambda *_: self.measure_table.refresh() if self.built("measure_table") else None
            )
            widget = page.native
        elif head is None:
            widget = page.native
        elif head.startswith("+"):
            widget = _collapsed(head[1:], page)
        else:
            widget = _titled(head, page)
        if name == "coons":
            self._wrap_coons()
        if name == "stenosis":
            self._wrap_stenosis()
        self._made([name])
        return widget

    def _wrap_stenosis(self) -> None:
        """The stenosis report under its form."""
        from ..vessel_image import describe as describe_stenosis

        self.stenosis_report = QLabel("")
        self.stenosis_report.setWordWrap(True)
        self.stenosis_report.setTextFormat(Qt.TextFormat.PlainText)
        self.stenosis.native.layout().addWidget(self.stenosis_report)
        self.stenosis.called.connect(
            lambda r: self.stenosis_report.setText(describe_stenosis(r) if r else "")
        )

    def _made(self, names) -> None:
        """New pages: result boxes read only, choices, defaults and tooltips."""
        pages = [getattr(self, n) for n in names if n in self.FORMS]
        for page in pages:
            out = getattr(page, "_result_widget", None)
            if out is not None:
                out.tooltip = "What the last run made or said (read only)"
        defaults = self.__dict__.get("defaults")
        if defaults is not None:
            defaults.page_made(names)
        for page in pages:
            page.reset_choices()
        if defaults is not None:
            defaults.apply()

    def _wrap_coons(self) -> None:
        """The Coons report wraps (a one-line result box cut it)."""
        self.coons_report = QLabel("")
        self.coons_report.setWordWrap(True)
        self.coons_report.setTextFormat(Qt.TextFormat.PlainText)
        result = getattr(self.coons, "_result_widget", None)
        if result is not None:
            result.visible = False
        self.coons.native.layout().addWidget(self.coons_report)
        self.coons.called.connect(lambda value: self.coons_report.setText(str(value or "")))

    # ---- the entry last opened --------------------------------------------------------
    @property
    def current(self):
        """The page of the entry last opened (made if its tab was not yet)."""
        return getattr(self, ENTRIES[self._entry][1])

    def show_entry(self, name: str):
        """Show the tab of manifest entry ``name``; returns its page (made now)."""
        self._show(name)
        return self.current

    def _show(self, name: str) -> None:
        """Show the tab of manifest entry ``name``; its page is made on the queue's next
        turn (or when asked for)."""
        tab, attr = ENTRIES[name]
        self._entry = name
        self._pages[attr].ensure(attr, now=False)
        self.tabs.setCurrentIndex(TABS.index(tab))
        if tab == "Vessels":
            index = [any(a == attr for a, _ in pages) for _, _, pages in VESSEL_TABS].index(True)
            self.vessel_tabs.setCurrentIndex(index)

    def page(self, name: str):
        """The page of manifest entry ``name`` (without switching tabs)."""
        return getattr(self, ENTRIES[name][1])

    def __getitem__(self, key):
        return self.current[key]

    def __call__(self, *args, **kwargs):
        return self.current(*args, **kwargs)

    #: every form of the panel, in tab order (one list: choices, tooltips and defaults)
    FORMS = (
        "marker",
        "from_path",
        "ruled",
        "coons",
        "from_labels",
        "from_image",
        "from_mesh",
        "flatten_widget",
        "cpr",
        "cpr_export",
        "sections",
        "between",
        "centerline",
        "segment",
        "stenosis",
    )

    def forms(self) -> list:
        """Every form (magicgui container) of the panel, in tab order (made on demand)."""
        return [getattr(self, name) for name in self.FORMS]

    def built_forms(self) -> list:
        """The forms made so far (their tabs were shown or asked for), in tab order."""
        return [f for name in self.FORMS if (f := self.built(name)) is not None]

    def reset_choices(self, *_args) -> None:
        """Refresh the layer choices of every form made so far, then the defaults that
        follow the data (a tab made later starts from the viewer's layers then)."""
        for page in self.built_forms():
            page.reset_choices()
        self.defaults.apply()


def open_panel(napari_viewer, entry: str) -> CurvedSectionsPanel:
    """The viewer's panel at ``entry``'s tab, taken out of any previous dock.

    napari docks what a manifest widget command returns; the panel is one object per
    viewer, so the dock of the entry opened before is removed first.
    """
    viewer = _unwrap(napari_viewer)
    state = state_of(viewer)
    panel = state.panel
    new = panel is None
    if new:
        panel = state.panel = CurvedSectionsPanel(napari_viewer)
    else:
        try:
            viewer.window.remove_dock_widget(panel)
        except LookupError:
            pass
    # the rest in the panel's queue, one step per turn: the entry's form; once napari has
    # docked the panel, the window's layout; the curve manager (the curves, then the
    # crossings layer); the tab's other forms
    arrange_soon(viewer, queue=panel.turns)
    if new:
        panel.turns.add(lambda: _manage_curves(viewer, "curves", panel.defaults.follow_curves))
        panel.turns.add(lambda: _manage_curves(viewer, "crossings"))
        panel.turns.add(lambda: _manage_curves(viewer, "shown"))
    panel._show(entry)
    return panel


def _manage_curves(viewer, step: str, then=None) -> None:
    """The curve manager over three turns: the curves (``"curves"``; then ``then()``), the
    slice-crossings layer, hidden (``"crossings"``: adding a layer), then shown
    (``"shown"``: its first drawing builds its shaders)."""
    from .. import viewer_api

    if not _window_open(viewer):
        return
    mgr = viewer_api.curve_manager(viewer, crossings=False)
    if then is not None:
        then()
    if step == "crossings":
        mgr.add_crossings(visible=False)
    elif step == "shown":
        if mgr.crossings is not None and not mgr.crossings.visible:
            mgr.crossings.visible = True
        mgr.add_crossings()  # none yet (no curve before): from now on, with the first


def panel_of(viewer) -> CurvedSectionsPanel | None:
    """The viewer's panel, if one was opened."""
    return state_of(viewer).panel


class _Entry(QWidget):
    """A manifest widget command: "instantiating" it opens the panel at :attr:`entry`.

    napari accepts a widget contribution only if it is a ``QWidget`` (or magicgui
    ``Widget``) subclass, a ``MagicFactory`` or a function, and passes the viewer only to a
    class whose ``__init__`` names ``napari_viewer`` — both in the Plugins menu's path and
    in ``add_plugin_dock_widget``. So the entry is a ``QWidget`` subclass whose ``__new__``
    returns the viewer's one panel instead of a new widget (``__init__`` then never runs).
    """

    entry = ""

    def __new__(cls, napari_viewer):
        return open_panel(napari_viewer, cls.entry)

    def __init__(self, napari_viewer):  # pragma: no cover - never runs: __new__ returns a panel
        super().__init__()


class OpenMarker(_Entry):
    entry = "New marker curve"


class OpenFromPath(_Entry):
    entry = "Curve from path"


class OpenRuled(_Entry):
    entry = "Ruled surface"


class OpenCoons(_Entry):
    entry = "Coons surface"


class OpenFlatten(_Entry):
    entry = "Flatten surface"


class OpenMeasure(_Entry):
    entry = "Flat measurements"


class OpenCPR(_Entry):
    entry = "Straightened CPR"


class OpenSections(_Entry):
    entry = "Cross-sections"


class OpenCenterline(_Entry):
    entry = "Centerline from labels"
