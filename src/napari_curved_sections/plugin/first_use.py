"""First use on a fresh install: compile the kernels in a background process, not the UI.

The panel, when it opens, starts :func:`napari_curved_sections._warmup.start`, a ``python
-m napari_curved_sections.plugin.warmup`` process that compiles the numba kernels (and
napari's own Shapes kernels) into numba's cache stage by stage, the dtypes of the
volumes on screen first, with a napari progress bar while it runs. A job asks for the
stages it needs (:func:`request`, on the UI thread: they jump the process's queue) and
waits for them in its worker thread (:class:`~.worker.SingleWorker`), then loads the
cached kernels; the steps that run on the UI thread (the placeholder of an asynchronous
first build, the first render of a flat view) wait with the event loop running
(:func:`wait_responsive`).
"""

from __future__ import annotations

import time

from .. import _warmup
from . import warmup as _register_napari_stages  # noqa: F401 - the napari-shapes stage

__all__ = ["layer_key", "request", "start_warmup", "wait_responsive"]

_POLL_MS = 200
_state: dict = {}


def layer_key(layer) -> str | None:
    """The warm-up :func:`~napari_curved_sections._warmup.volume_key` of an Image layer."""
    try:
        data = layer.data[0] if layer.multiscale else layer.data
        channels = int(data.shape[-1]) if layer.rgb else None
        return _warmup.volume_key(data.dtype, channels)
    except (AttributeError, TypeError, IndexError):
        return None


def start_warmup(viewer=None) -> bool:
    """Start the warm-up once (the volumes of ``viewer`` first); True if it is running."""
    if _state.get("started") or _state.get("disabled"):
        return _warmup.running()
    _state["started"] = True
    keys = []
    if viewer is not None:
        for ly in getattr(viewer, "layers", ()):
            if type(ly).__name__ == "Image" and (key := layer_key(ly)) is not None:
                keys.append(key)
    if _warmup.start(keys) is None:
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


def wait_responsive(stages, timeout: float = 900.0) -> None:
    """Ask for ``stages`` and wait for them on the UI thread, processing Qt events."""
    if request(stages):
        return
    from qtpy.QtWidgets import QApplication

    end = time.perf_counter() + timeout
    while not _warmup.wait(stages, timeout=0) and time.perf_counter() < end:
        QApplication.processEvents()
        time.sleep(0.01)


def _show_progress() -> None:
    """One napari progress bar while the warm-up process runs (polled on a Qt timer)."""
    if _state.get("timer") is not None or not _warmup.running():
        return
    from napari.utils import progress
    from qtpy.QtCore import QTimer

    bar = progress(total=0, desc="compiling kernels for first use (background process)")
    timer = QTimer()

    def poll():
        if not _warmup.running():
            timer.stop()
            bar.close()
            _state.pop("timer", None)
        elif (stage := _warmup.current()) is not None and stage != _state.get("shown"):
            _state["shown"] = stage  # each new description repaints the main window
            bar.set_description(f"compiling kernels for first use: {stage} (background)")

    timer.timeout.connect(poll)
    timer.start(_POLL_MS)
    _state["timer"] = timer  # keep it alive
