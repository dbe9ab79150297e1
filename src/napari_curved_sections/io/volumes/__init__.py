"""Volumes opened lazily with their geometry: :func:`open_volume` and its format modules.

``open_volume(path)`` (:mod:`.dispatch`) accepts

* NIfTI ``.nii`` / ``.nii.gz`` (:mod:`.nifti`: nibabel, lazy, sform/qform, 4D frames);
* a DICOM series folder or a DICOM file (:mod:`.dicom`: pydicom, sorted along the slice
  normal, LPS → RAS);
* a zarr array or OME-Zarr group (:mod:`.ome_zarr`: ``.zarr`` directory, read with
  :func:`dask.array.from_zarr`; OME-NGFF 0.4 and 0.5 ``multiscales`` give the pyramid
  levels, the ``scale``, the ``translation`` and the axis units of level 0);
* a TIFF (:mod:`.tiff`: ``tifffile.imread(aszarr=True)``, chunk-wise, never loaded whole;
  ImageJ ``spacing`` and the resolution tags give the scale);
* a ``.npy`` file (:mod:`.npy`: memory-mapped, no pickles) or a built-in sample
  ``sample:phantom_small`` / ``sample:phantom_large`` / ``sample:phantom_colour``
  (:mod:`.sample`).

What a path is, is decided once, in :mod:`.detect` (the napari reader asks it too). Every
format returns an :class:`~.opened.OpenedVolume`: lazy levels and the full data index →
world ``(z, y, x)`` affine, world = RAS reversed, ``(S, A, R)`` mm (:mod:`.geometry`).
Nothing here imports napari; nibabel and pydicom are imported only when such a file is
opened.
"""

from .detect import volume_kind
from .dispatch import open_volume
from .opened import OpenedVolume
from .sample import SAMPLES

__all__ = ["SAMPLES", "OpenedVolume", "open_volume", "volume_kind"]
