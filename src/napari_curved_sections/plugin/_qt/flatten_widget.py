"""The flatten widget (npe2 ``widgets`` contribution): a surface's flat view, docked.

The handlers read the widget values, call one console-API function
(:func:`~.viewer_api_flat.flatten_surface`, or a controller method for the live
orientation slider and the ROI) and show what the flat view reports; the math is in the
core and the controller.
"""

from __future__ import annotations

from magicgui.widgets import (
    CheckBox,
    ComboBox,
    Container,
    FloatSlider,
    FloatSpinBox,
    Label,
    PushButton,
    Select,
)

from ..feedback import say
from ..surfaces import get_link
from ..viewer_api import links
from ..viewer_api_flat import flatten_surface

__all__ = ["FlattenWidget"]

_METHODS = [
    ("parallel planes", "parallel"),
    ("radial planes", "radial"),
    ("ruled unroll", "ruled"),
    ("Bennis baseline", "bennis"),
]


# orientation choice -> FlattenSpec.objective (φ-rotated turns the least-distortion plane)
_LEAST, _THESIS, _ROTATED = "least distortion", "curvedness (thesis)", "φ-rotated"
_ORIENTATIONS = {_LEAST: "distortion", _THESIS: "curvedness", _ROTATED: "distortion"}


def _notify_error(exc: Exception) -> None:
    from ..feedback import notify

    notify("error", str(exc))


class FlattenWidget(Container):
    """Method, focus, orientation (optimal or φ), Δθ, pixel size, interpolation, slab, and
    the other channels of a multichannel volume to flatten with the surface's.

    Parameters
    ----------
    napari_viewer : napari.Viewer
    """

    def __init__(self, napari_viewer):
        self.viewer = getattr(napari_viewer, "__wrapped__", napari_viewer)
        self.controller = None
        self.surface = ComboBox(label="surface", choices=self._surfaces)
        self.method = ComboBox(label="method", choices=_METHODS, value="parallel")
        self.centre = CheckBox(label="focus at centre", value=True)
        self.focus_u = FloatSpinBox(label="focus u", min=-1e6, max=1e6, step=0.01)
        self.focus_v = FloatSpinBox(label="focus v", min=-1e6, max=1e6, step=0.01)
        self.orient = ComboBox(label="orientation", choices=list(_ORIENTATIONS), value=_LEAST)
        self.phi = FloatSlider(label="φ (deg)", min=-90.0, max=90.0, value=0.0, step=1.0)
        self.eigen = Label(label="eigenvalues", value="–")
        self.dtheta = FloatSpinBox(label="Δθ (deg)", min=0.05, max=10.0, step=0.05, value=0.5)
        self.pixel_size = FloatSpinBox(
            label="pixel (mm), 0 = voxel", min=0.0, max=100.0, step=0.05, value=0.0
        )
        self.interpolation = ComboBox(
            label="interpolation", choices=[("nearest", 0), ("linear", 1)], value=1
        )
        self.thickness = FloatSpinBox(label="slab thickness", min=0.0, max=1e3, value=0.0)
        self.slab = ComboBox(label="slab mode", choices=["mean", "max", "min"], value="mean")
        self.offset = FloatSpinBox(label="offset", min=-1e3, max=1e3, value=0.0)
        self.channels = Select(label="other channels", choices=self._channels, value=[])
        self.run = PushButton(text="Flatten")
        self.clear_roi = PushButton(text="Clear ROI")
        self.report = Label(label="D", value="–")
        self.roi = Label(label="ROI", value="draw a closed shape on the ROI layer")
        super().__init__(
            widgets=[
                self.surface,
                self.method,
                self.centre,
                self.focus_u,
                self.focus_v,
                self.orient,
                self.phi,
                self.eigen,
                self.dtheta,
                self.pixel_size,
                self.interpolation,
                self.thickness,
                self.slab,
                self.offset,
                self.channels,
                self.run,
                self.report,
                self.roi,
                self.clear_roi,
            ]
        )
        self.run.changed.connect(self.flatten)
        self.phi.changed.connect(self._on_phi)
        self.clear_roi.changed.connect(self._on_clear_roi)
        self.surface.changed.connect(lambda *_: self.channels.reset_choices())
        for ev in (self.viewer.layers.events.inserted, self.viewer.layers.events.removed):
            ev.connect(lambda e: self.surface.reset_choices())
            ev.connect(lambda e: self.channels.reset_choices())

    def _surfaces(self, _widget=None) -> list:
        return [lk.layer for lk in links(self.viewer)]

    def _channels(self, _widget=None) -> list:
        """Single-channel 3D image layers other than the chosen surface's volume."""
        own = None
        if getattr(self, "surface", None) is not None and self.surface.value is not None:
            own = get_link(self.surface.value).volume_layer
        return [
            (ly.name, ly)
            for ly in self.viewer.layers
            if type(ly).__name__ == "Image" and not ly.rgb and ly.ndim == 3 and ly is not own
        ]

    def values(self) -> dict:
        """The :class:`~napari_curved_sections.FlattenSpec` fields the widget shows.

        Each control carries its field's name; only the fields that apply to the chosen
        method are given (``phi`` for parallel planes, ``reference``/``dtheta`` for
        radial planes, no focus for the ruled unroll).
        """
        method = self.method.value
        rotated = self.orient.value == _ROTATED
        out = {
            "method": method,
            "pixel_size": self.pixel_size.value or None,  # 0: the volume's voxel size
            "order": self.interpolation.value,
            "thickness": self.thickness.value,
            "slab": self.slab.value,
            "offset": self.offset.value,
        }
        if method != "ruled" and not self.centre.value:
            out["focus"] = (self.focus_u.value, self.focus_v.value)
        if method == "parallel":
            out["objective"] = _ORIENTATIONS[self.orient.value]
            if rotated:
                out["phi"] = self.phi.value
        if method == "radial":
            out["dtheta"] = self.dtheta.value
            if rotated:
                out["reference"] = self.phi.value
        return out

    def flatten(self, *_args):
        """Flatten the chosen surface with the widget's values (notification on error)."""
        if self.surface.value is None:
            _notify_error(ValueError("no surface: build a ruled or Coons surface first"))
            return None
        name = self.surface.value.name
        try:
            values = {k: v for k, v in self.values().items() if v is not None}
            channels = list(self.channels.value)
            # returns at once: the render runs in a worker, the layers come over a few
            # event-loop turns (ctl.wait() for a script)
            ctl = flatten_surface(
                self.viewer, self.surface.value, channels=channels, asynchronous=True, **values
            )
        except ValueError as exc:
            say(self.viewer, f"{name}: not flattened — {exc}")
            _notify_error(exc)
            return None
        if ctl is not self.controller:
            ctl.events.rendered.connect(self._on_rendered)
            ctl.events.roi.connect(self._on_roi)
            self.controller = ctl
        _follow_render(self.viewer, ctl, name, values["method"])
        return ctl

    def _on_phi(self, value) -> None:
        ctl = self.controller
        if ctl is None or self.orient.value != _ROTATED:
            return
        try:
            ctl.set_angle(value)
        except ValueError as exc:
            _notify_error(exc)

    def _on_clear_roi(self, *_args) -> None:
        if self.controller is not None:
            self.controller.clear_roi()

    def _on_rendered(self, event=None) -> None:
        r = self.controller.result
        if r.plane is not None:
            self.eigen.value = ", ".join(f"{x:.4g}" for x in r.plane.eigenvalues)
        else:
            self.eigen.value = "– (not a parallel-planes view)"
        folded = f"; {r.n_flipped} folded" if r.n_flipped else ""
        self.report.value = f"mean {r.distortion.mean:.4f}, max {r.distortion.max:.3f}{folded}"

    def _on_roi(self, event) -> None:
        rep = event.value
        b, a = rep["before"], rep["after"]
        self.roi.value = (
            f"ROI {b['roi']:.4f} → {a['roi']:.4f}; surface {b['surface']:.4f} → {a['surface']:.4f}"
        )


def _follow_render(viewer, ctl, name: str, method: str) -> None:
    """A progress bar and a status line until ``ctl``'s requested frame is on screen (or
    failed)."""
    from napari.utils import progress

    say(viewer, f"flattening {name} ({method})…")
    bar = progress(total=0, desc=f"flattening {name} ({method})")

    def finish(event=None) -> None:
        if event is not None and getattr(event, "type", "") == "rendered" and event.value.preview:
            return  # a drag frame: not yet
        ctl.events.rendered.disconnect(finish)
        ctl.events.failed.disconnect(finish)
        bar.close()
        failed = event is not None and getattr(event, "type", "") == "failed"
        say(viewer, f"{name}: " + ("not flattened" if failed else f"flat view ready ({method})"))

    ctl.events.rendered.connect(finish)
    ctl.events.failed.connect(finish)
