"""What the plugin is doing, while it does it: a napari progress bar and a line of text.

Every Build (ruled, Coons) and Flatten shows an indeterminate napari progress bar for as
long as it runs and says so in the viewer's status bar and the panel's activity line.
"""

from __future__ import annotations

import contextlib

from .state import state_of

__all__ = ["follow_build", "headline", "notify", "say", "working"]

#: characters of a notification's first line that a collapsed napari toast shows whole
HEADLINE = 44
#: where a first line may be broken: the end of a clause or sentence, an aside
_CLAUSES = ("; ", ": ", ". ", " (")


def headline(message: str, width: int = HEADLINE) -> str:
    """``message`` with a first line that says the whole thing in ``width`` characters.

    A collapsed napari toast shows one elided line: a long first sentence is cut in the
    middle ("…no curve"). The longest head that fits and ends at a clause boundary (``;``,
    ``:``, an aside in parentheses, the end of a sentence) becomes the first line and the
    rest follows on the next lines (shown when the toast is expanded, and in the log).
    Short messages are unchanged.
    """
    text = str(message).strip()
    first, _, rest = text.partition("\n")
    if len(first) <= width:
        return text
    # the longest head ending at a clause boundary that fits, else the shortest one (never
    # a break inside a phrase: names and ranges stay whole)
    cuts = sorted(
        i for sep in _CLAUSES for i in range(len(first)) if first.startswith(sep, i) and i > 0
    )
    fitting = [i for i in cuts if i <= width]
    if fitting:
        cut = fitting[-1]
    elif cuts and cuts[0] <= 2 * width:
        cut = cuts[0]
    else:
        return text
    head = first[:cut].rstrip(" ;:,.")
    tail = first[cut:].lstrip(" ;:,.")
    return "\n".join(p for p in (head, tail, rest) if p)


def notify(kind: str, message) -> None:
    """A napari notification (``kind`` "error", "warning" or "info") with a headline."""
    from napari.utils import notifications

    getattr(notifications, f"show_{kind}")(headline(str(message)))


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

    from ._qt.events import process_events

    say(viewer, doing)
    process_events()  # paint the text before the UI thread is busy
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
