"""Defaults of the panel that follow the data, and the tooltips of its inputs.

Volume boxes take the only (or the active) 3D image; the ruled curve takes the selected
marker curve; the Coons list fills with the curves of one sheet in order across
(:func:`~napari_curved_sections.geometry.ordering.coons_order`) until the user edits it.
Every input has a tooltip; lengths carry the volume layer's unit (mm, µm, px).
"""

from __future__ import annotations

import warnings

import numpy as np

from ..units import short_unit

__all__ = ["TOOLTIPS", "Defaults", "default_volume", "volume_unit"]

#: tooltip of each input, by page and control name; ``{u}`` is the volume's length unit
TOOLTIPS = {
    "from_labels": {
        "call_button": "Build a textured surface along one label's boundary seen along the axis.",
        "layer": "Labels layer holding the segmented sheet.",
        "label": "The label (by name when the layer's features name them).",
        "volume": "3D image the surface is textured from.",
        "axis": "The axis the sheet is seen along (z: an epithelium imaged from above).",
        "side": "Which boundary of the label along the axis: its low or its high side.",
        "smoothing": "Smoothing of the height field, {u} (0: none beyond sub-voxel placement).",
    },
    "from_image": {
        "call_button": "Build a textured surface through the brightest sheet of the image.",
        "layer": "3D image whose brightest sheet along the axis becomes the surface.",
        "axis": "The axis the sheet is seen along.",
        "method": "Smoothed maximum per column, or a minimum-cost surface of bounded slope.",
        "smoothing": "Smoothing of the height field, {u}.",
    },
    "from_mesh": {
        "call_button": "Texture a Surface layer's mesh (a disk-like patch) from the volume; it "
        "then flattens by parallel or radial planes.",
        "layer": "Surface layer whose triangles are the surface (one patch, one boundary).",
        "volume": "3D image the surface is textured from.",
    },
    "between": {
        "call_button": "Find the vessel's centerline between the first and last point of the "
        "Points layer (through the others) from the image alone: a new marker curve.",
        "radius": "Expected lumen radius, {u} (0: estimated from the image).",
        "spacing": "Control-point spacing of the new curve, {u} (0: about 4 voxels).",
    },
    "segment": {
        "call_button": "Segment the lumen around the curve from the image: a new Labels layer.",
        "max_radius": "Largest distance from the curve kept, {u} (0: 3 × the radius found).",
    },
    "stenosis": {
        "curve": "The vessel's marker curve (its centerline).",
        "lumen": "Its lumen (label 1); none: segmented from the image on the fly.",
        "image": "The scan, used when no lumen layer is given.",
        "call_button": "Find the narrowest section along the curve and its diameter reduction; "
        "it is marked in 3D and on the curve's CPRs.",
        "window": "Length of healthy vessel each side of the narrowing for the reference "
        "diameter, {u}.",
    },
    "marker": {
        "call_button": "Add an empty curve layer in add mode: click its points on slices.",
        "name": "Name of the new marker-curve layer.",
        "color": "Colour of the curve's points and spline (a name or #rrggbb).",
        "size": "Point size, {u}.",
    },
    "from_path": {
        "call_button": "Make a marker curve from the last path of the Shapes layer.",
        "shapes": "Shapes layer whose last path (polyline) becomes the curve's points.",
        "name": "Name of the new curve (empty: '<shapes> path').",
        "color": "Colour of the new curve.",
    },
    "ruled": {
        "call_button": "Build the textured ruled surface (it then follows the curve and sliders).",
        "curve": "Marker curve the surface follows (its directrix, ≥ 2 points).",
        "volume": "3D image the surface is textured from.",
        "width": "Extent of the surface along its rulings, {u}.",
        "theta": "Rotation of the rulings about the curve, degrees (0 = the PCA default).",
        "resolution": "Surface vertices per voxel (1 = the volume's own resolution).",
        "interpolation": "Texture sampling: nearest voxel or trilinear.",
    },
    "coons": {
        "call_button": "Build the textured Coons surface through the listed curves.",
        "curves": "Boundary curves in order across the surface; each row picks one.",
        "volume": "3D image the surface is textured from.",
        "resolution": "Surface vertices per voxel (1 = the volume's own resolution).",
        "interpolation": "Texture sampling: nearest voxel or trilinear.",
        "reverse_order": "Use the curve rows bottom to top.",
    },
    "flatten_widget": {
        "surface": "Ruled or Coons surface to flatten.",
        "method": "Parallel planes (optimal plane), radial planes around the focus, the "
        "exact unroll of a ruled surface, or the Bennis baseline.",
        "centre": "Put the focus (the point kept free of distortion) at the surface centre.",
        "focus_u": "Focus position along the surface's u parameter (0 to 1 per patch "
        "range); drag the focus on the flat view instead.",
        "focus_v": "Focus position along the surface's v parameter (0 to the number of patches).",
        "orient": "Plane orientation: least measured distortion (default), the thesis's "
        "curvedness heuristic, or the least-distortion plane turned by φ.",
        "phi": "Rotation of the plane (parallel) or of the reference (radial), degrees.",
        "dtheta": "Angle between radial planes, degrees (smaller: finer, slower).",
        "pixel_size": "Flat image pixel size, {u} (0: the volume's voxel size).",
        "interpolation": "Texture sampling: nearest voxel or trilinear.",
        "thickness": "Slab thickness along the surface normal, {u} (0: the surface only).",
        "slab": "How the slab's samples combine: mean, maximum or minimum intensity.",
        "offset": "Shift of the surface along its normal, {u}.",
        "channels": "Other channel layers (napari channel_axis) to flatten at the same 3D "
        "points as the surface's volume, each drawn as its own flat layer.",
        "run": "Flatten the chosen surface into the flat canvas.",
        "clear_roi": "Back to the plane optimal for the whole surface.",
    },
    "cpr": {
        "call_button": "Show the straightened CPR of the curve in the flat canvas (its "
        "controls then update it live).",
    },
    "cpr_export": {
        "call_button": "Write the straightened volume along the curve to the OME-Zarr "
        "folder, in the background (a progress bar; its voxels' 3D positions too).",
    },
    "sections": {
        "call_button": "Dock a cross-section panel that follows the slider, the mouse over "
        "the CPR and the [ ] keys.",
        "labels": "Optional segmentation (Labels layer): the lumen contour and its "
        "area/diameter profile.",
        "label": "The lumen's label value (or pick the structure by name above).",
    },
    "centerline": {
        "call_button": "Make a new, editable marker curve along the label's centerline.",
        "labels": "The segmentation (Labels layer) whose label is skeletonized.",
        "label": "The vessel's label value (or pick the structure by name above).",
    },
}


def volume_layers(viewer) -> list:
    from .viewer_api import volume_layers as _volumes

    return _volumes(viewer)


def default_volume(viewer):
    """The active 3D image, else the only one (None when there is no single choice)."""
    vols = volume_layers(viewer)
    active = viewer.layers.selection.active
    if active is not None and any(v is active for v in vols):
        return active
    return vols[0] if len(vols) == 1 else None


def volume_unit(layer) -> str:
    """Length unit of a volume layer's last axis as a short string (mm, µm, px)."""
    if layer is None:
        return "world units"
    try:
        unit = layer.units[-1]
    except (AttributeError, IndexError):
        return "world units"
    return short_unit(unit, default="px")


class Defaults:
    """Keeps a :class:`~.panel.CurvedSectionsPanel`'s defaults in step with the viewer."""

    def __init__(self, panel, *, follow: bool = True):
        self.panel = panel
        self.viewer = panel.viewer
        self._coons_auto: list = []  # the curve list last filled in automatically
        self.viewer.layers.selection.events.active.connect(self._on_active)
        # the curve manager (it adds the slice-crossings layer) on a later event-loop
        # turn: docking the panel and adding a layer are two short stalls, not one long
        # (``follow=False``: the caller calls follow_curves on its own turn)
        if follow:
            from ._qt.events import call_soon

            call_soon(self.follow_curves)

    def follow_curves(self) -> None:
        """Follow the viewer's curves (their lengths): makes the curve manager."""
        from .viewer_api import curve_manager

        if self.panel.viewer is not None:  # its crossings layer: the panel's next turn
            curve_manager(self.viewer, crossings=False).connect(self._on_curve_edit)

    def page_made(self, names) -> None:
        """The panel made the pages ``names`` (their tab was first shown)."""
        for name in ("ruled", "coons"):
            if name in names:
                self.panel.built(name).volume.changed.connect(lambda *_: self.tooltips())

    def _pages(self, *names) -> list:
        """The panel's pages of ``names`` made so far (a tab is made when first shown)."""
        return [pg for n in names if (pg := self.panel.built(n)) is not None]

    def _on_curve_edit(self, layer) -> None:
        """After every curve edit: the lengths in the Curves tab and the status bar."""
        self.show_lengths()
        line = next(
            (t for t in self.panel.lengths.text().splitlines() if t.startswith(f"{layer.name}:")),
            None,
        )
        if line is not None:
            self.viewer.status = f"curve {line}"

    def apply(self) -> None:
        """Fill empty choices, refresh the curve lengths and the tooltips."""
        p = self.panel
        vol = default_volume(self.viewer)
        for page in self._pages("ruled", "coons"):
            if page.volume.value is None and vol is not None:
                page.volume.value = vol
        if p.built("ruled") is not None and p.ruled.curve.value is None:
            active = self.viewer.layers.selection.active
            if active is not None and active in p.ruled.curve.choices:
                p.ruled.curve.value = active
        self._fill_coons()
        self._fill_vessels(vol)
        self.show_lengths()
        self.tooltips()

    def _fill_vessels(self, vol) -> None:
        """The Vessels forms start on the active (else the first) curve, the volume and the
        only labels layer (the image tools: the volume)."""
        for page in self._pages("between", "segment"):  # the image tools start on the volume too
            if page["image"].value is None and vol is not None:
                page["image"].value = vol
        for page in self._pages("cpr", "cpr_export", "sections"):
            if page["volume"].value is None and vol is not None:
                page["volume"].value = vol
        for page in self._pages("cpr", "cpr_export", "sections", "segment", "stenosis"):
            choices = [c for c in page["curve"].choices if c is not None]  # not "-----"
            if page["curve"].value is None and choices:
                active = self.viewer.layers.selection.active
                page["curve"].value = active if any(c is active for c in choices) else choices[0]
        labels = [ly for ly in self.viewer.layers if type(ly).__name__ == "Labels"]
        for page in self._pages("sections", "centerline"):
            if page["labels"].value is None and len(labels) == 1:
                page["labels"].value = labels[0]

    def _on_active(self, event=None) -> None:
        layer = self.viewer.layers.selection.active
        if layer is None:
            return
        ruled = self.panel.built("ruled")
        if ruled is not None and layer in ruled.curve.choices:
            ruled.curve.value = layer
        if any(layer is v for v in volume_layers(self.viewer)):
            for page in self._pages("ruled", "coons"):
                if page.volume.value is None:
                    page.volume.value = layer

    def _fill_coons(self) -> None:
        from ..geometry.ordering import coons_order
        from .curves import curve_from_layer
        from .viewer_api import marker_curve_layers

        if self.panel.built("coons") is None:
            return
        current = [c for c in self.panel.coons.curves.value if c is not None]
        if current and not _same(current, self._coons_auto):
            return  # the user's list
        layers, curves = [], []
        for ly in marker_curve_layers(self.viewer):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    curves.append(curve_from_layer(ly))
            except ValueError:
                continue
            layers.append(ly)
        order = coons_order(curves) if len(curves) >= 2 else np.zeros(0, int)
        auto = [layers[i] for i in order]
        if len(auto) >= 2 and not _same(auto, current):
            self.panel.coons.curves.value = auto
        self._coons_auto = auto

    def show_lengths(self) -> None:
        """Write each marker curve's length in the Curves tab."""
        from .curves import curve_from_layer
        from .viewer_api import marker_curve_layers

        lines = []
        for ly in marker_curve_layers(self.viewer):
            unit = volume_unit(ly)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    length = curve_from_layer(ly).length
                lines.append(f"{ly.name}: {length:.1f} {unit} ({len(ly.data)} points)")
            except ValueError:
                lines.append(f"{ly.name}: {len(ly.data)} point(s), no length yet")
        self.panel.lengths.setText("\n".join(lines) or "no marker curve yet")

    def tooltips(self) -> None:
        """Set the tooltip of every input, lengths in the chosen volume's unit."""
        from ._qt.tooltips import spread_tooltips

        p = self.panel
        chosen = [pg.volume.value for pg in self._pages("ruled", "coons")]
        vol = next((v for v in chosen if v), None) or default_volume(self.viewer)
        unit = volume_unit(vol)
        for page_name, tips in TOOLTIPS.items():
            page = p.built(page_name)
            if page is None:
                continue
            for name, tip in tips.items():
                widget = getattr(page, name, None) if page_name == "flatten_widget" else page[name]
                if widget is not None:
                    widget.tooltip = tip.format(u=unit)
        if p.built("flatten_widget") is not None:
            p.flatten_widget.pixel_size.label = f"pixel ({unit}), 0 = voxel"
        for page in p.built_forms():
            spread_tooltips(page)


def _same(a, b) -> bool:
    return len(a) == len(b) and all(x is y for x, y in zip(a, b, strict=True))
