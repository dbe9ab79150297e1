"""What the plugin is doing, while it does it: a napari progress bar and a line of text.

Every Build (ruled, Coons) and Flatten shows an indeterminate napari progress bar for as
long as it runs and says so in the viewer's status bar and the panel's activity line.
"""

from __future__ import annotations

import contextlib

from .state import state_of

__all__ = ["follow_build", "say", "working"]


def say(viewer, text: str) -> None:
    """Show ``text`` in the status bar and the panel's activity line (if a panel is open)."""
    viewer.status = text
    panel = state_of(viewer).panel
    if panel is not None:
        panel.activity.setText(text)


@contextlib.contextmanager
def working(viewer, doing: str, done: str = ""):
    """A progress bar and ``doing`` while the block runs (on the UI thread), then ``done``."""
    from napari.utils import progress
    from qtpy.QtWidgets import QApplication

    say(viewer, doing)
    QApplication.processEvents()  # paint the text before the UI thread is busy
    with progress(total=0, desc=doing):
        yield
    if done:
        say(viewer, done)


def follow_build(viewer, link, doing: str):
    """A progress bar and ``doing`` until ``link``'s surface is drawn (or fails).

    Returns the progress bar (closed already when the build ran synchronously).
    """
    from napari.utils import progress

    say(viewer, doing)
    bar = progress(total=0, desc=doing)

    def finish(event=None):
        link.events.rebuilt.disconnect(finish)
        link.events.failed.disconnect(finish)
        bar.close()
        failed = event is not None and getattr(event, "type", "") == "failed"
        say(
            viewer,
            f"{link.layer.name}: " + ("not built, see the notification" if failed else "built"),
        )
        panel = state_of(viewer).panel
        if panel is not None:
            panel.reset_choices()  # the new surface can be flattened now

    link.events.rebuilt.connect(finish)
    link.events.failed.connect(finish)
    if not link.busy and link.result is not None:
        finish()  # built synchronously already
    return bar
