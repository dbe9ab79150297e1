"""npe2 ``sample_data`` commands: the phantom's volume at once, its other layers after it.

The tuples come from :mod:`napari_curved_sections.sample_data` (no napari there). napari
adds every tuple a sample command returns in one go, which froze the window for seconds
(issue 23), so a command returns the volume only and its other layers (labels, per curve
the spline display and the points) are added one per event-loop turn (napari's own
``_add_layer_from_data``, with the sample as their source). On an empty numba cache napari
would compile its Shapes kernels on the UI thread for the first spline display (about
30 s), so then the curves (display and points, in that order: the curve manager adopts the
display instead of drawing its own) wait until the warm-up's ``napari-shapes`` stage is
cached. A script that reads those layers right after ``viewer.open_sample`` calls
:func:`wait_for_sample` first.

Opening a sample also makes the viewer's plugin state (:func:`meet_current_viewer`), so a
layer the user adds next takes the sample's unit (mm) instead of napari's pixel
(:mod:`.layer_units`), and the first-use warm-up starts with the sample's volume kind.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import weakref

from ..sample_data import _contrib

__all__ = [
    "SampleLoad",
    "colour_phantom",
    "large_phantom",
    "meet_current_viewer",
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

    Parameters
    ----------
    viewer : napari.Viewer or None
        The viewer the sample is opened into (napari's current viewer; the one holding
        the returned volume layer wins, see :attr:`viewer`).
    volume : array
        The data of the volume layer the command returned.
    rest : list of tuple
        The other LayerDataTuples, in layer-list order.
    sample : tuple of str or None
        ``(plugin, sample)``: the added layers' ``source.sample``.
    cold : bool
        The ``napari-shapes`` warm-up stage is not cached: the curves (Shapes displays and
        their Points) wait for it.

    Attributes
    ----------
    layers : list
        The layers added so far (the volume layer not included).
    """

    def __init__(self, viewer, volume, rest, sample=None, *, cold=False):
        self._viewer = None if viewer is None else weakref.ref(viewer)
        self._volume = volume
        self._queue = list(rest)
        self.sample = sample
        self.cold = cold
        self.layers: list = []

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
        return not self._queue

    def pending(self) -> list[str]:
        """The names of the layers still to be added."""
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
        if not self._queue or self._waits() or _PRELOAD.is_alive():
            return False
        viewer = self.viewer
        if viewer is None:  # the viewer (or the sample's volume) is gone
            self._queue.clear()
            return False
        self._add(viewer, self._queue.pop(0))
        return True

    def flush(self) -> list:
        """Add every remaining layer now, waiting (blocking, no event processing) for the
        Shapes stage first if the curves wait for it; returns :attr:`layers`."""
        if _PRELOAD.is_alive():
            _PRELOAD.join()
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
    """Add ``load``'s layers, one per event-loop turn (polling while curves wait)."""
    from qtpy.QtCore import QTimer

    if load not in _LOADS:
        return  # flushed by wait_for_sample
    if load.done:
        _LOADS.remove(load)
        return
    added = load.step()
    if load.done:
        _LOADS.remove(load)
        return
    delay = 0 if added else 20 if _PRELOAD.is_alive() else _POLL_MS
    QTimer.singleShot(delay, lambda: _drive(load))


def _preload() -> None:
    """Import what napari imports on the first layer with features (pandas, about 0.7 s on
    the UI thread), in a thread while the volume's first slice is drawn."""
    import pandas  # noqa: F401


_PRELOAD = threading.Thread(target=_preload, name="sample-preload", daemon=True)


def _open(tuples: list, key: str) -> list:
    """The command's answer: the volume tuple; the rest goes to a :class:`SampleLoad`."""
    from napari.layers._source import current_source

    from . import first_use
    from .warmup import NAPARI_SHAPES

    viewer = meet_current_viewer()
    from .. import _warmup

    cold = bool(_warmup.missing([NAPARI_SHAPES])) and not first_use._state.get("disabled")
    if cold:  # the warm-up starts now with this volume's kind, the Shapes stage first
        first_use.start_warmup(viewer, keys=[key])
        cold = not first_use.request([NAPARI_SHAPES])
    if viewer is None:  # no viewer to add the rest to later: napari adds everything now
        return tuples
    head, rest = tuples[0], tuples[1:]
    load = SampleLoad(viewer, head[0], rest, current_source().sample, cold=cold)
    _LOADS.append(load)
    if "pandas" not in sys.modules and not _PRELOAD.is_alive():
        with contextlib.suppress(RuntimeError):  # started once
            _PRELOAD.start()
    from qtpy.QtCore import QTimer

    QTimer.singleShot(0, lambda: _drive(load))
    return [head]


def _loads_of(viewer) -> list:
    from ._util import unwrap

    viewer = unwrap(viewer)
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


def small_phantom() -> list[tuple]:
    """The small phantom (see :func:`..sample_data._contrib.small_phantom`): the CT now,
    its other layers after it (:func:`wait_for_sample`)."""
    return _open(_contrib.small_phantom(), "int16")


def large_phantom() -> list[tuple]:
    """The large phantom (see :func:`..sample_data._contrib.large_phantom`): the CT now,
    its other layers after it (:func:`wait_for_sample`)."""
    return _open(_contrib.large_phantom(), "int16")


def colour_phantom() -> list[tuple]:
    """The colour phantom (see :func:`..sample_data._contrib.colour_phantom`): the RGB
    volume now, its other layers after it (:func:`wait_for_sample`)."""
    return _open(_contrib.colour_phantom(), "uint8x3")
