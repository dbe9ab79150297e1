"""Curved cross-sections and distance-preserving flattening of 3D volumes.

The top-level namespace is the console API. It is pure numpy/scipy/numba/dask: importing it
never imports napari, Qt or magicgui (the plugin layer lives in ``_widgets``/``_qt`` and is
only loaded by napari through the manifest).

Data flow, one subpackage per stage::

    geometry  (marker curves, ruled / Coons / parametric surfaces)
      -> flatten   (flat meshes: ruled unroll, parallel / radial planes, distortion)
      -> sampling  (rasterize the flat mesh, read only the volume chunks it touches)
      -> measure   (lengths and areas drawn on a flat view, in 3D units)
      -> io        (the *.curved.json document, flat-view and mesh exports)
"""

# first: picks a writable numba cache directory before any kernel module is imported
from ._numba_cache import interrupted_command

try:
    from . import flatten, geometry, io, measure, sampling
    from .flatten import *  # noqa: F403
    from .geometry import *  # noqa: F403
    from .io import *  # noqa: F403
    from .measure import *  # noqa: F403
    from .sampling import *  # noqa: F403
except KeyboardInterrupt:
    interrupted_command()  # Ctrl-C while the command line tool is still importing
    raise

__version__ = "0.1.0"
__all__ = [*geometry.__all__, *flatten.__all__, *sampling.__all__, *io.__all__, *measure.__all__]
