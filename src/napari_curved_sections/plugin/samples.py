"""npe2 ``sample_data`` commands: the phantom's volume at once, its other layers after it.

The tuples come from :mod:`napari_curved_sections.sample_data` (no napari there). napari
adds every tuple a sample command returns in one go, which froze the window for seconds
(issue 23), so a command returns the volume only (:class:`SampleLoad` does the rest): a
worker thread imports what the next layers need and makes the curves' tuples, then the
plugin meets the viewer (its state, so a layer the user adds next takes the sample's unit,
mm, instead of napari's pixel, :mod:`.layer_units`; and the first-use warm-up, the
sample's volume kind first) and the other layers (labels, per curve the spline display and
the points) are added one per event-loop turn (napari's own ``_add_layer_from_data``, with
the sample as their source). On an empty numba cache napari would compile its Shapes
kernels on the UI thread for the first spline display (about 30 s), so then the curves
(display and points, in that order: the curve manager adopts the display instead of
drawing its own) wait until the warm-up's ``napari-shapes`` stage is cached. A script
that reads those layers right after ``viewer.open_sample`` calls :func:`wait_for_sample`
first; a console call naming one of them waits by itself.
"""

from __future__ import annotations

import threading
import weakref

from ..sample_data import _contrib

__all__ = [
    "SampleLoad",
    "colour_phantom",
    "large_phantom",
    "meet_current_viewer",
    "sample_layer_data",
    "sample_pending",
    "small_phantom",
    "wait_for_sample",
]

#: milliseconds between two checks of the warm-up while curves wait for its Shapes stage
_POLL_MS = 250
_LOADS: list = []  # the SampleLoads with layers still to add


def meet_current_viewer():
    """Make the plugin state of the viewer napari is opening data into (if any); returns
    that viewer (or None)."""
    import napari

    from .state import state_of

    viewer = napari.current_viewer()
    if viewer is not None:
        state_of(viewer)
    return viewer


class SampleLoad:
    """The layers of one opened sample still to be added, one per event-loop turn.

    A worker thread first imports what the next layers need (the plugin's state and
    geometry, scipy; pandas, which napari's features table imports: seconds on the UI
    thread) and makes the curves' tuples; then, on the UI thread, the plugin meets the
    viewer (:func:`~.state.state_of`) and the layers come one per turn.

    Parameters
    ----------
    viewer : napari.Viewer or None
        The viewer the sample is opened into (napari's current viewer; the one holding
        the returned volume layer wins, see :attr:`viewer`).
    volume : array
        The data of the volume layer the command returned.
    rest : list of tuple
        The other LayerDataTuples, in layer-list order.
    more : callable, optional
        Makes further tuples (the curves'), in the worker thread; they follow ``rest``.
    sample : tuple of str or None
        ``(plugin, sample)``: the added layers' ``source.sample``.
    key : str
        The volume's kind (:func:`~napari_curved_sections._warmup.volume_key`).

    Attributes
    ----------
    cold : bool
        The ``napari-shapes`` warm-up stage is not cached: the curves (Shapes displays and
        their Points) wait for it.
    layers : list
        The layers added so far (the volume layer not included).
    """

    def __init__(self, viewer, volume, rest, more=None, sample=None, *, key="float32"):
        self._viewer = None if viewer is None else weakref.ref(viewer)
        self._volume = volume
        self._queue = list(rest)
        self._more = more
        self._key = key
        self._error = None
        self._begun = False
        self.sample = sample
        self.cold = False
        self.layers: list = []
        self._prepared = threading.Event()  # set once the next layers are prepared
        self._prep = threading.Thread(target=self._prepare, name="sample-load", daemon=True)

    def start(self) -> None:
        """Start the worker thread (once), after napari added the volume: started in the
        command, its imports would hold the GIL while napari makes the volume's layer."""
        if self._prep.ident is None and not self._prepared.is_set():
            self._prep.start()

    def _prepare(self) -> None:
        """Worker thread: the imports the next layers need, then the curves' tuples."""
        try:
            import pandas  # noqa: F401 - napari's features table (labels, points)

            from . import first_use, state  # noqa: F401 - sampling, geometry, scipy

            if self._more is not None:
                self._queue.extend(self._more())
        except Exception as exc:  # reported on the UI thread
            self._error = exc
        finally:
            self._prepared.set()

    def _begin(self) -> None:
        """UI thread, once the worker is done: meet the viewer, ask for the Shapes stage."""
        if self._begun:
            return
        self._begun = True
        if self._error is not None:
            from .feedback import notify

            notify("error", f"the sample's curves could not be made: {self._error}")
        viewer = self.viewer
        if viewer is None:
            return
        from .. import _warmup
        from . import first_use
        from .state import state_of
        from .warmup import NAPARI_SHAPES

        state_of(viewer)  # layers the user adds next take the sample's unit; the warm-up
        if _warmup.missing([NAPARI_SHAPES]) and not first_use._state.get("disabled"):
            # an empty cache: the warm-up starts with this volume's kind, the Shapes first
            first_use.start_warmup(viewer, keys=[self._key])
            self.cold = not first_use.request([NAPARI_SHAPES])

    @property
    def viewer(self):
        """The viewer holding the sample's volume layer (None when it is gone)."""
        for viewer in _viewers(None if self._viewer is None else self._viewer()):
            if any(_holds(ly, self._volume) for ly in viewer.layers):
                return viewer
        return None

    @property
    def done(self) -> bool:
        """True once every layer was added (or the viewer is gone)."""
        return self._begun and not self._queue

    @property
    def preparing(self) -> bool:
        """True until the worker thread prepared the next layers."""
        return not self._prepared.is_set()

    def pending(self) -> list[str]:
        """The names of the layers still to be added (known so far)."""
        return [t[1].get("name", "") for t in self._queue]

    def _waits(self) -> bool:
        """True while the next layer is a curve that waits for the Shapes stage."""
        if not self.cold or not self._queue or self._queue[0][2] not in ("shapes", "points"):
            return False
        from .. import _warmup
        from .warmup import NAPARI_SHAPES

        if not _warmup.missing([NAPARI_SHAPES]) or not _warmup.running():
            self.cold = False  # cached, or the warm-up is gone: napari compiles (no loss)
        return self.cold

    def step(self) -> bool:
        """Add the next layer if it may come now; True if one was added."""
        if self.preparing:
            return False
        self._begin()
        if not self._queue or self._waits():
            return False
        viewer = self.viewer
        if viewer is None:  # the viewer (or the sample's volume) is gone
            self._queue.clear()
            return False
        self._add(viewer, self._queue.pop(0))
        return True

    def flush(self) -> list:
        """Add every remaining layer now, waiting (blocking, no event processing) for the
        worker and, if the curves wait for it, the Shapes stage; returns :attr:`layers`."""
        if self._prep.ident is None:
            self._prepare()  # here, at once (the thread is never started then)
        self._prepared.wait()
        self._begin()
        if self.cold and self._queue:
            from .. import _warmup
            from .warmup import NAPARI_SHAPES

            _warmup.wait([NAPARI_SHAPES])
            self.cold = False
        while self.step():
            pass
        return self.layers

    def _add(self, viewer, item) -> None:
        from napari.layers._source import layer_source

        from .feedback import notify

        data, kwargs, kind = item
        try:
            with layer_source(sample=self.sample):
                self.layers.extend(viewer._add_layer_from_data(data, dict(kwargs), kind))
        except Exception as exc:  # one bad layer must not lose the others
            notify("error", f"sample layer {kwargs.get('name', kind)!r} was not added: {exc}")


def _holds(layer, volume) -> bool:
    """True if ``layer`` was made from ``volume`` (an array, or a pyramid's list)."""
    data = layer.data
    if data is volume:
        return True
    if isinstance(volume, list) and getattr(layer, "multiscale", False):
        return len(data) == len(volume) and data[0] is volume[0]
    return False


def _viewers(first):
    import napari

    seen = [] if first is None else [first]
    seen += [v for v in list(napari.Viewer._instances) if v is not first]
    return seen


def _drive(load: SampleLoad) -> None:
    """Add ``load``'s layers, one per event-loop turn (polling while it prepares or its
    curves wait for the warm-up)."""
    from ._qt.events import call_soon

    if load not in _LOADS:
        return  # flushed by wait_for_sample
    load.start()
    added = load.step()
    if load.done:
        _LOADS.remove(load)
        return
    delay = 0 if added else 20 if load.preparing else _POLL_MS
    call_soon(lambda: _drive(load), delay)


def _open(tuples: list, key: str) -> list:
    """The command's answer: the volume tuple; the rest (the curves made in a thread)
    goes to a :class:`SampleLoad`."""
    import napari
    from napari.layers._source import current_source

    from ..sample_data.phantom import example_curves
    from .layer_units import follow_scene_units

    viewer = napari.current_viewer()
    if viewer is not None:  # a layer the user adds at once takes the sample's unit (mm)
        follow_scene_units(viewer)
    more = lambda: _contrib.curve_layer_data(example_curves())  # noqa: E731
    if viewer is None:  # no viewer to add the rest to later: napari adds everything now
        return tuples + more()
    head, rest = tuples[0], tuples[1:]
    load = SampleLoad(viewer, head[0], rest, more, current_source().sample, key=key)
    _LOADS.append(load)
    from ._qt.events import call_soon

    call_soon(lambda: _drive(load))
    return [head]


def _loads_of(viewer) -> list:
    viewer = getattr(viewer, "__wrapped__", viewer)  # _util.unwrap; _util imports this module
    return [ld for ld in list(_LOADS) if ld.viewer is viewer]


def sample_pending(viewer) -> bool:
    """True while layers of a sample opened into ``viewer`` are still to be added."""
    return any(not ld.done for ld in _loads_of(viewer))


def wait_for_sample(viewer) -> list:
    """Add every layer still to come of the samples opened into ``viewer`` now.

    For scripts and tests that read a sample's curves or labels right after
    ``viewer.open_sample(...)``; on an empty numba cache it first waits (blocking, like a
    synchronous console call) for the warm-up's ``napari-shapes`` stage.

    Returns
    -------
    list of napari.layers.Layer
        The layers added by the samples' loads (the volume layers not included).
    """
    out = []
    for load in _loads_of(viewer):
        out += load.flush()
        if load in _LOADS:
            _LOADS.remove(load)
    return out


def sample_layer_data(key: str, *, curves: bool = True) -> list[tuple]:
    """The LayerDataTuples of sample ``key`` (its ``napari.yaml`` key), all at once.

    Raises
    ------
    KeyError
        No sample of that key.
    """
    makers = {
        "phantom_small": _contrib.small_phantom,
        "phantom_large": _contrib.large_phantom,
        "phantom_colour": _contrib.colour_phantom,
    }
    return makers[key](curves=curves)


def small_phantom() -> list[tuple]:
    """The small phantom (see :func:`..sample_data._contrib.small_phantom`): the CT now,
    its other layers after it (:func:`wait_for_sample`)."""
    return _open(_contrib.small_phantom(curves=False), "int16")


def large_phantom() -> list[tuple]:
    """The large phantom (see :func:`..sample_data._contrib.large_phantom`): the CT now,
    its other layers after it (:func:`wait_for_sample`)."""
    return _open(_contrib.large_phantom(curves=False), "int16")


def colour_phantom() -> list[tuple]:
    """The colour phantom (see :func:`..sample_data._contrib.colour_phantom`): the RGB
    volume now, its other layers after it (:func:`wait_for_sample`)."""
    return _open(_contrib.colour_phantom(curves=False), "uint8x3")
