"""Persistence and exports (no GUI imports).

* :mod:`.document` — the versioned ``*.curved.json`` document of surface definitions,
  validated on load (:class:`DocumentError` for anything malformed or hostile);
* :mod:`.convert` — documents from/to live curves and surfaces, the phantom sample session;
* :mod:`.recipe` — run a document's flattening definition (flat mesh, flat image);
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

__all__ = [
    "CoonsSpec",
    "CurveSpec",
    "Document",
    "DocumentError",
    "FlattenSpec",
    "RuledSpec",
    "document_for_phantom",
    "document_from_objects",
    "load_document",
    "save_document",
]
