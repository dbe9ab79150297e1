"""Texture extraction over chunked volumes (SPEC §5): sampling, rasterizing, atlases.

No napari, Qt or magicgui import here: this is console API. Coordinates are napari world
``(z, y, x)``; volumes are numpy, dask or zarr arrays, 3D or 4D channels-last.
"""

from .points import sample

__all__ = ["sample"]
