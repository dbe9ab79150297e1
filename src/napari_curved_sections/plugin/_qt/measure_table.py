"""The measurement table: rows of a flat view's measurements, copy and CSV export."""

from __future__ import annotations

import csv
import io

from qtpy.QtWidgets import (
    QApplication,
    QFileDialog,
    QHBoxLayout,
    QHeaderView,
    QMenu,
    QPushButton,
    QTableWidget,
    QTableWidgetItem,
    QToolButton,
    QVBoxLayout,
    QWidget,
)

from ..state import state_of

__all__ = ["COLUMNS", "SHOWN", "MeasureTable", "rows_to_csv"]

#: table columns (keys of a measurement row)
#: the 3D (on-surface) value first, with its unit
COLUMNS = (
    "on_surface",
    "unit",
    "quantity",
    "type",
    "shape",
    "flat",
    "perimeter",
    "radius",
    "surface",
    "method",
)
_HEADERS = {"on_surface": "3D (on surface)", "flat": "flat (2D)"}
#: columns shown by default (the rest on demand, from the "columns" menu); copy and CSV
#: export always hold every column
SHOWN = ("on_surface", "unit", "quantity")
_TIPS = {
    "on_surface": "the measurement on the surface, in 3D: length or enclosed area",
    "unit": "unit of the 3D value (the volume's world unit, or its square)",
    "quantity": "length, area or radius",
    "type": "what was drawn is measured as: line, path, closed region",
    "shape": "the napari shape drawn on the flat view",
    "flat": "the same measurement in the flat image (2D), for comparison",
    "perimeter": "3D perimeter of a closed shape",
    "radius": "on-surface radius of a circle around the focus (radial planes)",
    "surface": "the surface layer measured on",
    "method": "the flattening method of the view",
}


def rows_to_csv(rows) -> str:
    """Measurement rows as CSV text (header = :data:`COLUMNS`)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: r.get(k, "") for k in COLUMNS})
    return buf.getvalue()


class MeasureTable(QWidget):
    """Measurements made on the flat views (lengths and areas on the surface).

    Parameters
    ----------
    napari_viewer : napari.Viewer
        Rows come from the viewer's linked views (``state_of(viewer).views()``: flat
        views, straightened CPRs, cross-sections).
    """

    def __init__(self, napari_viewer, parent=None):
        super().__init__(parent)
        self.viewer = getattr(napari_viewer, "__wrapped__", napari_viewer)
        self.rows: list[dict] = []
        self.table = QTableWidget(0, len(COLUMNS), self)
        self.table.setHorizontalHeaderLabels([_HEADERS.get(c, c) for c in COLUMNS])
        header = self.table.horizontalHeader()
        header.setStretchLastSection(True)
        header.setSectionResizeMode(QHeaderView.ResizeMode.Interactive)
        for j, key in enumerate(COLUMNS):
            self.table.horizontalHeaderItem(j).setToolTip(_TIPS[key])
        self.table.setToolTip("Measurements drawn on the flat views and CPRs, in 3D")
        self.column_actions = {}
        menu = QMenu(self)
        menu.setToolTipsVisible(True)
        for j, key in enumerate(COLUMNS):
            act = menu.addAction(_HEADERS.get(key, key))
            act.setToolTip(_TIPS[key])
            act.setCheckable(True)
            act.setChecked(key in SHOWN)
            act.toggled.connect(lambda on, j=j: self.table.setColumnHidden(j, not on))
            self.table.setColumnHidden(j, key not in SHOWN)
            self.column_actions[key] = act
        columns = QToolButton(self)
        columns.setText("Columns")
        columns.setToolTip("Show more columns (flat length, perimeter, radius, surface, …)")
        columns.setMenu(menu)
        columns.setPopupMode(QToolButton.ToolButtonPopupMode.InstantPopup)
        copy = QPushButton("Copy", self)
        copy.setToolTip("Copy every column of the table to the clipboard as CSV")
        copy.clicked.connect(self.copy)
        export = QPushButton("Export CSV…", self)
        export.setToolTip("Save every column of the table as a CSV file")
        export.clicked.connect(lambda: self.export_csv())
        refresh = QPushButton("Refresh", self)
        refresh.setToolTip("Re-read the measurements of every flat view and CPR")
        refresh.clicked.connect(self.refresh)
        buttons = QHBoxLayout()
        for b in (refresh, columns, copy, export):
            buttons.addWidget(b)
        layout = QVBoxLayout(self)
        layout.addWidget(self.table)
        layout.addLayout(buttons)
        self._followed: set = set()
        self.refresh()

    def refresh(self) -> None:
        """Re-read every flat view's and CPR's measurements (and follow new ones)."""
        rows = []
        for ctl in state_of(self.viewer).views():  # flat views, CPRs, sections
            if id(ctl) not in self._followed:
                ctl.events.measured.connect(lambda e: self.refresh())
                self._followed.add(id(ctl))
            rows.extend(ctl.measurements)
        self.set_rows(rows)

    def set_rows(self, rows) -> None:
        """Show ``rows`` (dicts keyed by :data:`COLUMNS`)."""
        self.rows = list(rows)
        self.table.setRowCount(len(self.rows))
        for i, r in enumerate(self.rows):
            for j, key in enumerate(COLUMNS):
                v = r.get(key, "")
                text = f"{v:.4g}" if isinstance(v, float) else str(v)
                self.table.setItem(i, j, QTableWidgetItem(text))
        self.table.resizeColumnsToContents()

    def visible_columns(self) -> list[str]:
        """The columns on screen, in order."""
        return [c for j, c in enumerate(COLUMNS) if not self.table.isColumnHidden(j)]

    def show_columns(self, *names: str) -> None:
        """Show ``names`` (keys of :data:`COLUMNS`) besides the columns already shown."""
        for name in names:
            self.column_actions[name].setChecked(True)

    def copy(self) -> str:
        """Copy the table to the clipboard as CSV; returns the text."""
        text = rows_to_csv(self.rows)
        QApplication.clipboard().setText(text)
        return text

    def export_csv(self, path=None) -> str | None:
        """Write the table to ``path`` (asks for one when None); returns the path."""
        if path is None:
            path, _ = QFileDialog.getSaveFileName(self, "Export measurements", "", "CSV (*.csv)")
            if not path:
                return None
        with open(path, "w", newline="") as fh:
            fh.write(rows_to_csv(self.rows))
        return str(path)
