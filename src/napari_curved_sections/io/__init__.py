"""Persistence and exports (no GUI imports).

* :mod:`.document` — the versioned ``*.curved.json`` document of surface definitions,
  validated on load (:class:`DocumentError` for anything malformed or hostile);
* :mod:`.convert` — documents from/to live curves and surfaces, the phantom sample session;
* :mod:`.volumes` — :func:`open_volume`: NIfTI, DICOM, OME-Zarr, zarr, TIFF, ``.npy``
  opened lazily with their data index → world ``(z, y, x)`` affine, one module per format
  (:mod:`.volumes.nifti`, :mod:`.volumes.dicom`, … ; :mod:`.volumes.geometry`: world = RAS
  reversed, ``(S, A, R)`` mm; :mod:`.volumes.detect`: what a path holds);
* :mod:`.export` — flat-view exports (TIFF / OME-Zarr image, distortion and pixel → 3D
  coordinate maps) and :mod:`.mesh` — surface meshes (PLY, OBJ).
"""

from .convert import document_for_phantom, document_from_objects
from .document import (
    CoonsSpec,
    CurveSpec,
    Document,
    DocumentError,
    FlattenSpec,
    RuledSpec,
    load_document,
    save_document,
)
from .export import distortion_map, export_flat_view, write_ome_zarr, write_tiff
from .mesh import flat_image_texcoords, read_ply, write_obj, write_ply
from .volumes import OpenedVolume, open_volume

__all__ = [
    "CoonsSpec",
    "CurveSpec",
    "Document",
    "DocumentError",
    "FlattenSpec",
    "OpenedVolume",
    "RuledSpec",
    "distortion_map",
    "document_for_phantom",
    "document_from_objects",
    "export_flat_view",
    "flat_image_texcoords",
    "load_document",
    "open_volume",
    "read_ply",
    "save_document",
    "write_obj",
    "write_ome_zarr",
    "write_ply",
    "write_tiff",
]
