"""The first-use warm-up process with napari's own kernels too.

``python -m napari_curved_sections.plugin.warmup`` is
:mod:`napari_curved_sections._warmup` plus a ``napari-shapes`` stage: napari compiles the
numba kernels of its Shapes layers (triangulation) on the first Shapes layer, 1.7 s of
the first Flatten's stall on an empty cache (measured, issue 15), since the flat view
adds Shapes layers; and a ``matplotlib-fonts`` stage: matplotlib builds its font cache on
first import (28 s measured on this machine, issue 23), which the cross-section panel's
lumen plot would otherwise do on the UI thread. Importing this module registers the
stages, so the plugin's background process runs this module.
"""

from __future__ import annotations

import sys

from .. import _warmup

#: The stage a flat view needs besides the core's.
NAPARI_SHAPES = "napari-shapes"


def warm_napari_shapes() -> None:
    """Compile napari's Shapes-layer kernels into numba's cache.

    napari's own ``warmup_numba_cache`` skips the edge-mesh kernel when numba
    triangulates the edges (its default), so the first path (a curve's spline display)
    compiled it on the UI thread: 19.5 s at load 7 (issue 23). It is compiled here too,
    for the C-ordered float32 vertices napari passes it (a few seconds of CPU). The face
    kernels of polygons and ellipses (``is_convex``, ``normalize_vertices_and_edges``,
    about 8 s) are left to the first polygon drawn.
    """
    import numpy as np
    from napari.layers.shapes import _accelerated_triangulate_dispatch as tri

    tri.warmup_numba_cache()
    kernels = tri._accelerated_triangulate_numba
    if kernels is not None:  # None: napari without numba, nothing to compile
        path = np.array([[0, 0], [1, 1], [0, 1], [1, 0]], dtype=np.float32)
        kernels.generate_2D_edge_meshes(path, False)


def warm_matplotlib_fonts() -> None:
    """Build matplotlib's per-user font cache (a no-op when it exists)."""
    import matplotlib.font_manager  # noqa: F401  (importing it builds the cache)


#: The lumen plot's font cache.
MATPLOTLIB_FONTS = "matplotlib-fonts"

_warmup.register(NAPARI_SHAPES, warm_napari_shapes, __name__)
_warmup.register(MATPLOTLIB_FONTS, warm_matplotlib_fonts, __name__)

if __name__ == "__main__":  # pragma: no cover - the background process
    sys.exit(_warmup.main())
