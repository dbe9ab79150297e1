"""The measurement table: rows of a flat view's measurements, copy and CSV export."""

from __future__ import annotations

import csv
import io

from qtpy.QtWidgets import (
    QApplication,
    QFileDialog,
    QHBoxLayout,
    QPushButton,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from ..state import state_of

__all__ = ["COLUMNS", "MeasureTable", "rows_to_csv"]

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
        copy = QPushButton("Copy", self)
        copy.clicked.connect(self.copy)
        export = QPushButton("Export CSV…", self)
        export.clicked.connect(lambda: self.export_csv())
        refresh = QPushButton("Refresh", self)
        refresh.clicked.connect(self.refresh)
        buttons = QHBoxLayout()
        for b in (refresh, copy, export):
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
