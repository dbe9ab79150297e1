"""What the user draws on a flat view: a region of interest and measurements."""

from __future__ import annotations

import numpy as np

from ...measure import MeasurementError, distance_from_focus, enclosed_area, polyline_length
from ...measure.shapes import shape_polygon
from ..metadata import FlatViewMeta


def shape_world(shapes_layer, points) -> np.ndarray:
    """Canvas (world) positions of a Shapes layer's data points ``(n, 2)``."""
    pts = np.asarray(points, float)
    if not len(pts):
        return pts
    return np.array([np.asarray(shapes_layer.data_to_world(p), float)[-2:] for p in pts])


class Tools:
    """ROI re-flattening and on-surface measurement for a controller."""

    # ---- ROI --------------------------------------------------------------------------
    def _on_roi_data(self, event) -> None:
        if getattr(event, "action", None) not in ("added", "changed"):
            return
        layer = self.layers["roi"]
        if len(layer.data):
            self._notify(self.apply_roi, layer, len(layer.data) - 1)

    def apply_roi(self, shapes_layer, index: int = -1, *, sync: bool = False) -> dict:
        """Re-flatten with the plane and focus optimal for a closed shape on the flat view.

        Returns ``{"roi_uv": ..., "before": {"roi", "surface"}}``; the ``after`` report
        arrives with the render (``events.roi`` and :attr:`roi_report`).

        Raises
        ------
        ValueError
            Not a closed shape, no area, or not over the surface (the view is unchanged).
        """
        shape_type = shapes_layer.shape_type[index]
        poly, closed = shape_polygon(shape_type, shapes_layer.data[index])
        if not closed:
            raise ValueError(f"a {shape_type} is not a closed shape; draw an ellipse or polygon")
        poly = self.flat_point(shape_world(shapes_layer, poly))
        x, y = poly[:, 0], poly[:, 1]
        if 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) <= 1e-12:
            raise ValueError("the ROI encloses no area; draw a closed shape with an inside")
        res = self.result
        roi_uv = self.view.roi_from_flat(res, poly)
        before = self.view.roi_report(res, roi_uv)
        roi = tuple(tuple(float(c) for c in p) for p in roi_uv)
        self._roi_pending = (roi_uv, before)
        if sync:
            self.render_now(False, roi=roi)
        else:
            self.request(False, roi=roi)
        return {"roi_uv": roi_uv, "before": before}

    def clear_roi(self) -> None:
        """Back to the whole-surface plane (the ROI shapes stay drawn)."""
        self.request(False, roi=None)

    # ---- measurement ------------------------------------------------------------------
    def _on_measure_data(self, event) -> None:
        if getattr(event, "action", None) != "added":
            return
        layer = self.layers["measure"]
        if len(layer.data) and self._notify(self.measure, layer, len(layer.data) - 1) is None:
            # not measurable (degenerate, leaves the surface): a drawn shape without a row
            # would read as measured, so it goes (the notification said why)
            layer.selected_data = {len(layer.data) - 1}
            layer.remove_selected()

    def _notify(self, fn, *args):
        from ..feedback import notify

        try:
            return fn(*args)
        except (ValueError, MeasurementError) as exc:
            notify("error", f"{self.name}: {exc}")
            self.events.failed(value=str(exc))
            return None

    def measure(self, shapes_layer, index: int = -1) -> dict:
        """Measure one shape drawn on the flat view, on the surface, in world units.

        Lines and paths: the 3D length of their image (a line on a ruled or a straight
        distance-preserving line: the on-surface distance). Closed shapes: the enclosed
        surface area and perimeter; an ellipse around the focus of a radial view also
        gives its on-surface radius. The row is appended to :attr:`measurements`.

        Raises
        ------
        ValueError
            The layer is not a flat-view layer of this view, or the shape is degenerate or
            leaves the surface (``MeasurementError``).
        """
        meta = FlatViewMeta.from_layer(shapes_layer)
        if meta.view_id != self.view_id:
            raise ValueError(f"layer {shapes_layer.name!r} belongs to another flat view")
        return super().measure(shapes_layer, index)


def shape_row(flat, shapes_layer, index, *, to_flat, unit, method, surface) -> dict:
    """Measure shape ``index`` of ``shapes_layer`` on the flat mesh ``flat``: the table row.

    ``to_flat`` maps the shape's canvas (world) points ``(n, 2)`` to flat points. Lines
    and paths: their 3D length; closed shapes: the enclosed 3D area and the perimeter,
    and an ellipse around the mesh's focus also its on-surface radius. Shared by every linked view
    (:meth:`.linked.LinkedView.measure`).

    Raises
    ------
    ValueError
        No shape, or a shape of no length or leaving the surface (``MeasurementError``).
    """
    n = len(shapes_layer.data)
    if n == 0:
        raise ValueError(f"layer {shapes_layer.name!r} has no shape to measure")
    index = index % n
    shape_type = shapes_layer.shape_type[index]
    pts, closed = shape_polygon(shape_type, shapes_layer.data[index])
    pts = to_flat(shape_world(shapes_layer, pts))
    row = {"shape": index, "type": shape_type, "method": method, "surface": surface}
    if closed:
        area = enclosed_area(flat, pts)
        perim = polyline_length(flat, pts, closed=True)
        row.update(
            quantity="area",
            flat=area.area_flat,
            on_surface=area.area_3d,
            unit=f"{unit}²",
            perimeter=perim.length_3d,
        )
        if shape_type == "ellipse" and flat.focus_xy is not None:
            centre = pts.mean(axis=0)
            if np.hypot(*(centre - flat.focus_xy)) < 0.05 * np.ptp(pts, axis=0).max():
                radii = [distance_from_focus(flat, p) for p in pts]
                row["radius"] = float(np.mean(radii))
    else:
        if len(pts) < 2 or np.allclose(pts, pts[0]):
            raise MeasurementError("the shape has no length; draw a line with 2 points")
        length = polyline_length(flat, pts)
        row.update(
            quantity="length",
            flat=length.length_flat,
            on_surface=length.length_3d,
            unit=unit,
        )
    return row
