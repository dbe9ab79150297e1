"""Small helpers shared by the plugin modules."""

from __future__ import annotations


def unwrap(obj):
    """The object behind napari's public proxy (``viewer.layers`` items, the viewer)."""
    return getattr(obj, "__wrapped__", obj)
