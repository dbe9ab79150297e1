"""The straightened CPR linked like the other flat views: hover, click, measure, export.

:class:`CPRLinking` is mixed into :class:`~.vessel.CPRView`. The CPR's canvas world is its
flat ``(s, l)`` plane (the layers are placed at ``translate = origin``), so a canvas
position is a flat point: hovering shows the pixel, world and voxel position and the CPR
value in the status bar; a click (pan/zoom mode) marks ``StraightenedImage.to_world`` in
the main viewer and moves the slice there; lines and shapes drawn on the ``measure`` layer
are measured in 3D on the CPR's flat mesh (:attr:`StraightenedImage.flat`).
"""

from __future__ import annotations

import warnings
import weakref

import numpy as np

from ..vessel import FoldedSectionWarning
from ._util import in_pan_zoom, still_click

__all__ = ["CPRLinking", "cpr_of", "cpr_views"]

_VIEWS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # viewer -> [CPRView]


def cpr_views(viewer) -> list:
    """The live straightened CPRs of ``viewer`` (oldest first)."""
    from ._util import unwrap

    return [v for v in _VIEWS.get(unwrap(viewer), []) if not v.closed]


def cpr_of(layer):
    """The live CPR a flat-canvas layer (image, folded, position, measure, pick) belongs to.

    Raises
    ------
    ValueError
        ``layer`` is not a layer of a live straightened CPR.
    """
    for views in list(_VIEWS.values()):
        for view in views:
            if not view.closed and any(layer is ly for ly in view.flat_layers()):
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


class CPRLinking:
    """Status-bar hover, click-to-3D, measurement and export of a :class:`~.vessel.CPRView`.

    ``events``: ``measured(value=row)`` (rows also in the flat measurement table) and
    ``picked(value=inspect dict)``.
    """

    closed = False

    def _link(self) -> None:
        from napari.utils.events import EmitterGroup

        self.events = EmitterGroup(source=self, measured=None, picked=None)
        fv = self.canvas.flat_viewer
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
        self._pick_3d = None
        fv.layers.selection.active = self.layer
        fv.mouse_move_callbacks.append(self._on_flat_move)
        fv.mouse_drag_callbacks.append(self._on_flat_click)
        _VIEWS.setdefault(self.viewer, []).append(self)

    def flat_layers(self) -> list:
        """This CPR's layers in the flat canvas."""
        return [self.layer, self.folded_layer, self.cursor_layer, self.measure_layer,
                self.pick_layer]  # fmt: skip

    def _units(self) -> str:
        try:
            unit = str(self.volume_layer.units[-1])
        except (AttributeError, IndexError):
            return "mm"
        return {"millimeter": "mm", "micrometer": "µm", "pixel": "px"}.get(unit, unit)

    # ---- flat → 3D --------------------------------------------------------------------
    def pixel_at(self, canvas_pos) -> tuple[int, int] | None:
        """CPR pixel ``(row, col)`` under a flat-canvas position (None off the band)."""
        return self.image.pixel_at(canvas_pos)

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
        rc = self.pixel_at(canvas_pos)
        if rc is None:
            return None
        img = self.image
        world = np.asarray(img.to_world(*rc), float)
        voxel = np.asarray(self.volume_layer.world_to_data(world), float)[-3:]
        return {
            "pixel": rc,
            "s": float(img.s[rc[0]]),
            "l": float(img.lateral[rc[1]]),
            "world": world,
            "voxel": voxel,
            "value": np.asarray(img.data[rc]),
            "folded": bool(img.folded[rc]),
        }

    def status_at(self, canvas_pos) -> str:
        """The status-bar text for a flat-canvas position."""
        info = self.inspect(canvas_pos)
        if info is None:
            return f"{self.name}: off the band"
        w, v, u = info["world"], info["voxel"], self._units()
        vals = ", ".join(f"{x:.4g}" for x in np.atleast_1d(info["value"]))
        text = (
            f"{self.name} s {info['s']:.2f} {u}, l {info['l']:.2f} {u} "
            f"[{info['pixel'][0]}, {info['pixel'][1]}] → world ({w[0]:.2f}, {w[1]:.2f}, "
            f"{w[2]:.2f}) voxel ({v[0]:.1f}, {v[1]:.1f}, {v[2]:.1f}) "
            f"{self.volume_layer.name}: {vals}"
        )
        return text + ("; FOLDED (sections cross here)" if info["folded"] else "")

    def mark_world(self, world) -> None:
        """Mark a 3D point in the main viewer and move the slice there."""
        world = np.asarray(world, float)[-3:]
        vw = self.viewer
        if self._pick_3d is None or self._pick_3d not in vw.layers:
            active = vw.layers.selection.active
            self._pick_3d = vw.add_points(
                world[None],
                ndim=3,
                name=f"{self.name} pick",
                size=max(3 * self.source.voxel_size, 1e-3),
                face_color="magenta",
                border_color="white",
                units=self.volume_layer.units[-3:],  # mixed units disable napari's scale bar
            )
            if active is not None:
                vw.layers.selection.active = active
        else:
            self._pick_3d.data = world[None]
        nd = vw.dims.ndim
        vw.dims.set_point(list(range(nd - 3, nd)), tuple(world))

    def pick(self, canvas_pos) -> dict | None:
        """A click on the CPR: mark its 3D point and the slice; returns :meth:`inspect`."""
        info = self.inspect(canvas_pos)
        if info is None:
            return None
        self.mark_world(info["world"])
        self.pick_layer.data = np.asarray(canvas_pos, float)[-2:][None]
        self.events.picked(value=info)
        return info

    def _on_flat_move(self, viewer, event) -> None:
        if self.closed or not self.layer.visible:
            return
        text = self.status_at(event.position)
        self.viewer.status = text
        self.canvas.flat_viewer.status = text

    def _on_flat_click(self, viewer, event):
        if self.closed or not self.layer.visible or not in_pan_zoom(viewer):
            return
        pos = np.asarray(event.position)
        if (yield from still_click(event)):
            self.pick(pos)

    # ---- measurement ------------------------------------------------------------------
    def _on_measure_data(self, event) -> None:
        if getattr(event, "action", None) != "added" or not len(self.measure_layer.data):
            return
        try:
            self.measure(self.measure_layer, len(self.measure_layer.data) - 1)
        except ValueError as exc:  # MeasurementError is a ValueError
            from napari.utils.notifications import show_error

            show_error(f"{self.name}: measurement not made: {exc}")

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
        from .flat.tools import shape_row

        layer = self.measure_layer if shapes_layer is None else shapes_layer
        row = shape_row(
            self.image.flat,
            layer,
            index,
            offset=0.0,
            unit=self._units(),
            method="straightened",
            surface=self.name,
        )
        self.measurements.append(row)
        self.events.measured(value=row)
        return row

    # ---- export -----------------------------------------------------------------------
    def export(self, directory, *, formats=("tiff",), meshes=("ply", "obj")) -> dict:
        """Write the CPR like a flat view (:func:`~napari_curved_sections.io.export_flat_view`):
        image, mask, distortion and pixel → 3D coordinate maps, and its 3D mesh.

        Returns
        -------
        dict
            Role → path written.
        """
        from ..io import export_flat_view

        img = self.image
        return export_flat_view(
            directory,
            img,
            img.flat,
            units=self._units(),
            formats=formats,
            meshes=meshes,
            metadata={
                "kind": "straightened CPR",
                "curve_layer": self.curve_layer.name,
                "volume_layer": self.volume_layer.name,
                "angle": float(img.angle),
                "width": float(img.width),
                "thickness": float(img.thickness),
                "length": float(img.length),
                "folded_rows": int(img.folded_rows.sum()),
            },
        )

    def close(self) -> None:
        """Remove this CPR's layers from the flat canvas and its 3D pick marker."""
        if self.closed:
            return
        self.closed = True
        self.curve_layer.events.data.disconnect(self._on_curve)
        fv = self.canvas.flat_viewer
        for cb, lst in ((self._on_flat_move, fv.mouse_move_callbacks),
                        (self._on_flat_click, fv.mouse_drag_callbacks)):  # fmt: skip
            if cb in lst:
                lst.remove(cb)
        for ly in self.flat_layers():
            if ly in fv.layers:
                fv.layers.remove(ly)
        if self._pick_3d is not None and self._pick_3d in self.viewer.layers:
            self.viewer.layers.remove(self._pick_3d)
