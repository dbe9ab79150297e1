"""Add-mode clicks in 3D land on the volume's plane where the view ray crosses it."""

from types import SimpleNamespace

import numpy as np
from _plugin_refs import SCALE, TRANSLATE, make_volume

from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin.plane_click import _plane_add


def _click(layer, position, direction):
    """Drive the layer's add-mode callback with a press and a release at one spot."""
    event = SimpleNamespace(
        type="mouse_press", pos=np.array([10.0, 10.0]), position=position,
        view_direction=direction, handled=False,
    )  # fmt: skip
    gen = _plane_add(layer, event)
    next(gen)
    event.type = "mouse_release"
    try:
        next(gen)
    except StopIteration:
        pass


def _scene(viewer, depiction):
    vol = viewer.add_image(make_volume(), scale=SCALE, translate=TRANSLATE, name="vol")
    viewer.dims.ndisplay = 3
    vol.depiction = depiction
    vol.plane.normal = (1.0, 0.0, 0.0)
    vol.plane.position = (12.0, 20.0, 24.0)  # data: world z = 5 + 2 * 12 = 29
    curve = api.add_marker_curve(viewer, None, name="c")
    assert curve.mode == "add" and _plane_add in curve.mouse_drag_callbacks
    return vol, curve


def test_click_lands_on_the_plane(viewer):
    _, curve = _scene(viewer, "plane")
    start = np.array([80.0, 3.0, 7.0])
    direction = np.array([-0.8, 0.36, 0.48])  # unit, pointing down through the plane
    _click(curve, start, direction)
    (pt,) = np.asarray(curve.data)
    assert abs(pt[0] - 29.0) < 1e-9  # on the plane
    t = (80.0 - 29.0) / 0.8  # where the ray reaches z = 29
    np.testing.assert_allclose(pt, start + t * direction, atol=1e-9)


def test_volume_rendering_says_so_and_adds_nothing(viewer, notifications):
    _, curve = _scene(viewer, "volume")
    _click(curve, np.array([80.0, 3.0, 7.0]), np.array([-1.0, 0.0, 0.0]))
    assert len(curve.data) == 0
    assert any("plane" in m for m in notifications["info"])


def test_two_d_click_is_napari_add(viewer):
    _, curve = _scene(viewer, "plane")
    viewer.dims.ndisplay = 2
    _click(curve, np.array([29.0, 10.0, 12.0]), None)
    np.testing.assert_allclose(np.asarray(curve.data), [[29.0, 10.0, 12.0]])
