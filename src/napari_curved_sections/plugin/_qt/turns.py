"""Steps run one per event-loop turn, so a long UI job never freezes the window at once.

Adding a napari layer, and drawing it the first time (its shaders are built then), each
cost a few hundred milliseconds on software OpenGL; a flat view adds six. Queued here,
each runs on its own turn of the Qt event loop, after Qt has painted what the previous
one changed (a 0 ms timer would fire before that paint: Qt paints on a later turn), and
the 20 ms timers, clicks and repaints of the rest of the window get their turn between.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

__all__ = ["STEP_GAP_MS", "Turns"]

#: delay (ms) before the next step: long enough that Qt paints the last one's changes first
STEP_GAP_MS = 30


class Turns:
    """A queue of callables, run in order, one per event-loop turn.

    ``add`` schedules the next step when none is scheduled; a step runs only after the
    previous one has returned (a step that processes events itself never re-enters).
    :meth:`flush` runs what is left now (a synchronous caller that needs the result),
    :meth:`cancel` drops it (the object they draw into was closed).

    Parameters
    ----------
    on_idle : callable, optional
        Called after the last queued step has run.
    """

    def __init__(self, on_idle: Callable[[], object] | None = None):
        self._queue: deque = deque()
        self._scheduled = False
        self._running = False
        self._on_idle = on_idle
        self._epoch = 0  # a timer of a cancelled queue finds a newer epoch and does nothing

    @property
    def pending(self) -> bool:
        """True while a step is queued or running."""
        return bool(self._queue) or self._running

    def add(self, step: Callable[[], object], *, first: bool = False) -> None:
        """Queue ``step`` after the ones already queued (``first``: before them)."""
        if first:
            self._queue.appendleft(step)
        else:
            self._queue.append(step)
        self._schedule()

    def flush(self) -> None:
        """Run every queued step now, in order (then ``on_idle``)."""
        if self._running:
            return  # called from inside a step: the loop below goes on with the rest
        self._epoch += 1
        self._scheduled = False
        while self._queue:
            self._run_one()
        self._idle()

    def cancel(self) -> None:
        """Drop the queued steps (``on_idle`` is not called)."""
        self._epoch += 1
        self._queue.clear()
        self._scheduled = False

    def _schedule(self) -> None:
        if self._scheduled or self._running or not self._queue:
            return
        from .events import call_soon

        self._scheduled = True
        epoch = self._epoch
        call_soon(lambda: self._next(epoch), STEP_GAP_MS)

    def _next(self, epoch: int) -> None:
        if epoch != self._epoch:
            return
        self._scheduled = False
        try:
            if self._queue:
                self._run_one()  # an error goes to napari's handler; the rest still runs
        finally:
            if self._queue:
                self._schedule()
            else:
                self._idle()

    def _run_one(self) -> None:
        step = self._queue.popleft()
        self._running = True
        try:
            step()
        finally:
            self._running = False

    def _idle(self) -> None:
        if not self._queue and self._on_idle is not None:
            self._on_idle()
