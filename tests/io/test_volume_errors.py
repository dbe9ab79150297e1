"""Volume files with broken metadata: one clear message."""

import numpy as np
import pytest
import tifffile

from napari_curved_sections.io.volumes import open_volume


# ---- readers ------------------------------------------------------------------------------
def test_tiff_with_negative_imagej_spacing_is_refused(tmp_path):
    path = tmp_path / "v.tif"
    tifffile.imwrite(path, np.zeros((4, 5, 6), np.uint8), imagej=True, metadata={"spacing": -2.0})
    with pytest.raises(ValueError, match=r"voxel size \[-2.0, 1.0, 1.0\].*> 0"):
        open_volume(path)


def test_broken_ome_metadata_is_a_clear_message(tmp_path):
    import zarr

    root = zarr.open_group(str(tmp_path / "v.ome.zarr"), mode="w", zarr_format=3)
    root.create_array("0", shape=(4, 4, 4), dtype="f4")
    root.attrs["ome"] = {"version": "0.5", "multiscales": [{"axes": [], "datasets": [{}]}]}
    with pytest.raises(ValueError, match="malformed OME-Zarr multiscales metadata"):
        open_volume(tmp_path / "v.ome.zarr")
