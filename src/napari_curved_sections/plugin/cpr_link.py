"""The straightened CPR as a member of the linked-view family: hover, click, measure, export.

:class:`CPRLinking` is mixed into :class:`~.vessel.CPRView`: a CPR produces a flat image
(its :class:`~napari_curved_sections.vessel.StraightenedImage` over its flat mesh) like a
flattening, and the rest is :class:`~.flat.linked.LinkedView`'s. The CPR's canvas world is
its flat ``(s, l)`` plane (the layers are placed at ``translate = origin``), so a canvas
position is a flat point: hovering shows the pixel, world and voxel position and the CPR
value in the status bar; a click (pan/zoom mode) marks ``StraightenedImage.to_world`` in
the main viewer and moves the slice (and the volume's plane) there; lines and shapes drawn
on the ``measure`` layer are measured in 3D on the CPR's flat mesh.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..vessel import FoldedSectionWarning
from ._util import unwrap
from .flat.linked import LinkedView
from .state import state_of, states

__all__ = ["CPRLinking", "cpr_of", "cpr_views"]


def cpr_views(viewer) -> list:
    """The live straightened CPRs of ``viewer`` (oldest first)."""
    return [v for v in state_of(unwrap(viewer)).cprs if not v.closed]


def cpr_of(layer):
    """The live CPR a flat-canvas layer (image, folded, position, measure, pick) belongs to.

    Raises
    ------
    ValueError
        ``layer`` is not a layer of a live straightened CPR.
    """
    for state in states():
        for view in state.cprs:
            if not view.closed and any(layer is ly for ly in view.view_layers()):
                return view
    raise ValueError(f"layer {getattr(layer, 'name', layer)!r} is not a straightened CPR layer")


def straighten_noting_folds(name: str, fn, *args, **kwargs):
    """Run ``straighten``; return ``(image, message)`` with the fold warning's text or None."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FoldedSectionWarning)
        image = fn(*args, **kwargs)
    message = None
    for w in caught:
        if issubclass(w.category, FoldedSectionWarning):
            message = f"{name}: {w.message}"
        else:  # not ours to swallow
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return image, message


class CPRLinking(LinkedView):
    """The linked-view side of a :class:`~.vessel.CPRView`: status-bar hover, click-to-3D,
    measurement and export (:class:`~.flat.linked.LinkedView`).

    ``events``: ``measured(value=row)`` (rows also in the flat measurement table) and
    ``picked(value=inspect dict)``.
    """

    measure_method = "straightened"

    def _link(self) -> None:
        from napari.utils.events import EmitterGroup

        self.events = EmitterGroup(source=self, measured=None, picked=None)
        fv = self.flat_viewer = self.canvas.flat_viewer
        lw = max(self.image.pixel_size * 1.5, 1e-3)
        units = self._units()
        self.measure_layer = fv.add_shapes(
            name=f"{self.name} measure",
            ndim=2,
            edge_color="yellow",
            face_color="transparent",
            edge_width=lw,
            units=(units, units),
        )
        self.measure_layer.events.data.connect(self._on_measure_data)
        self.pick_layer = fv.add_points(
            np.zeros((0, 2)),
            ndim=2,
            name=f"{self.name} pick",
            size=max(self.image.pixel_size * 6, 1e-3),
            face_color="magenta",
            units=(units, units),
        )
        self.measurements: list[dict] = []
        fv.layers.selection.active = self.layer
        self._follow_mouse()
        state_of(self.viewer).cprs.append(self)

    # ---- what the view produces -------------------------------------------------------
    @property
    def flat_image(self):
        """The :class:`~napari_curved_sections.vessel.StraightenedImage` on screen."""
        return self.image

    def view_layers(self) -> list:
        """This CPR's layers in the flat canvas."""
        layers = [self.layer, self.folded_layer, self.cursor_layer, self.measure_layer,
                  self.pick_layer, self.handles_layer]  # fmt: skip
        return [ly for ly in layers if ly is not None]

    def flat_layers(self) -> list:
        """This CPR's layers in the flat canvas (:meth:`view_layers`)."""
        return self.view_layers()

    def _units(self) -> str:
        return self.units

    def _listening(self) -> bool:
        return not self.closed and self.layer.visible

    def mark_flat(self, flat_xy) -> None:
        """Show the picked ``(s, l)`` point on the CPR."""
        self.pick_layer.data = (np.asarray(flat_xy, float) + self.canvas_offset())[None]

    # ---- flat → 3D --------------------------------------------------------------------
    def inspect(self, canvas_pos) -> dict | None:
        """What is under a flat-canvas position (None off the band).

        Returns
        -------
        dict
            ``pixel`` (row, col), ``s`` and ``l`` (arc length and lateral offset, world
            units), ``world`` = ``StraightenedImage.to_world(row, col)``, ``voxel`` (data
            coordinates of the volume), ``value`` (the CPR pixel: the slab's value) and
            ``folded``.
        """
        info = super().inspect(canvas_pos)
        if info is None:
            return None
        r, c = info["pixel"]
        img = self.image
        info.update(s=float(img.s[r]), l=float(img.lateral[c]), folded=bool(img.folded[r, c]))
        return info

    def status_at(self, canvas_pos) -> str:
        """The status-bar text for a flat-canvas position."""
        info = self.inspect(canvas_pos)
        if info is None:
            return f"{self.name}: off the band"
        w, v, u = info["world"], info["voxel"], self.units
        vals = ", ".join(f"{x:.4g}" for x in np.atleast_1d(info["value"]))
        text = (
            f"{self.name} s {info['s']:.2f} {u}, l {info['l']:.2f} {u} "
            f"[{info['pixel'][0]}, {info['pixel'][1]}] → world ({w[0]:.2f}, {w[1]:.2f}, "
            f"{w[2]:.2f}) voxel ({v[0]:.1f}, {v[1]:.1f}, {v[2]:.1f}) "
            f"{self.volume_layer.name}: {vals}"
        )
        return text + ("; FOLDED (sections cross here)" if info["folded"] else "")

    # ---- measurement ------------------------------------------------------------------
    def _on_measure_data(self, event) -> None:
        if getattr(event, "action", None) != "added" or not len(self.measure_layer.data):
            return
        try:
            self.measure(self.measure_layer, len(self.measure_layer.data) - 1)
        except ValueError as exc:  # MeasurementError is a ValueError
            from .feedback import notify

            notify("error", f"{self.name}: measurement not made: {exc}")

    def measure(self, shapes_layer=None, index: int = -1) -> dict:
        """Measure a shape drawn on the CPR, in 3D on the CPR's flat mesh.

        Lines and paths: the length of their 3D image (``curve(s) + l N_φ(s)``); closed
        shapes: the enclosed area in 3D and the perimeter. The row is appended to
        :attr:`measurements`.

        Raises
        ------
        ValueError
            No shape, a shape of no length, or one that leaves the band.
        """
        return super().measure(self.measure_layer if shapes_layer is None else shapes_layer, index)

    # ---- export -----------------------------------------------------------------------
    def _export_metadata(self) -> dict:
        img = self.image
        return {
            "kind": "straightened CPR",
            "curve_layer": self.curve_layer.name,
            "volume_layer": self.volume_layer.name,
            "angle": float(img.angle),
            "width": float(img.width),
            "thickness": float(img.thickness),
            "length": float(img.length),
            "folded_rows": int(img.folded_rows.sum()),
        }

    def close(self) -> None:
        """Remove this CPR's layers from the flat canvas and its 3D pick marker."""
        if self.closed:
            return
        self.closed = True
        self.curve_layer.events.data.disconnect(self._on_curve)
        self._unfollow_mouse()
        fv = self.flat_viewer
        for ly in self.view_layers():
            if ly in fv.layers:
                fv.layers.remove(ly)
        self._remove_pick_marker()
        cprs = state_of(self.viewer).cprs
        if self in cprs:
            cprs.remove(self)
