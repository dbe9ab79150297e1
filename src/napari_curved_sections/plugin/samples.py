"""npe2 ``sample_data`` commands: the phantom's LayerDataTuples, with the viewer's state.

The tuples come from :mod:`napari_curved_sections.sample_data` (no napari there); opening a
sample also makes the viewer's plugin state, so a layer the user adds next takes the
sample's unit (mm) instead of napari's pixel (:mod:`.layer_units`).
"""

from __future__ import annotations

from ..sample_data import _contrib

__all__ = ["colour_phantom", "large_phantom", "meet_current_viewer", "small_phantom"]


def meet_current_viewer() -> None:
    """Make the plugin state of the viewer napari is opening data into (if any)."""
    import napari

    from .state import state_of

    viewer = napari.current_viewer()
    if viewer is not None:
        state_of(viewer)


def small_phantom() -> list[tuple]:
    """The small phantom (see :func:`..sample_data._contrib.small_phantom`)."""
    meet_current_viewer()
    return _contrib.small_phantom()


def large_phantom() -> list[tuple]:
    """The large phantom (see :func:`..sample_data._contrib.large_phantom`)."""
    meet_current_viewer()
    return _contrib.large_phantom()


def colour_phantom() -> list[tuple]:
    """The colour phantom (see :func:`..sample_data._contrib.colour_phantom`)."""
    meet_current_viewer()
    return _contrib.colour_phantom()
