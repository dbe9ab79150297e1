"""The first-use warm-up process with napari's own kernels too.

``python -m napari_curved_sections.plugin.warmup`` is
:mod:`napari_curved_sections._warmup` plus a ``napari-shapes`` stage: napari compiles the
numba kernels of its Shapes layers (triangulation) on the first Shapes layer, 1.7 s of
the first Flatten's stall on an empty cache (measured, issue 15), since the flat view
adds Shapes layers. Importing this module registers the stage, so the plugin's
background process runs this module.
"""

from __future__ import annotations

import sys

from .. import _warmup

#: The stage a flat view needs besides the core's.
NAPARI_SHAPES = "napari-shapes"


def warm_napari_shapes() -> None:
    """Compile napari's Shapes-layer kernels into numba's cache."""
    from napari.layers.shapes import _accelerated_triangulate_dispatch as tri

    tri.warmup_numba_cache()


_warmup.register(NAPARI_SHAPES, warm_napari_shapes, __name__)

if __name__ == "__main__":  # pragma: no cover - the background process
    sys.exit(_warmup.main())
