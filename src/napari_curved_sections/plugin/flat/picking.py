"""Picking both ways between a flat view and 3D: inspect, ray casts.

Clicks, hover text and the 3D mark (slice and plane) are the view family's
(:class:`~.linked.LinkedView`); here is what a flattening adds: the volume sampled under
the cursor with the view's interpolation, the labels there and the distortion, and the
way back from a 3D click on the surface to the flat view.
"""

from __future__ import annotations

import numpy as np

from ...flatten import _locate
from ...geometry.meshes import barycentric_3d
from .._util import still_click
from .linked import LinkedView


class Picking(LinkedView):
    """Flat → 3D (inspect) and 3D → flat (a ray on the surface) for a controller."""

    # ---- what the view produces -------------------------------------------------------
    @property
    def flat_image(self):
        """The flat image on screen (``result.image``; None before the first render)."""
        return None if self.result is None else self.result.image

    @property
    def flat_mesh(self):
        """The flat mesh on screen (``result.flat``)."""
        return None if self.result is None else self.result.flat

    def canvas_offset(self) -> np.ndarray:
        """The anchor: flat-canvas position of flat ``(0, 0)``."""
        return np.asarray(self.anchor, float)

    @property
    def measure_method(self) -> str:
        """The flattening method (the measurement rows' ``method``)."""
        return self.result.spec.method

    def view_layers(self) -> list:
        """The flat view's layers in the flat canvas."""
        return list(self.layers.values())

    def _export_distortion(self):
        return self.result.distortion

    def _export_metadata(self) -> dict:
        # the files hold the image in flat (row, col) order; the screen turn is recorded
        return {"display": self.display}

    def _flat_axes_3d(self):
        o = self.orientation
        return np.asarray(o["row"], float), np.asarray(o["col"], float)

    # ---- flat → 3D --------------------------------------------------------------------

    def inspect(self, canvas_pos) -> dict | None:
        """What is under a flat-canvas position (None off the surface).

        Returns
        -------
        dict
            ``pixel`` (row, col), ``world`` (3,) = ``FlatImage.to_world(row, col)``,
            ``voxel`` (3,) data coordinates of the volume, ``value`` (the volume sampled
            there with the view's interpolation), ``labels`` (list of ``(layer name,
            label, structure name or None)``), ``D`` of the face and ``D_mean``.
        """
        if self.result is None:
            return None
        rc = self.pixel_at(canvas_pos)
        if rc is None:
            return None
        img, r = self.result.image, self.result
        world = np.asarray(img.to_world(*rc), float)
        values, _ = self.source.sample(
            world[None], order=r.spec.order, fill_value=self.view.fill_value
        )
        voxel = np.asarray(self.volume_layer.world_to_data(world), float)[-3:]
        face = int(img.face[rc])
        return {
            "pixel": rc,
            "world": world,
            "voxel": voxel,
            "value": np.asarray(values)[0],
            "labels": self._labels_at(world),
            "D": float(r.distortion.per_face[face]),
            "D_mean": float(r.distortion.mean),
        }

    def _labels_at(self, world) -> list:
        out = []
        for ly in self.viewer.layers:
            if type(ly).__name__ != "Labels":
                continue
            data = ly.data[0] if ly.multiscale else ly.data
            idx = np.round(np.asarray(ly.world_to_data(world), float)[-3:]).astype(int)
            if np.any(idx < 0) or np.any(idx >= np.asarray(data.shape[-3:])):
                continue
            value = int(np.asarray(data[tuple(idx)]))
            name = None
            feats = getattr(ly, "features", None)
            if feats is not None and "index" in feats and len(feats):
                hit = feats[feats["index"] == value]
                col = next((c for c in ("structure", "name", "label") if c in feats), None)
                if len(hit) and col is not None:
                    name = str(hit[col].iloc[0])
            out.append((ly.name, value, name))
        return out

    def status_at(self, canvas_pos) -> str:
        """The status-bar text for a flat-canvas position."""
        info = self.inspect(canvas_pos)
        if info is None:
            return f"{self.name} flat view: off the surface"
        w, v = info["world"], info["voxel"]
        value = np.atleast_1d(info["value"])
        text = (
            f"{self.name} [{info['pixel'][0]}, {info['pixel'][1]}] → world "
            f"({w[0]:.2f}, {w[1]:.2f}, {w[2]:.2f}) voxel ({v[0]:.1f}, {v[1]:.1f}, "
            f"{v[2]:.1f}) {self._values_text(value)}"
        )
        for lname, lab, sname in info["labels"]:
            text += f"; {lname}: {lab}" + (f" ({sname})" if sname else "")
        return text + f"; D {info['D']:.3f} (surface mean {info['D_mean']:.3f})"

    def _values_text(self, value) -> str:
        """``vol: 12`` / ``vol: R 1 G 2 B 3`` (colour) / ``ch1 12, ch2 40`` (channels)."""
        vol = self.volume_layer
        if vol.rgb:
            rgb = zip("RGB", value, strict=True)
            return f"{vol.name}: " + " ".join(f"{c} {x:.4g}" for c, x in rgb)
        if self.channel_layers:
            names = [vol.name] + [ly.name for ly in self.channel_layers]
            return ", ".join(f"{n} {x:.4g}" for n, x in zip(names, value, strict=True))
        return f"{vol.name}: " + ", ".join(f"{x:.4g}" for x in value)

    def mark_flat(self, flat_xy) -> None:
        """Mark a flat ``(row, col)`` point on the flat view (the focus layer's point 1)."""
        self.pick_xy = np.asarray(flat_xy, float)[-2:]
        if self.result is not None and "focus" in self.layers:
            self._draw_focus(self.result, False)

    def pick_flat(self, canvas_pos) -> dict | None:
        """Click on the flat view: :meth:`~.linked.LinkedView.pick` (the 3D point, the
        slice and plane, the flat point); returns :meth:`inspect`."""
        return self.pick(canvas_pos)

    # ---- 3D → flat --------------------------------------------------------------------
    def uv_to_flat(self, uv) -> np.ndarray | None:
        """Flat ``(row, col)`` of surface parameters ``(u, v)`` (None off the flat mesh)."""
        flat = self.result.flat
        if self._uv_index is None:
            self._uv_index = _locate.FaceIndex(np.ascontiguousarray(flat.uv), flat.faces)
        face, bary = self._uv_index.query(np.atleast_2d(np.asarray(uv, float)))
        if face[0] < 0:
            return None
        return flat.interpolate(flat.xy, face, bary)[0]

    def pick_ray(self, position, view_direction) -> np.ndarray | None:
        """Intersect a 3D view ray with the surface; mark the hit on both views.

        Returns the hit's flat ``(row, col)`` (None when the ray misses).
        """
        from napari.utils.geometry import find_nearest_triangle_intersection

        res = self.link.result
        layer = self.surface_layer
        start = np.asarray(layer.world_to_data(position), float)[-3:]
        direction = np.asarray(layer._world_to_data_ray(view_direction), float)[-3:]
        tri = res.vertices[res.faces].astype(float)
        index, point = find_nearest_triangle_intersection(start, direction, tri)
        if index is None:
            return None
        corners = tri[index]
        bary = barycentric_3d(np.asarray(point, float), corners)
        uv = (bary[:, None] * res.uv[res.faces[index]]).sum(axis=0)
        xy = self.uv_to_flat(uv)
        world = np.asarray(layer.data_to_world(point), float)[-3:]
        self.mark_world(world)
        if xy is not None:
            self.mark_flat(xy)
        return xy

    # ---- mouse ------------------------------------------------------------------------
    def _on_main_click(self, viewer, event):
        if viewer.dims.ndisplay != 3 or self.surface_layer not in viewer.layers:
            return
        pos, direction = np.asarray(event.position), event.view_direction
        if (yield from still_click(event)) and direction is not None:
            self.pick_ray(pos, direction)
