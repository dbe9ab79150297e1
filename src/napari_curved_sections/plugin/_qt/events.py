"""The Qt event loop as the rest of the plugin needs it: timers and waiting.

The plugin's views and builders debounce with single-shot timers, poll a worker's file with
a repeating one, and let console scripts wait for a result by pumping events. Those few
uses live here so no module outside ``_qt`` touches Qt.
"""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = [
    "call_soon",
    "have_event_loop",
    "process_events",
    "repeating_timer",
    "restartable_timer",
    "wait_until",
]


def have_event_loop() -> bool:
    """True when a Qt application exists (a timer set now will fire)."""
    try:
        from qtpy.QtWidgets import QApplication
    except Exception:  # pragma: no cover - no Qt binding
        return False
    return QApplication.instance() is not None


def process_events() -> None:
    """Let Qt handle what is pending (paint a status text before a blocking step)."""
    from qtpy.QtWidgets import QApplication

    QApplication.processEvents()


def wait_until(idle: Callable[[], bool], timeout: float, *, nap: float = 0.0) -> bool:
    """Process Qt events until ``idle()`` is true or ``timeout`` seconds pass.

    For console scripts and tests only (``.wait()`` of a view or a build): the caller is
    blocked anyway. ``nap`` sleeps between rounds so a long wait does not spin a core.
    Returns ``idle()`` at the end.
    """
    end = time.perf_counter() + timeout
    while not idle() and time.perf_counter() < end:
        process_events()
        if nap:
            time.sleep(nap)
    return bool(idle())


def call_soon(callback: Callable[[], object], delay_ms: int = 0) -> None:
    """Run ``callback`` on the UI thread once the current event has been handled."""
    try:
        from qtpy.QtCore import QTimer
    except Exception:  # pragma: no cover - no Qt binding
        return
    QTimer.singleShot(delay_ms, callback)


def restartable_timer(callback: Callable[[], object]):
    """A single-shot ``QTimer`` calling ``callback``; ``start(ms)`` again postpones it
    (the debounce of live edits and of a rotation's exact frame)."""
    from qtpy.QtCore import QTimer

    timer = QTimer()
    timer.setSingleShot(True)
    timer.timeout.connect(callback)
    return timer


def repeating_timer(interval_ms: int, callback: Callable[[], object]):
    """A started ``QTimer`` calling ``callback`` every ``interval_ms`` (stop it when done)."""
    from qtpy.QtCore import QTimer

    timer = QTimer()
    timer.timeout.connect(callback)
    timer.start(interval_ms)
    return timer
