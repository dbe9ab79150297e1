"""Docked magicgui widgets (npe2 ``widgets`` contributions, Plugins menu).

Annotations are real objects (no postponed evaluation) so magicgui can resolve them. The
curve and path pickers are plain combo boxes with their own choices (only marker curves;
only user Shapes layers): napari's registered choices for layer types would override them.

Each handler reads its values, calls one function of
:mod:`napari_curved_sections.plugin.viewer_api` (the console API — everything here is one
call there) and lets the viewer show the layers; bad input becomes an error notification
and nothing on screen changes. The surface widgets build the first texture in a worker
thread (``asynchronous=True``) and, once a surface exists, moving θ / width / resolution /
interpolation updates the live surfaces of the selected curve (or curve list) and volume.
"""

from enum import Enum

import napari
from magicgui import magic_factory

from .. import viewer_api
from ..curves import curve_label
from ..feedback import follow_build
from ..metadata import role_of

__all__ = [
    "Interpolation",
    "make_coons_widget",
    "make_curve_from_shape_widget",
    "make_marker_curve_widget",
    "make_ruled_widget",
]


class Interpolation(Enum):
    """Texture interpolation (the ``order`` of the core ``sample``)."""

    nearest = 0
    linear = 1


def _error(exc: Exception) -> None:
    from ..feedback import notify

    notify("error", exc)  # a short first line: a collapsed toast shows it whole


def _live_links(viewer, kind, curves, volume):
    """Live links of ``kind`` built on exactly these curve layers and this volume."""
    if viewer is None or volume is None or any(c is None for c in curves):
        return []
    return [
        lk
        for lk in viewer_api.links(viewer)
        if lk.kind == kind
        and lk.volume_layer is volume
        and len(lk.curve_layers) == len(curves)
        and all(a is b for a, b in zip(lk.curve_layers, curves, strict=True))
    ]


def _curve_choices(widget) -> list:
    """Choices of a curve combo box: the viewer's marker-curve layers, labelled with length."""
    viewer = _find_viewer(widget)
    layers = [] if viewer is None else viewer_api.marker_curve_layers(viewer)
    if viewer is not None and not getattr(widget, "_follows_curves", False):
        _relabel_on_edits(viewer, widget)
    return [(curve_label(ly), ly) for ly in layers]


def _relabel_on_edits(viewer, combo) -> None:
    """Re-read a curve combo's choices (their lengths) after every curve edit."""
    import weakref

    ref = weakref.ref(combo)

    def relabel(_layer) -> None:
        live = ref()
        try:
            if live is not None:
                live.reset_choices()
                return
        except RuntimeError:  # its Qt widget was deleted
            pass
        viewer_api.curve_manager(viewer).disconnect(relabel)

    combo._follows_curves = True
    from ..state import state_of
    from .events import call_soon

    state = state_of(viewer)
    if state.curves is not None:  # the manager is there: follow it now (nothing to add)
        state.curves.connect(relabel)
        return
    # on a later event-loop turn: making the manager adds a layer (the slice crossings),
    # which should not lengthen the stall of making the form (issue 23); while the panel
    # docks, in its queue (after the window's layout). An edit made before then is read
    # at once when it connects

    def follow() -> None:
        viewer_api.curve_manager(viewer).connect(relabel)
        relabel(None)

    turns = getattr(state.panel, "turns", None)
    if turns is not None and turns.pending:
        turns.add(follow)
    else:
        call_soon(follow)


def _shapes_choices(widget) -> list:
    """Shapes layers a path can come from (not the plugin's own spline displays)."""
    viewer = _find_viewer(widget)
    if viewer is None:
        return []
    return [ly for ly in viewer.layers if type(ly).__name__ == "Shapes" and role_of(ly) is None]


# ---- marker curves -------------------------------------------------------------------
@magic_factory(
    call_button="New marker curve",
    size={"min": 0.1, "max": 100.0, "step": 0.5},
)
def make_marker_curve_widget(
    viewer: napari.Viewer,
    name: str = "curve",
    color: str = "yellow",
    size: float = 3.0,
) -> None:
    """Add an empty marker-curve layer in add mode: click its points on slices.

    Parameters
    ----------
    viewer : napari.Viewer
    name : str
        Layer name.
    color : str
        Colour of the points and of the spline.
    size : float
        Point size in world units.
    """
    try:
        viewer_api.add_marker_curve(viewer, None, name=name, color=color, size=size)
    except ValueError as exc:
        _error(exc)


@magic_factory(
    call_button="Make curve from path",
    shapes={"widget_type": "ComboBox", "choices": _shapes_choices},
)
def make_curve_from_shape_widget(
    viewer: napari.Viewer,
    shapes=None,
    name: str = "",
    color: str = "cyan",
) -> None:
    """Turn the last path/polyline drawn on a slice into a marker curve.

    Parameters
    ----------
    viewer : napari.Viewer
    shapes : napari.layers.Shapes
        The Shapes layer holding the path (its last shape is used).
    name : str
        Curve name (empty: ``"<shapes> path"``).
    color : str
    """
    try:
        if shapes is None:
            raise ValueError("no Shapes layer: draw a path on a slice first")
        viewer_api.marker_curve_from_shape(viewer, shapes, -1, name=name or None, color=color)
    except ValueError as exc:
        _error(exc)


# ---- ruled surface -------------------------------------------------------------------
def _ruled_init(widget) -> None:
    def update(*_):
        viewer = _find_viewer(widget)
        links = _live_links(viewer, "ruled", [widget["curve"].value], widget["volume"].value)
        for link in links:
            try:
                link.set_params(
                    width=float(widget["width"].value),
                    theta=float(widget["theta"].value),
                    resolution=float(widget["resolution"].value),
                    order=widget["interpolation"].value.value,
                )
            except ValueError as exc:
                _error(exc)

    for name in ("width", "theta", "resolution", "interpolation"):
        widget[name].changed.connect(update)


def _find_viewer(widget):
    # the Curved Sections panel knows its viewer before it is docked
    parent = widget.native
    while parent is not None:
        viewer = getattr(parent, "_napari_viewer", None)
        if viewer is not None:
            return viewer
        parent = parent.parent()
    try:
        from napari.utils._magicgui import find_viewer_ancestor

        return find_viewer_ancestor(widget.native)
    except Exception:  # pragma: no cover - napari internals moved
        return None


@magic_factory(
    call_button="Build ruled surface",
    widget_init=_ruled_init,
    curve={"widget_type": "ComboBox", "choices": _curve_choices},
    width={"min": 0.1, "max": 2000.0, "step": 1.0},
    theta={"widget_type": "FloatSlider", "min": 0.0, "max": 180.0, "step": 1.0},
    resolution={"min": 0.1, "max": 4.0, "step": 0.1},
)
def make_ruled_widget(
    viewer: napari.Viewer,
    curve=None,
    volume: napari.layers.Image = None,
    width: float = 40.0,
    theta: float = 0.0,
    resolution: float = 1.0,
    interpolation: Interpolation = Interpolation.linear,
) -> None:
    """Build a textured ruled surface (curved planar reformation) along a marker curve.

    Parameters
    ----------
    viewer : napari.Viewer
    curve : napari.layers.Points
        The directrix (≥ 2 points).
    volume : napari.layers.Image
        The 3D volume to texture from.
    width : float
        Extent along the ruling, world units.
    theta : float
        Ruling rotation in degrees from the PCA default (0–180).
    resolution : float
        Vertices per voxel (1 = the volume's resolution).
    interpolation : Interpolation
    """
    try:
        if curve is None or volume is None:
            raise ValueError("pick a curve (Points) layer and a volume (Image) layer")
        link = viewer_api.add_ruled_surface(
            viewer,
            curve,
            volume,
            width=width,
            theta=theta,
            resolution=resolution,
            order=interpolation.value,
            asynchronous=True,
        )
    except ValueError as exc:
        _error(exc)
        return
    follow_build(viewer, link, f"building the ruled surface along {curve.name}…")


# ---- Coons surface -------------------------------------------------------------------
def _coons_init(widget) -> None:
    def update(*_):
        viewer = _find_viewer(widget)
        curves = list(widget.curves.value)
        for link in _live_links(viewer, "coons", curves, widget.volume.value):
            link.set_params(
                resolution=float(widget.resolution.value),
                order=widget.interpolation.value.value,
            )

    for name in ("resolution", "interpolation"):
        widget[name].changed.connect(update)


@magic_factory(
    call_button="Build Coons surface",
    widget_init=_coons_init,
    result_widget=True,
    curves={"layout": "vertical", "options": {"choices": _curve_choices}},
    resolution={"min": 0.1, "max": 4.0, "step": 0.1},
)
def make_coons_widget(
    viewer: napari.Viewer,
    curves: list[napari.layers.Points],
    volume: napari.layers.Image = None,
    resolution: float = 1.0,
    interpolation: Interpolation = Interpolation.linear,
    reverse_order: bool = False,
) -> str:
    """Build a textured Coons surface through an ordered list of marker curves.

    Parameters
    ----------
    viewer : napari.Viewer
    curves : list of napari.layers.Points
        Boundary curves in order across the surface (``+`` adds a row; each row picks a
        layer, so the rows are the order).
    volume : napari.layers.Image
    resolution : float
        Vertices per voxel.
    interpolation : Interpolation
    reverse_order : bool
        Use the rows bottom to top.

    Returns
    -------
    str
        The report shown under the button: patches and the curves auto-orientation
        reversed.
    """
    try:
        layers = list(curves)[::-1] if reverse_order else list(curves)
        if volume is None:
            raise ValueError("pick a volume (Image) layer")
        if any(c is None for c in layers):
            raise ValueError("every row must name a curve (Points) layer")
        link = viewer_api.add_coons_surface(
            viewer,
            layers,
            volume,
            resolution=resolution,
            order=interpolation.value,
            asynchronous=True,
        )
    except ValueError as exc:
        _error(exc)
        return f"error: {exc}"
    follow_build(viewer, link, f"building the Coons surface through {len(layers)} curves…")
    surf = link.result.surface
    flipped = [layers[i].name for i in range(len(layers)) if surf.reversed[i]]
    report = f"{surf.n_patches} patch(es); " + (
        f"auto-orientation reversed {', '.join(flipped)}" if flipped else "no curve reversed"
    )
    from ..feedback import notify

    notify("info", f"{link.layer.name}: {report}")
    return report
