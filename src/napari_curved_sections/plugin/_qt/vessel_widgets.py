"""Docked magicgui widgets of the vessel workflow (npe2 ``widgets`` contributions).

"Straightened CPR", "Export straightened volume", "Cross-sections" and "Centerline from
labels": each handler calls one
function of :mod:`napari_curved_sections.plugin.vessel` and turns a ``ValueError`` into an
error notification (nothing on screen changes then). Once a CPR or a cross-section panel
exists for the chosen curve and volume, its controls update it live (the CPR's rotation
angle, width, slab; the section's position). Curves are listed with their length.

Each factory is self-contained, so a tabbed panel can hold them as tabs::

    for factory in (make_cpr_widget, make_cross_sections_widget, make_centerline_widget):
        tabs.addTab(factory().native, ...)
"""

from enum import Enum
from pathlib import Path
from typing import Optional

import napari
from magicgui import magic_factory

from .. import vessel
from ..cpr_link import cpr_views
from ..state import state_of
from .docks import arrange
from .widgets import _curve_choices, _error, _find_viewer

__all__ = [
    "Slab",
    "make_centerline_widget",
    "make_cpr_widget",
    "make_cross_sections_widget",
    "make_straightened_volume_widget",
]


class Slab(Enum):
    """How the layers of a thick CPR combine (the core ``slab``)."""

    mean = "mean"
    MIP = "max"
    MinIP = "min"


def _arrange(viewer) -> None:
    """Once the new dock is in: the panel keeps its room, the right column is shared."""
    from qtpy.QtCore import QTimer

    QTimer.singleShot(0, lambda: arrange(viewer))


def _live_cpr(viewer, curve, volume):
    """The newest live CPR of exactly this curve and volume layer, or None."""
    if viewer is None or curve is None or volume is None:
        return None
    views = [v for v in cpr_views(viewer) if v.curve_layer is curve and v.volume_layer is volume]
    return views[-1] if views else None


def _live_sections(viewer, curve):
    """The live cross-section panel of ``curve`` (the viewer's state holds them), or None."""
    if viewer is None or curve is None:
        return None
    views = [v for v in state_of(viewer).sections if v.curve_layer is curve and not v.closed]
    return views[-1] if views else None


# ---- labels chosen by name -----------------------------------------------------------
#: words of a structure name that make it the default lumen (after the curve's own name)
_VESSEL_WORDS = ("aorta", "arter", "vessel", "lumen", "vein", "cava", "carotid", "coronar")


def label_names(layer) -> dict:
    """``{value: name}`` of a Labels layer, from its ``features`` (an ``index`` column and a
    ``structure``, ``name`` or ``label`` column); empty when the layer has no names."""
    feats = getattr(layer, "features", None)
    if feats is None or not len(feats):
        return {}
    col = next((c for c in ("structure", "name", "label") if c in feats), None)
    if col is None:
        return {}
    index = feats["index"] if "index" in feats else feats.index
    return {int(i): str(n) for i, n in zip(index, feats[col], strict=True) if int(i) != 0}


def _guess_label(names: dict, curve_name: str = ""):
    """The structure a curve of that name most likely follows, else a vessel, else None."""
    words = curve_name.lower()
    for value, name in names.items():
        if name.lower() in words:
            return value
    for word in _VESSEL_WORDS:
        for value, name in names.items():
            if word in name.lower():
                return value
    return None


def _attach_structure_box(widget) -> None:
    """A "structure" box above the label spin box: the labels layer's names, by name."""
    from qtpy.QtWidgets import QComboBox, QHBoxLayout, QLabel, QWidget

    row = QWidget()
    line = QHBoxLayout(row)
    line.setContentsMargins(0, 0, 0, 0)
    caption = QLabel("structure")
    box = QComboBox()
    box.setToolTip(
        "the structure to measure, by name (the labels layer's features: an index and a "
        "structure or name column); sets the label value below"
    )
    caption.setToolTip(box.toolTip())
    line.addWidget(caption)
    line.addWidget(box, 1)
    layout = widget.native.layout()
    index = layout.indexOf(widget["label"].native.parentWidget())  # the label's row
    layout.insertWidget(index if index >= 0 else layout.count(), row)
    has_curve = any(w.name == "curve" for w in widget)
    widget.structure_box = box
    state = {"filling": False}

    def fill(*_):
        names = label_names(widget["labels"].value)
        state["filling"] = True
        box.clear()
        for value, name in names.items():
            box.addItem(f"{name} ({value})", value)
        row.setVisible(bool(names))
        curve = widget["curve"].value if has_curve else None
        guess = _guess_label(names, getattr(curve, "name", ""))
        if guess is not None:
            widget["label"].value = guess
        state["filling"] = False
        sync()

    def pick(index):
        if not state["filling"] and index >= 0:
            widget["label"].value = int(box.itemData(index))

    def sync(*_):
        index = box.findData(int(widget["label"].value))
        if index != box.currentIndex():
            state["filling"] = True
            box.setCurrentIndex(index)
            state["filling"] = False

    box.currentIndexChanged.connect(pick)
    widget["label"].changed.connect(sync)
    widget["labels"].changed.connect(fill)
    if has_curve:
        widget["curve"].changed.connect(fill)
    widget.refill_structures = fill
    fill()


# ---- straightened CPR ----------------------------------------------------------------
_CPR_CONTROLS = ("width", "angle", "thickness", "slab", "pixel_size")  # live: update the CPR


def _cpr_init(widget) -> None:
    def update(*_):
        cpr = _live_cpr(_find_viewer(widget), widget["curve"].value, widget["volume"].value)
        if cpr is None:
            return
        try:
            cpr.update(**_cpr_options(**{n: widget[n].value for n in _CPR_CONTROLS}))
        except (TypeError, ValueError) as exc:
            _error(exc)

    for name in _CPR_CONTROLS:
        widget[name].changed.connect(update)


def _cpr_options(width, angle, thickness, slab, pixel_size) -> dict:
    """The CPR's keywords from the widget's values (pixel size 0: the volume's)."""
    return {
        "width": float(width),
        "angle": float(angle),
        "thickness": float(thickness),
        "slab": slab.value,
        "pixel_size": float(pixel_size) or None,
    }


@magic_factory(
    call_button="Show straightened CPR",
    widget_init=_cpr_init,
    curve={
        "widget_type": "ComboBox",
        "choices": _curve_choices,
        "tooltip": "the centerline: a marker curve (its length is shown)",
    },
    volume={"tooltip": "the 3D volume to sample"},
    width={
        "min": 0.1,
        "max": 2000.0,
        "step": 1.0,
        "tooltip": "band width across the curve, world units (mm); wider than twice the "
        "radius of curvature folds (red rows)",
    },
    angle={
        "widget_type": "FloatSlider",
        "min": -180.0,
        "max": 180.0,
        "step": 1.0,
        "tooltip": "rotation of the CPR about the centerline, degrees (updates live)",
    },
    thickness={
        "min": 0.0,
        "max": 200.0,
        "step": 0.5,
        "tooltip": "slab thickness perpendicular to the CPR, mm (0: a single layer)",
    },
    slab={"tooltip": "how slab layers combine: mean, MIP (max) or MinIP (min)"},
    pixel_size={
        "min": 0.0,
        "max": 20.0,
        "step": 0.05,
        "tooltip": "CPR pixel size, mm (0: the volume's smallest voxel spacing)",
    },
)
def make_cpr_widget(
    viewer: napari.Viewer,
    curve=None,
    volume: napari.layers.Image = None,
    width: float = 40.0,
    angle: float = 0.0,
    thickness: float = 0.0,
    slab: Slab = Slab.mean,
    pixel_size: float = 0.0,
) -> None:
    """Show the straightened CPR of a marker curve in the flat canvas.

    Parameters
    ----------
    viewer : napari.Viewer
    curve : napari.layers.Points
        A marker curve.
    volume : napari.layers.Image
    width : float
        Band width, mm.
    angle : float
        Rotation about the centerline, degrees.
    thickness : float
        Slab thickness, mm.
    slab : Slab
    pixel_size : float
        mm; 0 = the volume's voxel spacing.
    """
    try:
        if curve is None or volume is None:
            raise ValueError("pick a curve (marker curve layer) and a volume (Image layer)")
        opts = _cpr_options(width, angle, thickness, slab, pixel_size)
        cpr = _live_cpr(viewer, curve, volume)
        if cpr is not None:
            cpr.update(**opts)
            for ly in cpr.canvas.flat_viewer.layers:  # bring it back on screen
                ly.visible = ly in cpr.flat_layers()
        else:
            vessel.add_straightened_cpr(viewer, curve, volume, **opts)
            _arrange(viewer)
    except (TypeError, ValueError) as exc:
        _error(exc)


# ---- straightened volume export -------------------------------------------------------
def _export_in_worker(viewer, run, total: int, path):
    """Write in a thread worker with a napari progress bar (one step per row block); the
    result and any error as notifications. Returns the worker (tests wait on it)."""
    from napari.qt.threading import create_worker

    from ..feedback import notify

    worker = create_worker(
        run,
        _start_thread=False,
        _progress={"total": total, "desc": f"writing {Path(path).name}"},
    )
    worker.returned.connect(lambda out: notify("info", f"straightened volume written to {out}"))
    worker.errored.connect(lambda exc: _error(f"straightened volume not written: {exc}"))
    worker.start()
    return worker


@magic_factory(
    call_button="Export straightened volume",
    curve={
        "widget_type": "ComboBox",
        "choices": _curve_choices,
        "tooltip": "the centerline: a marker curve (its length is shown)",
    },
    volume={"tooltip": "the 3D volume to straighten"},
    width={
        "min": 0.1,
        "max": 2000.0,
        "step": 1.0,
        "tooltip": "extent across the curve along the CPR's columns, mm",
    },
    depth={
        "min": 0.1,
        "max": 2000.0,
        "step": 1.0,
        "tooltip": "extent across the curve perpendicular to the CPR, mm",
    },
    angle={
        "min": -180.0,
        "max": 180.0,
        "step": 1.0,
        "tooltip": "rotation about the centerline, degrees (as the CPR's angle)",
    },
    pixel_size={
        "min": 0.0,
        "max": 20.0,
        "step": 0.05,
        "tooltip": "voxel size of the straightened volume, mm (0: the volume's smallest "
        "voxel spacing)",
    },
    path={
        "mode": "w",
        "filter": "*.ome.zarr",
        "tooltip": "the OME-Zarr folder to write (a new name; an existing OME-Zarr is "
        "replaced): the volume, every voxel's 3D position and the frames",
    },
)
def make_straightened_volume_widget(
    viewer: napari.Viewer,
    curve=None,
    volume: napari.layers.Image = None,
    width: float = 40.0,
    depth: float = 40.0,
    angle: float = 0.0,
    pixel_size: float = 0.0,
    path: Path = Path("straightened.ome.zarr"),
):
    """Write the straightened volume along a curve to an OME-Zarr, in the background.

    Parameters
    ----------
    viewer : napari.Viewer
    curve : napari.layers.Points
    volume : napari.layers.Image
    width, depth : float
        mm.
    angle : float
        Degrees.
    pixel_size : float
        mm; 0 = the volume's voxel spacing.
    path : Path
        The ``.ome.zarr`` folder.
    """
    try:
        if curve is None or volume is None:
            raise ValueError("pick a curve (marker curve layer) and a volume (Image layer)")
        run, total = vessel.straightened_volume_export(
            viewer, curve, volume, path, width=width, depth=depth, angle=angle,
            pixel_size=pixel_size or None,
        )  # fmt: skip
    except (TypeError, ValueError) as exc:
        _error(exc)
        return None
    return _export_in_worker(viewer, run, total, path)


# ---- cross-sections ------------------------------------------------------------------
def _sections_init(widget) -> None:
    def set_range(*_):
        from ..curves import curve_from_layer

        try:
            length = curve_from_layer(widget["curve"].value).length
        except (AttributeError, ValueError):
            return
        widget["position"].max = max(length, 1e-3)

    def move(*_):
        view = _live_sections(_find_viewer(widget), widget["curve"].value)
        if view is None:
            return
        try:
            # sampled in a worker; a drag shows the latest position
            view.request_position(float(widget["position"].value), clip=False)
        except ValueError as exc:
            _error(exc)

    widget["curve"].changed.connect(set_range)
    widget["position"].changed.connect(move)
    set_range()
    _attach_structure_box(widget)


@magic_factory(
    call_button="Show cross-sections",
    widget_init=_sections_init,
    curve={
        "widget_type": "ComboBox",
        "choices": _curve_choices,
        "tooltip": "the centerline: a marker curve (its length is shown)",
    },
    volume={"tooltip": "the 3D volume to sample"},
    labels={"tooltip": "optional segmentation: lumen contour and area/diameter profile"},
    label={"min": 1, "max": 2**31 - 1, "tooltip": "the lumen's label value"},
    size={"min": 0.5, "max": 1000.0, "step": 1.0, "tooltip": "side of the square section, mm"},
    pixel_size={
        "min": 0.0,
        "max": 20.0,
        "step": 0.05,
        "tooltip": "section pixel size, mm (0: the volume's smallest voxel spacing)",
    },
    position={
        "widget_type": "FloatSlider",
        "min": 0.0,
        "max": 100.0,
        "step": 0.5,
        "tooltip": "arc length s of the section along the curve, mm (0 … curve length)",
    },
)
def make_cross_sections_widget(
    viewer: napari.Viewer,
    curve=None,
    volume: napari.layers.Image = None,
    labels: Optional[napari.layers.Labels] = None,  # noqa: UP045 - magicgui resolves it
    label: int = 1,
    size: float = 30.0,
    pixel_size: float = 0.0,
    position: float = 0.0,
):
    """Dock a cross-section panel of a curve (slider, ``[`` ``]`` keys, mouse over its CPR);
    returns its :class:`~..vessel.CrossSectionView` at once (docked when ready; ``.wait()``).

    Parameters
    ----------
    viewer : napari.Viewer
    curve : napari.layers.Points
    volume : napari.layers.Image
    labels : napari.layers.Labels, optional
    label : int
    size : float
        mm.
    pixel_size : float
        mm; 0 = the volume's voxel spacing.
    position : float
        Arc length of the first section, mm.
    """
    try:
        if curve is None or volume is None:
            raise ValueError("pick a curve (marker curve layer) and a volume (Image layer)")
        # the profile and first section are computed in a worker; the panel is docked
        # (and replaces the curve's old one) when they are ready
        new = vessel.add_cross_sections(
            viewer,
            curve,
            volume,
            size=size,
            pixel_size=pixel_size or None,
            labels_layer=labels,
            label=label,
            cpr=_live_cpr(viewer, curve, volume),
            position=float(position),
            asynchronous=True,
        )

        def replace_old(view):
            replaced = False
            for old in list(state_of(viewer).sections):  # one panel per curve
                if old.curve_layer is curve and old is not view:
                    old.close()
                    replaced = True
            if replaced:
                _arrange(viewer)

        # the docks are arranged once the panel is docked, before its canvas is shown (a
        # resize after its first draws would draw it again)
        new._on_docked.append(lambda view: arrange(viewer))
        new._on_ready.append(replace_old)
        return new
    except (TypeError, ValueError) as exc:
        _error(exc)
        return None


# ---- centerline from labels ----------------------------------------------------------
@magic_factory(
    call_button="Centerline from labels",
    widget_init=_attach_structure_box,
    labels={"tooltip": "the segmentation (Labels layer)"},
    label={"min": 1, "max": 2**31 - 1, "tooltip": "the vessel's label value"},
    points={
        "tooltip": "optional Points layer with exactly 2 points (start, end): the path "
        "between them; none: the longest path of the skeleton"
    },
    spacing={
        "min": 0.0,
        "max": 1000.0,
        "step": 0.5,
        "tooltip": "control-point spacing, mm (0: about 4 voxels)",
    },
)
def make_centerline_widget(
    viewer: napari.Viewer,
    labels: napari.layers.Labels = None,
    label: int = 1,
    points: Optional[napari.layers.Points] = None,  # noqa: UP045 - magicgui resolves it
    spacing: float = 0.0,
):
    """A new (editable) marker curve along the centerline of a label, computed in a
    thread worker (returns its :class:`~..vessel.CenterlineJob`; ``.wait()`` for scripts).

    Parameters
    ----------
    viewer : napari.Viewer
    labels : napari.layers.Labels
    label : int
    points : napari.layers.Points, optional
        Start and end (2 points).
    spacing : float
        mm; 0 = the default.
    """
    try:
        if labels is None:
            raise ValueError("pick a Labels layer")
        start = end = None
        if points is not None:
            from ..curves import world_points

            pts = world_points(points)
            if len(pts) != 2:
                raise ValueError(
                    f"points layer {points.name!r} has {len(pts)} point(s); place exactly 2 "
                    "(start and end) or pick no points layer for the longest path"
                )
            start, end = pts
        # computed in a worker; the curve is added when it is done (errors: a notification)
        return vessel.centerline_from_labels_layer(
            viewer, labels, int(label), start=start, end=end, spacing=spacing or None,
            asynchronous=True,
        )  # fmt: skip
    except (TypeError, ValueError) as exc:
        _error(exc)
        return None
