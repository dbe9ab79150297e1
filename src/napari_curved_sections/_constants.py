"""Names shared by the plugin layer: the layer-metadata key, roles and defaults.

Everything the plugin stores on a napari layer lives under one namespaced key,
``layer.metadata[METADATA_KEY]``, as a versioned model (see ``plugin.metadata``). The
sample data writes the same key and role strings.
"""

from __future__ import annotations

#: the one key under which every layer's plugin metadata lives
METADATA_KEY = "napari_curved_sections"

#: ``role`` values of the metadata models
ROLE_VOLUME = "volume"
ROLE_MARKER_CURVE = "marker_curve"
ROLE_CURVE_DISPLAY = "curve_display"
ROLE_SLICE_CROSSINGS = "slice_crossings"
ROLE_SURFACE = "surface"
ROLE_FLAT_VIEW = "flat_view"

#: version of the metadata models written by this release
METADATA_VERSION = 1

#: name of the shared layer marking where curves cross the current slice
CROSSINGS_LAYER_NAME = "curve × slice"
