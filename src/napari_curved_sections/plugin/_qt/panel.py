"""The one dock of the plugin, "Curved Sections": its widgets as tabs in workflow order.

Tabs: **Curves** (new marker curve, curve from a path, the curve lengths), **Surfaces**
(ruled, Coons), **Flatten**, **Measure**, **Vessels** (straightened CPR, cross-sections,
centerline from labels). Every Plugins-menu entry of the manifest opens
this one panel at its own tab (:func:`open_panel`): the panel moves into the dock napari
makes for the entry and the previous dock is removed, so there is always one. That dock
goes to the left, tabbed with napari's layer controls; the flat canvas docks on the right,
beside the main canvas (:func:`arrange`).

Each page scrolls, so the dock asks for little height and the window keeps the screen's
size; :func:`arrange` gives it most of the left column's height. The Vessels tab holds one
sub-tab per tool. The panel forwards item access, calls and unknown attributes to the page
of the entry last opened (``add_plugin_dock_widget(..., "Ruled surface")[1]["theta"]``).
"""

from __future__ import annotations

from qtpy.QtCore import Qt
from qtpy.QtWidgets import QLabel, QScrollArea, QTabWidget, QVBoxLayout, QWidget

from .._util import unwrap as _unwrap
from ..first_use import start_warmup
from ..state import state_of
from ..vessel_image import describe as describe_stenosis
from .docks import arrange
from .flatten_widget import FlattenWidget
from .measure_table import MeasureTable
from .sheet_widgets import (
    make_image_surface_widget,
    make_labels_surface_widget,
    make_mesh_surface_widget,
)
from .vessel_image_widgets import (
    make_centerline_between_widget,
    make_segment_lumen_widget,
    make_stenosis_widget,
)
from .vessel_widgets import (
    make_centerline_widget,
    make_cpr_widget,
    make_cross_sections_widget,
    make_straightened_volume_widget,
)
from .widgets import (
    make_coons_widget,
    make_curve_from_shape_widget,
    make_marker_curve_widget,
    make_ruled_widget,
)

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


class CurvedSectionsPanel(QWidget):
    """The plugin's widgets in one tabbed dock.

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
    """

    def __init__(self, napari_viewer, parent=None):
        super().__init__(parent)
        self.viewer = _unwrap(napari_viewer)
        start_warmup(self.viewer)  # first use: compile the kernels in a background process
        self._napari_viewer = self.viewer  # found by the magicgui pages' choice callbacks
        self.marker = make_marker_curve_widget()
        self.from_path = make_curve_from_shape_widget()
        self.ruled = make_ruled_widget()
        self.coons = make_coons_widget()
        self.from_labels = make_labels_surface_widget()
        self.from_image = make_image_surface_widget()
        self.from_mesh = make_mesh_surface_widget()
        self.flatten_widget = FlattenWidget(napari_viewer)
        self.measure_table = MeasureTable(napari_viewer)
        self.cpr = make_cpr_widget()
        self.cpr_export = make_straightened_volume_widget()
        self.sections = make_cross_sections_widget()
        self.centerline = make_centerline_widget()
        self.between = make_centerline_between_widget()
        self.segment = make_segment_lumen_widget()
        self.stenosis = make_stenosis_widget()
        self.stenosis_report = QLabel("")
        self.stenosis_report.setWordWrap(True)
        self.stenosis_report.setTextFormat(Qt.TextFormat.PlainText)
        self.stenosis.native.layout().addWidget(self.stenosis_report)
        self.stenosis.called.connect(
            lambda r: self.stenosis_report.setText(describe_stenosis(r) if r else "")
        )
        self.lengths = QLabel("–")
        self.lengths.setWordWrap(True)
        self.lengths.setTextFormat(Qt.TextFormat.PlainText)  # layer names shown literally
        self.tabs = QTabWidget(self)
        self.tabs.addTab(
            _scrolled(
                _titled("New marker curve", self.marker),
                _titled("Curve from a drawn path", self.from_path),
                _titled("Curve lengths", self.lengths),
            ),
            "Curves",
        )
        self.tabs.addTab(
            _scrolled(
                _titled("Ruled surface", self.ruled),
                _titled("Coons surface", self.coons),
                _titled("Surface from labels", self.from_labels),
                _titled("Surface from image", self.from_image),
                _titled("Surface from mesh layer", self.from_mesh),
            ),
            "Surfaces",
        )
        self.tabs.addTab(_scrolled(self.flatten_widget.native), "Flatten")
        self.tabs.addTab(self.measure_table, "Measure")
        # one sub-tab per vessel tool: each form is on screen without scrolling
        self.vessel_tabs = QTabWidget()
        for title, tip, pages in VESSEL_TABS:
            forms = [
                getattr(self, a).native
                if head is None
                else _collapsed(head[1:], getattr(self, a))
                if head.startswith("+")
                else _titled(head, getattr(self, a))
                for a, head in pages
            ]
            self.vessel_tabs.addTab(_scrolled(*forms), title)
            self.vessel_tabs.setTabToolTip(self.vessel_tabs.count() - 1, tip)
        self.tabs.addTab(self.vessel_tabs, "Vessels")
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
        self.current = self.marker
        self._wrap_results()
        # the table follows flat views made after it (by the Flatten tab or the console)
        self.flatten_widget.run.changed.connect(lambda *_: self.measure_table.refresh())
        self.tabs.currentChanged.connect(
            lambda i: self.measure_table.refresh() if TABS[i] == "Measure" else None
        )
        from ..defaults import Defaults

        self.defaults = Defaults(self)
        self.reset_choices()

    def _wrap_results(self) -> None:
        """Result texts wrap (a one-line box cut them): the Coons report, the flat view's."""
        self.coons_report = QLabel("")
        self.coons_report.setWordWrap(True)
        self.coons_report.setTextFormat(Qt.TextFormat.PlainText)
        result = getattr(self.coons, "_result_widget", None)
        if result is not None:
            result.visible = False
        self.coons.native.layout().addWidget(self.coons_report)
        self.coons.called.connect(lambda value: self.coons_report.setText(str(value or "")))
        fw = self.flatten_widget
        for label in (fw.report, fw.roi, fw.eigen):
            label.native.setWordWrap(True)
        for page in self.forms():
            out = getattr(page, "_result_widget", None)
            if out is not None:
                out.tooltip = "What the last run made or said (read only)"

    # ---- the entry last opened --------------------------------------------------------
    def show_entry(self, name: str):
        """Show the tab of manifest entry ``name``; returns its page."""
        tab, attr = ENTRIES[name]
        self.tabs.setCurrentIndex(TABS.index(tab))
        if tab == "Vessels":
            index = [any(a == attr for a, _ in pages) for _, _, pages in VESSEL_TABS].index(True)
            self.vessel_tabs.setCurrentIndex(index)
        self.current = getattr(self, attr)
        return self.current

    def page(self, name: str):
        """The page of manifest entry ``name`` (without switching tabs)."""
        return getattr(self, ENTRIES[name][1])

    def __getitem__(self, key):
        return self.current[key]

    def __call__(self, *args, **kwargs):
        return self.current(*args, **kwargs)

    def __getattr__(self, name):
        current = self.__dict__.get("current")
        if current is None or name.startswith("_") or name == "native":
            raise AttributeError(name)
        return getattr(current, name)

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
        """Every form (magicgui container) of the panel, in tab order."""
        return [getattr(self, name) for name in self.FORMS]

    def reset_choices(self, *_args) -> None:
        """Refresh every page's layer choices, then the defaults that follow the data."""
        for page in self.forms():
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
    if panel is None:
        panel = state.panel = CurvedSectionsPanel(napari_viewer)
    else:
        try:
            viewer.window.remove_dock_widget(panel)
        except LookupError:
            pass
    panel.show_entry(entry)
    from qtpy.QtCore import QTimer

    QTimer.singleShot(0, lambda: arrange(viewer))  # once napari has docked it
    return panel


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
