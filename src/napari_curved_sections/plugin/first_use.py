"""First use on a fresh install: compile the kernels in a background process, not the UI.

The plugin's first widget (or first background job) starts
:func:`napari_curved_sections._warmup.start`, a ``python -m
napari_curved_sections._warmup`` process that compiles every numba kernel into numba's
cache, and shows an indeterminate napari progress bar while it runs. Background jobs
wait for it in their worker thread (:class:`~.worker.SingleWorker`), then load the
cached kernels; the one geometry step that runs on the UI thread (the placeholder of an
asynchronous first build) waits with the event loop running (:func:`wait_responsive`).
"""

from __future__ import annotations

import time

from .. import _warmup

__all__ = ["start_warmup", "wait_responsive"]

_POLL_MS = 200
_state: dict = {}


def start_warmup() -> bool:
    """Start the warm-up process once, with a progress bar; True if it is running."""
    if _state.get("started"):
        return _warmup.running()
    _state["started"] = True
    if _warmup.start() is None:
        return False
    from napari.utils import progress
    from qtpy.QtCore import QTimer

    bar = progress(total=0, desc="compiling kernels for first use (background process)")
    timer = QTimer()

    def poll():
        if not _warmup.running():
            timer.stop()
            bar.close()
            _state.pop("timer", None)

    timer.timeout.connect(poll)
    timer.start(_POLL_MS)
    _state["timer"] = timer  # keep it alive
    return True


def wait_responsive(stage: str | None = "build", timeout: float = 600.0) -> None:
    """Wait for a running warm-up (or its ``stage``) on the UI thread, processing Qt
    events meanwhile."""
    if not _warmup.running():
        return
    from qtpy.QtWidgets import QApplication

    end = time.perf_counter() + timeout
    while not _warmup.wait(0, stage=stage) and time.perf_counter() < end:
        QApplication.processEvents()
        time.sleep(0.01)
