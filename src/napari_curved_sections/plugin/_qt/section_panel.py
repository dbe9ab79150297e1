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
    plot : FigureCanvasQTAgg or None
        The lumen plot's widget (:meth:`add_plot`).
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
        self.figure = self.cursor = self.plot = None
        if profile is not None:
            self.add_plot(profile)

    def add_plot(self, profile, *, shown: bool = True) -> None:
        """Add the plot of a lumen ``profile`` under the label; ``shown=False`` keeps it
        hidden (no draw) until ``plot.show()`` (a staged opening draws it on its own turn).
        """
        self.plot = self._profile_plot(profile)
        self.layout().addWidget(self.plot, 1)
        if not shown:
            self.plot.hide()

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
        # the cursor is animated: left out of full draws and blitted over their saved
        # background at each step (a step redraws one line, not the whole figure)
        self.cursor = ax.axvline(0.0, color="k", animated=True)
        self._background = None
        plot = self._plot = FigureCanvasQTAgg(fig)
        plot.mpl_connect("draw_event", self._on_draw)
        plot.setMinimumHeight(150)  # readable axes; the dock gives the canvas the rest
        return plot

    def _on_draw(self, event) -> None:
        """After a full draw: save the background and draw the cursor over it."""
        self._background = self._plot.copy_from_bbox(self.figure.bbox)
        self.cursor.axes.draw_artist(self.cursor)

    def _blit_cursor(self) -> None:
        if self._background is None:  # not drawn yet: the first full draw shows it
            self.figure.canvas.draw_idle()
            return
        self._plot.restore_region(self._background)
        self.cursor.axes.draw_artist(self.cursor)
        self._plot.blit(self.figure.bbox)

    def show_profile(self, p) -> None:
        """Plot a new lumen profile (after the curve was edited)."""
        if self.figure is None:
            return
        for key, line in self._lines.items():
            line.set_data(p["s"], p[key])
        for ax in self.figure.axes:
            ax.relim()
            ax.autoscale_view()
        self._background = None  # the axes changed: the next full draw saves it again
        self.figure.canvas.draw_idle()

    def show_position(self, s: float, value: int, text: str) -> None:
        """Move the plot's cursor to ``s``, the slider to ``value`` (without its signal)
        and show ``text``."""
        if self.cursor is not None:
            self.cursor.set_xdata([s, s])
            self._blit_cursor()
        if self.slider.value() != value:
            self.slider.blockSignals(True)
            self.slider.setValue(value)
            self.slider.blockSignals(False)
        self.label.setText(text)
