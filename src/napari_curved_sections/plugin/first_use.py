"""First use on a fresh install: compile the kernels in a background process, not the UI.

The first time the plugin meets a viewer (:func:`meet`, from
:func:`~.state.state_of`: a sample, the scan reader, the panel, a console call), it starts
:func:`napari_curved_sections._warmup.start` (one ``python -m
napari_curved_sections.plugin.warmup`` process, the dtypes on screen first) with a napari
progress bar (stage and percent). A job asks for the stages it needs
(:func:`request`, UI thread: they jump the queue) and waits for them in its worker thread
(:class:`~.worker.SingleWorker`); a synchronous script call waits in :func:`ensure`.
Nothing waits on the UI thread while processing events.
"""

from __future__ import annotations

import weakref

from .. import _warmup
from . import warmup as _register_napari_stages  # noqa: F401 - the napari-shapes stage

__all__ = ["ensure", "layer_key", "meet", "request", "start_warmup"]

_POLL_MS = 250
_state: dict = {}


def layer_key(layer) -> str | None:
    """The warm-up :func:`~napari_curved_sections._warmup.volume_key` of an Image layer."""
    try:
        data = layer.data[0] if layer.multiscale else layer.data
        channels = int(data.shape[-1]) if layer.rgb else None
        return _warmup.volume_key(data.dtype, channels)
    except (AttributeError, TypeError, IndexError):
        return None


def meet(viewer) -> None:
    """The plugin met ``viewer`` (its state was just made): start the warm-up on the next
    event-loop turn, once the layers napari is adding (a sample's, a scan's) are in the
    viewer, so their volumes' dtypes are compiled first."""
    if _state.get("started") or _state.get("disabled"):
        return
    from ._qt.events import call_soon, have_event_loop

    if not have_event_loop():  # a plain script: start now
        start_warmup(viewer)
        return
    ref = weakref.ref(viewer)
    call_soon(lambda: start_warmup(ref()))


def start_warmup(viewer=None, keys=()) -> bool:
    """Start the warm-up once (the volume kinds ``keys``, then those of ``viewer``'s
    volumes, first); True if it is running."""
    if _state.get("started") or _state.get("disabled"):
        return _warmup.running()
    _state["started"] = True
    keys = list(keys)
    if viewer is not None:
        for ly in getattr(viewer, "layers", ()):
            if type(ly).__name__ == "Image" and (key := layer_key(ly)) is not None:
                keys.append(key)
    if _warmup.start(list(dict.fromkeys(keys))) is None:
        return False
    _show_progress()
    return True


def request(stages) -> bool:
    """Ask the warm-up for ``stages`` (UI thread); True when they are cached already.

    Called before every background job: stages once found cached are remembered, so
    later jobs cost no file check.
    """
    if _state.get("disabled"):
        return True
    cached = _state.setdefault("cached", set())
    if cached.issuperset(stages):
        return True
    _state["started"] = True
    if _warmup.need(stages):
        cached.update(stages)
        return True
    _show_progress()
    return False


def ensure(stages) -> None:
    """Ask for ``stages`` and block until they are cached: for synchronous (script) calls
    only, which block their caller anyway; widgets run their jobs in workers instead."""
    if not request(stages):
        _warmup.wait(stages)


def _show_progress() -> None:
    """One napari progress bar (stage, percent) while the warm-up process runs, updated
    from a Qt timer that reads one small file."""
    if _state.get("timer") is not None or not _warmup.running():
        return
    from napari.utils import progress

    from ._qt.events import repeating_timer

    bar = progress(total=100, desc="compiling kernels for first use (background process)")

    def poll():
        if not _warmup.running():
            timer.stop()
            bar.close()
            _state.pop("timer", None)
        elif (now := _warmup.current()) is not None and now != _state.get("shown"):
            _state["shown"] = now  # each new description repaints the main window
            bar.n = now[0]
            bar.set_description(f"compiling kernels for first use: {now[1]} (background)")

    timer = repeating_timer(_POLL_MS, poll)
    _state["timer"] = timer  # keep it alive
