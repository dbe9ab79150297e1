"""Volume files with broken metadata: one clear message."""

import os
import tempfile

import numpy as np
import pytest
import tifffile
from hypothesis import given, settings
from hypothesis import strategies as st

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


_AXES = {"t": "time", "c": "channel", "z": "space", "y": "space", "x": "space"}


def _ome(path, shape, names, scale_len=None):
    import zarr

    root = zarr.open_group(str(path), mode="w", zarr_format=3)
    root.create_array("0", shape=shape, dtype="u1")
    axes = [{"name": n, "type": _AXES[n]} for n in names]
    ct = [{"type": "scale", "scale": [1.0] * (len(names) if scale_len is None else scale_len)}]
    ms = [{"axes": axes, "datasets": [{"path": "0", "coordinateTransformations": ct}]}]
    root.attrs["ome"] = {"version": "0.5", "multiscales": ms}


@settings(max_examples=12, deadline=None)
@given(ndim=st.integers(3, 5), n_axes=st.integers(3, 5))
def test_ome_axes_disagreeing_with_the_array_rank_are_one_error_naming_the_file(ndim, n_axes):
    shape = (1, 3, 6, 7, 8)[5 - ndim :]
    names = "tczyx"[5 - n_axes :]
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "v.ome.zarr")
        _ome(path, shape, names)
        if ndim == n_axes:
            assert open_volume(path).shape[:3] == (6, 7, 8)
        else:
            with pytest.raises(ValueError) as err:
                open_volume(path)
            msg = str(err.value)
            assert "\n" not in msg and repr(path) in msg
            assert f"{ndim}D array but the multiscales metadata lists {n_axes} axes" in msg


def test_an_ome_scale_of_the_wrong_length_is_one_error_naming_the_file(tmp_path):
    path = tmp_path / "v.ome.zarr"
    _ome(path, (6, 7, 8), "zyx", scale_len=2)
    with pytest.raises(ValueError, match=r"v\.ome\.zarr.*3D array but its scale has 2 entries"):
        open_volume(path)
