"""The flat view of a surface, linked to 3D: :class:`FlatViewController`.

Split by responsibility: :mod:`.controller` (rendering off the UI thread, drags, the
registry of live views), :mod:`.drawing` (the layers), :mod:`.picking` (both ways between
flat and 3D), :mod:`.tools` (ROI and measurement).

One controller owns a core :class:`~napari_curved_sections.flatview.FlatView` (surface of
a :class:`~.surfaces.SurfaceLink`, the volume of its Image layer) and the layers that
show it in a *flat* ``ViewerModel`` (the docked flat canvas, :mod:`.flat_canvas`):

===============  ==========  =========================================================
layer            type        content
===============  ==========  =========================================================
``<s> flat``     Image       the flattened texture, ``scale = pixel size`` (true scale bar)
``<s> D``        Image RGBA  distortion, gray (black = 1, white = max), folds in red
``<s> overlays`` Shapes      boundary and reference curve; distortion directions and
                             lines of distance preservation when toggled on
``<s> focus``    Points      the focus (drag it to re-flatten) and the last pick
``<s> ROI``      Shapes      draw a closed shape: re-flatten with the ROI-optimal plane
``<s> measure``  Shapes      draw lines/paths/shapes: lengths and areas on the surface
===============  ==========  =========================================================

Coordinates: flat ``(row, col)`` world units (the flat mesh's ``xy``); the flat canvas
shows flat point ``p`` at ``anchor + p`` (every layer is translated by ``anchor``), so
while the focus is dragged the new focus stays under the cursor. Each layer carries one
:class:`~.metadata.FlatViewMeta`.

Renders run in a napari thread worker, one at a time; requests made meanwhile are merged
(latest value of each setting wins) and results carry a generation number, so a stale
result is never drawn. Drag frames are ``FlatView.render(preview=True)`` (coarse steps,
atlas texture, no volume read); the release frame is the exact render.
"""

from .controller import FlatViewController, flat_view_of, measure_layer

__all__ = ["FlatViewController", "flat_view_of", "measure_layer"]
