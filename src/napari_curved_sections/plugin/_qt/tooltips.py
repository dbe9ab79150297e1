"""Tooltips that reach every part of a control."""

from qtpy.QtWidgets import QWidget

__all__ = ["spread_tooltips"]


def spread_tooltips(container) -> None:
    """Copy each magicgui widget's tooltip onto its Qt sub-controls that have none (a
    slider's value box, a list's rows), so hovering any part of an input explains it."""
    for widget in container:
        tip = getattr(widget, "tooltip", None)
        native = getattr(widget, "native", None)
        if not tip or native is None:
            continue
        for child in native.findChildren(QWidget):
            if not child.toolTip():
                child.setToolTip(tip)
