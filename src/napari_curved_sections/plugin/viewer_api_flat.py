"""Console API of the flat views: flatten a surface next to the 3D view, inspect, measure.

Examples
--------
On the demo (``napari-curved-sections``), in napari's console::

    from napari_curved_sections.plugin import viewer_api_flat as flat_api

    fv = flat_api.flatten_surface(viewer, "chest wall (Coons)", method="parallel")
    fv.result.distortion.mean                 # whole-surface mean D
    fv.render_now(focus=(0.4, 1.5))           # move the focus (exact render)
    fv.set_angle(30)                          # rotate N_p by φ = 30° in (u_1, u_2)
    fv.inspect(fv.anchor + fv.result.image.origin + 40)  # world, voxel, value, labels, D
    fv.layers["image"].metadata["napari_curved_sections"]  # the FlatViewMeta dict
    fv.measurements                           # rows of the measurement table
"""

from __future__ import annotations

from ..spec import FlattenSpec
from . import first_use
from ._qt.docks import arrange, settle_layout, when_closed
from ._qt.flat_canvas import FlatCanvas
from ._util import find_layer as _layer
from ._util import unwrap as _unwrap
from .flat import FlatViewController, flat_view_of, measure_layer
from .flat.channels import channel_source
from .state import state_of
from .surfaces import get_link

__all__ = [
    "close_flat_views",
    "flat_canvas",
    "flat_view_of",
    "flat_views",
    "flatten_surface",
    "measure_layer",
]


def flat_canvas(viewer, *, dock: bool = True):
    """The viewer's docked flat canvas (made and docked on the right on first use)."""
    viewer = _unwrap(viewer)
    state = state_of(viewer)
    if state.live_canvas is not None:
        if dock:  # made by an asynchronous flatten whose docking turn has not come yet
            _dock(viewer, state.canvas)
        return state.canvas
    canvas = FlatCanvas(viewer)
    state.canvas = canvas
    if dock:
        _dock(viewer, canvas)
    return canvas


def _dock(viewer, canvas, *, settle: bool = True) -> None:
    """Dock the flat canvas on the right (once) and lay it out: the first fit needs its
    size. ``settle=False``: not painted yet (its first paint builds the canvas's shaders
    and glyphs): the caller shows it on a later turn (``setUpdatesEnabled(True)``)."""
    if canvas._closed or getattr(canvas, "_docked", False):
        return
    canvas._docked = True
    if not settle:
        canvas.setUpdatesEnabled(False)
    viewer.window.add_dock_widget(canvas, name="Flat view", area="right")
    arrange(viewer)
    if settle:
        settle_layout()
    when_closed(viewer, close_flat_views)


def flat_views(viewer) -> list:
    """The live :class:`~.flat.FlatViewController` objects of ``viewer``."""
    return list(state_of(viewer).flat_views)


def flatten_surface(
    viewer,
    surface_layer,
    spec=None,
    *,
    preview_factor: float = 1.0,
    asynchronous: bool = False,
    channels=None,
    **fields,
) -> FlatViewController:
    """Flatten a textured surface into the docked flat canvas, linked to the 3D view.

    Parameters
    ----------
    viewer : napari.Viewer
    surface_layer : napari.layers.Surface or str
        A surface made by this plugin (``add_ruled_surface`` / ``add_coons_surface``).
    spec : FlattenSpec or dict, optional
        What to show; default parallel planes at the volume's smallest voxel spacing
        with the surface's interpolation.
    preview_factor : float
        Drag frames at this multiple of the pixel size.
    asynchronous : bool
        Render the first frame in a worker (the call returns at once).
    channels : sequence of napari.layers.Image or str, optional
        Other channels of the surface's volume (e.g. the layers napari made with
        ``channel_axis``: same shape, dtype and transform) to flatten with it, each drawn
        as its own flat layer with its colormap; the status bar lists every channel.
        A different list re-creates the flat view.
    **fields
        :class:`~napari_curved_sections.FlattenSpec` fields changed from ``spec``, by
        name: ``method``, ``focus``, ``normal``, ``phi``, ``reference``, ``dtheta``,
        ``pixel_size``, ``order``, ``thickness``, ``slab``, ``offset``, ``roi``,
        ``steps``.

    Returns
    -------
    FlatViewController
        ``.layers``, ``.result``, ``.render_now``, ``.request``, ``.set_angle``,
        ``.drag_to``, ``.apply_roi``, ``.measure``, ``.inspect``, ``.pick_ray``.

    Raises
    ------
    ValueError
        Not a linked surface, bad fields (named) — nothing is added then.
    """
    viewer = _unwrap(viewer)
    layer = _layer(viewer, surface_layer)
    link = get_link(layer)
    if spec is None:
        source = state_of(viewer).volume_source(link.volume_layer)
        spec = FlattenSpec(
            pixel_size=float(source.voxel_size), order=int(link.params.get("order", 1))
        )
    spec = FlattenSpec.validated(spec)
    if fields:
        spec = spec.replace(**fields)
    channels = [_layer(viewer, c) for c in (channels or ())]
    if channels:
        channel_source(link.volume_layer, channels, stack=False)  # nothing added if bad
    # asynchronous: the canvas is made now, docked on the next event-loop turn
    new_canvas = state_of(viewer).live_canvas is None
    canvas = flat_canvas(viewer, dock=not asynchronous)
    # first use: the render loads the kernels the warm-up process compiled; an
    # asynchronous one waits for them in its worker, a synchronous one here
    src = state_of(viewer).volume_source(link.volume_layer)
    # the stacked channels are one volume of 1 + len(channels) channels
    stages = src.warm_stages(
        "flatten", method=spec.method, channels=1 + len(channels) if channels else None
    )
    if not asynchronous:
        first_use.ensure(stages)
    for old in flat_views(viewer):
        if old.surface_layer is layer:  # re-flatten in place: same layers, new spec
            same = [id(c) for c in old.channel_layers] == [id(c) for c in channels]
            if spec.method == "ruled" or old.spec.method == "ruled" or not same:
                _close(viewer, old)
                continue
            old.view.preview_factor = preview_factor
            for ly in old.layers.values():
                ly.visible = True
            canvas.show_controller(old)
            if asynchronous:
                old.request(False, spec=spec)
            else:
                old.render_now(False, spec=spec)
            return old
        for ly in old.layers.values():  # one flat view on screen at a time
            ly.visible = False
    ctl = FlatViewController(
        viewer,
        layer,
        canvas.flat_viewer,
        spec=spec,
        preview_factor=preview_factor,
        channels=channels,
    )
    canvas.show_controller(ctl)
    if asynchronous:
        # one event-loop turn each: dock (and paint) the new canvas, then start the render
        # (its worker would share the CPU with that first paint); the layers of its result
        # are added a turn each too (FlatViewController._apply)
        if new_canvas:
            ctl.turns.add(lambda: _dock(viewer, canvas, settle=False))  # its layers fit later
            ctl.turns.add(lambda: canvas.setUpdatesEnabled(True))  # its first paint
        ctl.turns.add(lambda: ctl.request(False))
    else:
        ctl.render_now(False)
    return ctl


def close_flat_views(viewer) -> None:
    """Close every flat view of ``viewer`` and its flat canvas."""
    viewer = _unwrap(viewer)
    for ctl in flat_views(viewer):
        _close(viewer, ctl, remove_layers=False)  # the canvas clears them in one batch
    state = state_of(viewer)
    canvas, state.canvas = state.canvas, None
    if canvas is not None:
        canvas.close_canvas()


def _close(viewer, ctl, *, remove_layers: bool = True) -> None:
    ctl.wait(10.0)
    ctl.close(remove_layers=remove_layers)  # it leaves the viewer's state
