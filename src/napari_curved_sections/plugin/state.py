"""The plugin's state of one napari viewer: :class:`ViewerState`, found by :func:`state_of`.

Everything the plugin keeps about a viewer lives in its one ``ViewerState``: the curve
manager, the live surface links, the flat views, straightened CPRs and cross-sections, the
docked flat canvas, the panel and the in-memory copies of lazy volumes. The console API
(:mod:`.viewer_api`, :mod:`.viewer_api_flat`, :mod:`.vessel`) is a set of thin functions
over it; the widgets and views read it instead of each other's private names.

It imports only :mod:`._util`, :mod:`.layer_units` and :mod:`.volume` (and
:mod:`.first_use` when a state is made), so every other module may import it. Making a
viewer's state also makes the viewer's new layers take the scene's unit
(:func:`~.layer_units.follow_scene_units`) and starts the first-use warm-up
(:func:`~.first_use.meet`): every way the plugin meets a viewer (a sample, the scan
reader, the panel, a console call) goes through :func:`state_of`.
"""

from __future__ import annotations

import weakref

from ._util import unwrap
from .layer_units import follow_scene_units
from .volume import ArrayCache, VolumeSource

__all__ = ["ViewerState", "state_of", "states"]

# the one registry: viewer -> its state (a closed viewer's state goes with it)
_STATES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class ViewerState:
    """What the plugin keeps about one viewer.

    Attributes
    ----------
    curves : CurveManager or None
        The marker-curve manager (made by :func:`.viewer_api.curve_manager` on first use).
    links : dict
        Surface layer ``unique_id`` -> live :class:`~.surfaces.SurfaceLink`.
    flat_views : list of FlatViewController
        Live flat views, oldest first.
    cprs : list of CPRView
        Live straightened CPRs, oldest first.
    sections : list of CrossSectionView
        Live cross-section panels, oldest first.
    canvas : FlatCanvas or None
        The docked flat canvas (flat views and CPRs draw into it).
    panel : QWidget or None
        The "Curved Sections" panel, once opened.
    reopening : list of Session
        Sessions File ▸ Open added with curves still to come (one per event-loop turn).
    """

    def __init__(self, viewer):
        self._viewer = weakref.ref(viewer)
        self.curves = None
        self.links: dict = {}
        self.flat_views: list = []
        self.cprs: list = []
        self.sections: list = []
        self.canvas = None
        self.panel = None
        self.reopening: list = []
        self._arrays: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    @property
    def viewer(self):
        """The viewer (None once it is gone)."""
        return self._viewer()

    @property
    def live_canvas(self):
        """The docked flat canvas, None if there is none or it was closed."""
        canvas = self.canvas
        return None if canvas is None or canvas._closed else canvas

    def views(self) -> list:
        """Every live linked view (flat views, CPRs, cross-sections), oldest first per kind."""
        live = [*self.flat_views, *self.cprs, *self.sections]
        return [v for v in live if not getattr(v, "closed", False)]

    def array_cache(self, layer) -> ArrayCache:
        """The :class:`ArrayCache` of an Image layer of this viewer."""
        cache = self._arrays.get(layer)
        if cache is None:
            cache = self._arrays[layer] = ArrayCache()
        return cache

    def volume_source(self, layer):
        """:meth:`VolumeSource.from_layer <.volume.VolumeSource.from_layer>` sharing this
        viewer's in-memory copy of the layer's lazy volume."""
        return VolumeSource.from_layer(layer, cache=self.array_cache(layer))


def state_of(viewer) -> ViewerState:
    """The :class:`ViewerState` of ``viewer`` (made on first use)."""
    viewer = unwrap(viewer)
    state = _STATES.get(viewer)
    if state is None:
        state = _STATES[viewer] = ViewerState(viewer)
        if hasattr(viewer, "layers"):
            follow_scene_units(viewer)
            from .first_use import meet

            meet(viewer)
    return state


def states() -> list:
    """The states of every live viewer."""
    return [s for s in list(_STATES.values()) if s.viewer is not None]
