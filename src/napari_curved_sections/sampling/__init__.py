"""Texture extraction over chunked volumes (methods §5): sampling, rasterizing, atlases.

No napari, Qt or magicgui import here: this is console API. Coordinates are napari world
``(z, y, x)``; volumes are numpy, dask or zarr arrays, 3D or 4D channels-last; flat
coordinates are ``(row, col)`` of the flat image.

Modules: :mod:`.transforms` (world → voxel, validators), :mod:`.chunks` (touched chunks,
batches, gathering), :mod:`.points` (``sample``), :mod:`.raster` (flat mesh → pixels),
:mod:`.texture` (``extract_texture``, ``FlatImage``), :mod:`.levels` (pyramids),
:mod:`.atlas` (``surface_texture``, ``texture_from_atlas``), :mod:`._kernels` (numba).
"""

from .atlas import SurfaceTexture, surface_texture, texture_from_atlas
from .chunks import ReadStats
from .points import sample
from .raster import Raster, rasterize
from .texture import FlatImage, extract_texture

__all__ = [
    "FlatImage",
    "Raster",
    "ReadStats",
    "SurfaceTexture",
    "extract_texture",
    "rasterize",
    "sample",
    "surface_texture",
    "texture_from_atlas",
]
