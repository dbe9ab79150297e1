"""A layer the user adds takes the scene's unit, with or without the panel open (issue 22):
after File ▸ Open Sample, after opening a scan with the plugin's reader, after a console call."""

import importlib.resources

import numpy as np

from napari_curved_sections.plugin import viewer_api as api

PLUGIN = "napari-curved-sections"
ANATOMICAL = str(importlib.resources.files("nibabel") / "tests" / "data" / "anatomical.nii")


def _units(layer):
    return {str(u) for u in layer.units}


def test_a_points_layer_after_open_sample_is_in_mm(viewer):
    viewer.open_sample(PLUGIN, "phantom_small")  # what File ▸ Open Sample calls
    assert _units(viewer.layers["phantom CT"]) == {"millimeter"}
    points = viewer.add_points()
    assert _units(points) == {"millimeter"}
    assert viewer.layers.extent.units is not None  # no "Inconsistent units across layers"


def test_a_points_layer_after_opening_a_scan_is_in_mm(viewer):
    viewer.open(ANATOMICAL, plugin=PLUGIN)
    assert len(viewer.layers) == 1
    assert _units(viewer.add_points(ndim=3)) == {"millimeter"}


def test_console_call_layers_and_user_layers_share_the_unit(viewer):
    vol = viewer.add_image(np.zeros((8, 16, 16), np.float32), units="um", name="cells")
    curve = api.add_marker_curve(viewer, name="c")  # the plugin meets the viewer here
    assert _units(curve) == {"micrometer"}
    labels = viewer.add_labels(np.zeros((8, 16, 16), np.uint8))
    assert _units(labels) == {"micrometer"}
    own = viewer.add_image(np.zeros((4, 4, 4)), units="mm")  # a unit of its own is kept
    assert _units(own) == {"millimeter"} and _units(vol) == {"micrometer"}


def test_mixed_scenes_are_left_alone(viewer):
    viewer.add_image(np.zeros((4, 4, 4)), units="mm")
    viewer.add_image(np.zeros((4, 4, 4)), units="um")
    api.curve_manager(viewer)
    assert _units(viewer.add_points(ndim=3)) == {"pixel"}  # no one unit to adopt
