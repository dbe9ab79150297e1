"""The docked panel of a cross-section view: its canvas, position slider, label, lumen plot.

Only Qt and matplotlib here; what the panel shows and what its slider does belong to
:class:`~..vessel.CrossSectionView`. The lumen plot is a matplotlib figure drawn (Agg) in a
thread worker at the widget's size and painted as an image, its cursor a line painted over
it: no figure draw on the UI thread, neither its first one nor after a resize.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from qtpy.QtCore import QLineF, QRectF, Qt
from qtpy.QtGui import QColor, QImage, QPainter, QPen
from qtpy.QtWidgets import QLabel, QSlider, QVBoxLayout, QWidget

from ..worker import SingleWorker
from .flat_canvas import FlatCanvas

__all__ = ["ProfileFigure", "ProfilePlot", "RenderedPlot", "SectionPanel"]

#: the plot's size before it is laid out (logical pixels at the figure's 100 dpi)
PLOT_SIZE = (400, 240)


@dataclass
class ProfileFigure:
    """The lumen plot's matplotlib objects (no Qt: a worker may build and draw them).

    Attributes
    ----------
    figure : matplotlib.figure.Figure
        Area (left axis) and minimum / maximum diameter (right axis) along ``s``.
    lines : dict
        ``"area"``, ``"d_min"``, ``"d_max"``: their ``Line2D``.
    cursor : matplotlib.lines.Line2D
        The vertical line at ``s`` (animated: left out of the figure's draws; the widget
        paints it over the drawn image).
    """

    figure: object
    lines: dict
    cursor: object

    @classmethod
    def of(cls, p) -> ProfileFigure:
        """The plot of a :func:`~napari_curved_sections.lumen_profile` ``p``."""
        from matplotlib.figure import Figure

        # constrained layout fits the labels at any size without tight_layout's warnings
        fig = Figure(figsize=(PLOT_SIZE[0] / 100, PLOT_SIZE[1] / 100), layout="constrained")
        ax = fig.add_subplot(111)
        (area,) = ax.plot(p["s"], p["area"], label="area (mm²)")
        ax.set_xlabel("s (mm)")
        ax2 = ax.twinx()
        (d_min,) = ax2.plot(p["s"], p["d_min"], "g--", label="d min (mm)")
        (d_max,) = ax2.plot(p["s"], p["d_max"], "r--", label="d max (mm)")
        ax.legend(loc="upper left", fontsize=7)
        ax2.legend(loc="upper right", fontsize=7)
        cursor = ax.axvline(0.0, color="k", animated=True)
        return cls(fig, {"area": area, "d_min": d_min, "d_max": d_max}, cursor)

    def set_profile(self, p) -> None:
        """Plot a new profile (the axes follow its limits)."""
        for key, line in self.lines.items():
            line.set_data(p["s"], p[key])
        for ax in self.figure.axes:
            ax.relim()
            ax.autoscale_view()

    def render(self, width: int, height: int, ratio: float = 1.0) -> RenderedPlot:
        """Draw the figure (Agg) at ``width`` × ``height`` logical pixels, ``ratio`` device
        pixels each (thread-safe while no other thread uses the figure)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        fig = self.figure
        canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
        fig.set_dpi(100.0 * ratio)
        fig.set_size_inches(max(width, 1) / 100.0, max(height, 1) / 100.0)
        canvas.draw()
        rgba = np.array(canvas.buffer_rgba(), copy=True)
        ax = self.cursor.axes
        (x0, _), (x1, _) = ax.transData.transform([[0.0, 0.0], [1.0, 0.0]])
        bottom, top = ax.bbox.y0, ax.bbox.y1  # device pixels from the image's bottom
        rows = rgba.shape[0]
        return RenderedPlot(
            rgba, (width, height), ratio, (x0, x1 - x0), (rows - top, rows - bottom)
        )


@dataclass
class RenderedPlot:
    """A drawn :class:`ProfileFigure`: its RGBA image and where its cursor goes.

    Attributes
    ----------
    rgba : ndarray, (rows, cols, 4) uint8
        The image, device pixels.
    size : tuple of int
        ``(width, height)`` in logical pixels it was drawn for.
    ratio : float
        Device pixels per logical pixel.
    x_of_s : tuple of float
        ``(x0, dx)``: the cursor at ``s`` is at column ``x0 + s·dx`` (device pixels).
    rows : tuple of float
        ``(top, bottom)`` of the axes, device pixel rows (the cursor's extent).
    """

    rgba: np.ndarray
    size: tuple
    ratio: float
    x_of_s: tuple
    rows: tuple


class ProfilePlot(QWidget):
    """Paints a :class:`ProfileFigure`, drawn in a thread worker at the widget's size (one
    draw at a time; a resize meanwhile is drawn next, the latest size only), and its
    cursor at :meth:`set_cursor`. Until a draw of the right size arrives, the last one is
    painted scaled.

    Parameters
    ----------
    plot : ProfileFigure
    rendered : RenderedPlot, optional
        A draw made beforehand (in the worker that built the figure).
    held : bool
        Start no draw until :meth:`release` (the image made beforehand is painted scaled).
    """

    def __init__(
        self, plot: ProfileFigure, rendered: RenderedPlot | None = None, parent=None, *,
        held: bool = False,
    ):  # fmt: skip
        super().__init__(parent)
        self.plot = plot
        self._held = held
        self.rendered = None
        self._image = None
        self._s = None
        self._wanted = None  # (width, height, ratio) to draw next
        self._new_profile = None  # a profile to plot in the next draw
        self._worker = SingleWorker(self._on_rendered, self._on_error, self._next)
        self.setMinimumHeight(150)  # readable axes; the dock gives the canvas the rest
        if rendered is not None:
            self._on_rendered(rendered)

    @property
    def busy(self) -> bool:
        """True while a draw runs or waits (not while :attr:`held`)."""
        return self._worker.running or (self._wanted is not None and not self._held)

    @property
    def held(self) -> bool:
        """True until :meth:`release` when made ``held``."""
        return self._held

    def release(self) -> None:
        """Draw from now on (at the widget's size, if it differs from the last draw)."""
        self._held = False
        self._request()

    def wait(self, timeout: float = 30.0) -> bool:
        """Process events until the last draw asked for is painted (tests, scripts)."""
        from .events import wait_until

        return wait_until(lambda: not self.busy, timeout)

    def set_cursor(self, s: float) -> None:
        """Paint the cursor at ``s`` (a repaint of the image, no figure draw)."""
        self._s = float(s)
        self.plot.cursor.set_xdata([s, s])
        self.update()

    def set_profile(self, p) -> None:
        """Plot a new profile (drawn in the worker)."""
        self._new_profile = p
        self._request()

    def resizeEvent(self, event):
        super().resizeEvent(event)
        self._request()

    def showEvent(self, event):
        super().showEvent(event)
        self._request()

    def _request(self) -> None:
        if not self.isVisible():
            return  # drawn at its size (with any new profile) once it is shown
        want = (self.width(), self.height(), float(self.devicePixelRatioF()))
        r = self.rendered
        if self._new_profile is None and r is not None and (*r.size, r.ratio) == want:
            return
        self._wanted = want
        if not self._worker.running:
            self._next()

    def _next(self) -> None:
        if self._wanted is None or self._worker.running or self._held:
            return
        (width, height, ratio), self._wanted = self._wanted, None
        plot, profile, self._new_profile = self.plot, self._new_profile, None

        def job():
            if profile is not None:
                plot.set_profile(profile)
            return plot.render(width, height, ratio)

        self._worker.start(job)

    def _on_rendered(self, rendered: RenderedPlot) -> None:
        rows, cols = rendered.rgba.shape[:2]
        image = QImage(rendered.rgba.data, cols, rows, 4 * cols, QImage.Format.Format_RGBA8888)
        self.rendered, self._image = rendered, image.copy()  # the copy owns its pixels
        try:
            self.update()
        except RuntimeError:  # the panel was closed meanwhile
            pass

    def _on_error(self, message: str) -> None:
        from ..feedback import notify

        notify("error", f"lumen plot not drawn: {message}")

    def paintEvent(self, event):
        painter = QPainter(self)
        try:
            painter.fillRect(self.rect(), QColor("white"))
            r = self.rendered
            if r is None:
                return
            painter.drawImage(QRectF(self.rect()), self._image)
            if self._s is None:
                return
            # device pixels of the draw → this widget's logical pixels (scaled meanwhile)
            fx = self.width() / (r.rgba.shape[1] or 1)
            fy = self.height() / (r.rgba.shape[0] or 1)
            x = (r.x_of_s[0] + self._s * r.x_of_s[1]) * fx
            painter.setPen(QPen(QColor("black"), 1.5 * 100.0 / 72.0))
            painter.drawLine(QLineF(x, r.rows[0] * fy, x, r.rows[1] * fy))
        finally:
            painter.end()


class SectionPanel(QWidget):
    """A section canvas over a slider of ``steps`` steps, a label and, with a lumen
    ``profile``, its plot (area, minimum and maximum diameter along ``s``).

    Attributes
    ----------
    canvas : FlatCanvas
    slider : QSlider
    label : QLabel
    plot : ProfilePlot or None
        The lumen plot (:meth:`add_plot`).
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
        self.figure = self.cursor = self.plot = None
        if profile is not None:
            self.add_plot(ProfileFigure.of(profile))

    def add_plot(self, plot: ProfileFigure, rendered=None, *, held: bool = False) -> None:
        """Add the lumen plot under the label (``rendered``: its first draw, made
        beforehand; ``held``: no draw until ``plot.release()``)."""
        self.plot = ProfilePlot(plot, rendered, self, held=held)
        self.figure, self.cursor = plot.figure, plot.cursor
        self.layout().addWidget(self.plot, 1)

    def show_profile(self, p) -> None:
        """Plot a new lumen profile (after the curve was edited)."""
        if self.plot is not None:
            self.plot.set_profile(p)

    def show_position(self, s: float, value: int, text: str) -> None:
        """Move the plot's cursor to ``s``, the slider to ``value`` (without its signal)
        and show ``text``."""
        if self.plot is not None:
            self.plot.set_cursor(s)
        if self.slider.value() != value:
            self.slider.blockSignals(True)
            self.slider.setValue(value)
            self.slider.blockSignals(False)
        self.label.setText(text)
