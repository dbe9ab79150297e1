"""One background job at a time: the thread-worker plumbing shared by the live objects.

A :class:`~.surfaces.SurfaceLink` (rebuilds after curve edits) and a
:class:`~.flat.FlatViewController` (flat-view renders) both compute off the UI thread in
a napari thread worker, one job at a time, and deliver the result on the UI thread. Each
keeps its own policy for requests made while a job runs (a dirty flag and a throttle; a
merged pending request); this class is what they share: the worker's lifecycle, an
optional napari progress bar, and the job's result and duration, which a caller may also
wait for synchronously (:meth:`wait_result`, the surface link's settle step).
"""

from __future__ import annotations

import threading
import time

from .. import _warmup
from . import first_use

__all__ = ["SingleWorker"]


class SingleWorker:
    """Run one function at a time in a napari thread worker.

    Parameters
    ----------
    on_result : callable
        Called on the UI thread with what the function returned.
    on_error : callable
        Called on the UI thread with the exception's message.
    on_finished : callable, optional
        Called on the UI thread after either, once the worker is gone (start the next
        job from here).
    warm : callable, optional
        Returns the warm-up stages a job needs (``_warmup.stages_for``); on first use a
        job asks for them and waits in its thread until the warm-up process has them.

    Attributes
    ----------
    last_ms : float or None
        Duration of the last job that finished, milliseconds.
    """

    def __init__(self, on_result, on_error, on_finished=None, *, warm=None):
        self._warm = warm
        self._on_result = on_result
        self._on_error = on_error
        self._on_finished = on_finished
        self._worker = None
        self._progress = None
        self._done: threading.Event | None = None  # set when the running job ends
        self._box: dict = {}  # its "result" and its duration "ms"
        self.last_ms: float | None = None

    @property
    def running(self) -> bool:
        """True from :meth:`start` until the worker has finished."""
        return self._worker is not None

    def start(self, fn, *args, progress: str | None = None) -> None:
        """Run ``fn(*args)`` in a new worker (the caller checks :attr:`running` first).

        Parameters
        ----------
        progress : str, optional
            Show an indeterminate napari progress bar with this text while it runs.
        """
        from napari.qt.threading import create_worker

        if self._worker is not None:
            raise RuntimeError("a job is already running")
        done, box = threading.Event(), {}

        stages = self._warm() if self._warm is not None else None
        cached = stages is None or first_use.request(stages)

        def job(*job_args):
            if not cached:  # first use: the kernels compile in another process
                _warmup.wait(stages)
            t0 = time.perf_counter()
            try:
                box["result"] = fn(*job_args)
                box["ms"] = (time.perf_counter() - t0) * 1000.0
            finally:
                done.set()
            return box["result"]

        self._done, self._box = done, box
        # errors go to on_error (connected below), not re-raised in the event loop too
        worker = create_worker(job, *args, _start_thread=False, _ignore_errors=True)
        worker.returned.connect(self._on_result)
        worker.errored.connect(lambda exc: self._on_error(str(exc)))
        worker.finished.connect(self._finished)
        self._worker = worker
        if progress:
            from napari.utils import progress as napari_progress

            self._progress = napari_progress(total=0, desc=progress)
        worker.start()

    def wait_result(self, timeout_s: float):
        """The running job's result if it ends within ``timeout_s`` seconds, else None.

        The worker still delivers it to ``on_result`` later (callers drop it as stale).
        """
        if self._worker is None or self._done is None:
            return None
        if self._done.wait(timeout_s) and "result" in self._box:
            return self._box["result"]
        return None

    def _finished(self) -> None:
        # recorded here, on the UI thread, so a waiting caller never sees the running
        # job's duration
        self.last_ms = self._box.get("ms", self.last_ms)
        self._worker = None
        if self._progress is not None:
            self._progress.close()
            self._progress = None
        if self._on_finished is not None:
            self._on_finished()
