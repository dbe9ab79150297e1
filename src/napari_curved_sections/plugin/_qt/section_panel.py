"""The docked panel of a cross-section view: its canvas, position slider, label, lumen plot.

Only Qt and matplotlib here; what the panel shows and what its slider does belong to
:class:`~..vessel.CrossSectionView`.
"""

from __future__ import annotations

from qtpy.QtCore import Qt
from qtpy.QtWidgets import QLabel, QSlider, QVBoxLayout, QWidget

from .flat_canvas import FlatCanvas

__all__ = ["SectionPanel"]


class SectionPanel(QWidget):
    """A section canvas over a slider of ``steps`` steps, a label and, with a lumen
    ``profile``, its plot (area, minimum and maximum diameter along ``s``).

    Attributes
    ----------
    canvas : FlatCanvas
    slider : QSlider
    label : QLabel
    figure, cursor : matplotlib Figure and the vertical line at ``s``, or None
    """

    def __init__(self, viewer, steps: int, on_slider, profile=None, parent=None):
        super().__init__(parent)
        self.canvas = FlatCanvas(viewer)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.canvas, 1)
        self.slider = QSlider(Qt.Orientation.Horizontal, self)
        self.slider.setRange(0, steps)
        self.slider.valueChanged.connect(on_slider)
        layout.addWidget(self.slider)
        self.label = QLabel("", self)
        layout.addWidget(self.label)
        self.figure = self.cursor = None
        if profile is not None:
            layout.addWidget(self._profile_plot(profile), 1)

    def _profile_plot(self, p):
        from matplotlib.backends.backend_qtagg import FigureCanvasQTAgg
        from matplotlib.figure import Figure

        # constrained layout fits the labels at any size without tight_layout's warnings
        self.figure = fig = Figure(figsize=(4, 2.4), layout="constrained")
        ax = fig.add_subplot(111)
        (area,) = ax.plot(p["s"], p["area"], label="area (mm²)")
        ax.set_xlabel("s (mm)")
        ax2 = ax.twinx()
        (d_min,) = ax2.plot(p["s"], p["d_min"], "g--", label="d min (mm)")
        (d_max,) = ax2.plot(p["s"], p["d_max"], "r--", label="d max (mm)")
        self._lines = {"area": area, "d_min": d_min, "d_max": d_max}
        ax.legend(loc="upper left", fontsize=7)
        ax2.legend(loc="upper right", fontsize=7)
        self.cursor = ax.axvline(0.0, color="k")
        plot = FigureCanvasQTAgg(fig)
        plot.setMinimumHeight(150)  # readable axes; the dock gives the canvas the rest
        return plot

    def show_profile(self, p) -> None:
        """Plot a new lumen profile (after the curve was edited)."""
        if self.figure is None:
            return
        for key, line in self._lines.items():
            line.set_data(p["s"], p[key])
        for ax in self.figure.axes:
            ax.relim()
            ax.autoscale_view()
        self.figure.canvas.draw_idle()

    def show_position(self, s: float, value: int, text: str) -> None:
        """Move the plot's cursor to ``s``, the slider to ``value`` (without its signal)
        and show ``text``."""
        if self.cursor is not None:
            self.cursor.set_xdata([s, s])
            self.figure.canvas.draw_idle()
        if self.slider.value() != value:
            self.slider.blockSignals(True)
            self.slider.setValue(value)
            self.slider.blockSignals(False)
        self.label.setText(text)
