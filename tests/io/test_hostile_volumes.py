"""Hostile volume files end in one clear ValueError, never in a hang or a huge allocation:
FIFOs in place of zarr chunks, pyramids of 100 000 levels, a tiny .zarray declaring a
billion chunks, oversized zarr metadata and NIfTI header extensions. (The DICOM rows —
FIFOs in a folder, deflate bombs, one graph layer per series, slices with their own pixel
description — are in test_dicom_frames.py.)"""

import json
import os
import subprocess
import sys

import nibabel as nib
import numpy as np
import pytest
import zarr

from napari_curved_sections.io import open_volume
from napari_curved_sections.io.volumes import nifti as nifti_mod
from napari_curved_sections.io.volumes import ome_zarr as zarr_mod


def _run(code: str, timeout: float = 120.0):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, env=env
    )


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_a_fifo_as_a_zarr_chunk_is_refused_not_read(tmp_path):
    path = tmp_path / "v.zarr"
    z = zarr.create_array(str(path), shape=(8, 8, 8), chunks=(4, 8, 8), dtype="f4")
    z[...] = 1.0
    chunk = path / "c" / "1" / "0" / "0"
    chunk.unlink()
    os.mkfifo(chunk)
    code = (
        "from napari_curved_sections.io import open_volume\n"
        f"v = open_volume({str(path)!r})\n"
        "try:\n    v.levels[0].compute()\nexcept ValueError as e:\n    print('refused:', e)\n"
    )
    out = _run(code)  # a blocking open would hit the timeout
    assert out.returncode == 0, out.stderr
    assert "refused:" in out.stdout and "c/1/0/0 is not a regular file" in out.stdout


def test_a_pyramid_of_100000_levels_is_refused(tmp_path):
    path = tmp_path / "many.zarr"
    root = zarr.open_group(str(path), mode="w", zarr_format=2)
    root.create_array("0", shape=(4, 4, 4), dtype="u1")
    datasets = [{"path": "0"}] * 100_000
    axes = [{"name": n, "type": "space", "unit": "millimeter"} for n in "zyx"]
    root.attrs["multiscales"] = [{"version": "0.4", "axes": axes, "datasets": datasets}]
    with pytest.raises(ValueError, match=r"lists 100000 datasets.*more than 32"):
        open_volume(path)


def test_a_tiny_zarray_declaring_a_billion_chunks_opens_lazily(tmp_path):
    path = tmp_path / "big.zarr"
    path.mkdir()
    meta = {"zarr_format": 2, "shape": [10**9, 40, 40], "chunks": [1, 40, 40], "dtype": "<f4",
            "compressor": None, "fill_value": 0, "order": "C", "filters": None}  # fmt: skip
    (path / ".zarray").write_text(json.dumps(meta))
    assert (path / ".zarray").stat().st_size < 300
    vol = open_volume(path)
    assert vol.shape == (10**9, 40, 40)
    assert np.prod(vol.levels[0].numblocks) <= zarr_mod.MAX_DASK_CHUNKS
    np.testing.assert_array_equal(vol.levels[0][10:12, :2, :2].compute(), 0.0)


def test_oversized_zarr_metadata_is_refused(tmp_path, monkeypatch):
    path = tmp_path / "v.zarr"
    z = zarr.create_array(str(path), shape=(4, 4, 4), chunks=(4, 4, 4), dtype="u1")
    z.attrs["padding"] = "x" * 5000
    monkeypatch.setattr(zarr_mod, "MAX_METADATA_BYTES", 4096)
    with pytest.raises(ValueError, match=r"zarr.json is .* MiB, more than"):
        open_volume(path)


@pytest.mark.parametrize("name", ["ext.nii", "ext.nii.gz"])
def test_a_huge_nifti_header_extension_is_refused_before_it_is_read(tmp_path, monkeypatch, name):
    img = nib.Nifti1Image(np.zeros((4, 5, 6), np.int16), np.eye(4))
    img.header.extensions.append(nib.nifti1.Nifti1Extension(0, b"x" * (2 * 2**20)))
    nib.save(img, tmp_path / name)
    assert open_volume(tmp_path / name).shape == (6, 5, 4)  # fine under the default bound
    monkeypatch.setattr(nifti_mod, "MAX_HEADER_BYTES", 2**20)
    with pytest.raises(ValueError, match=r"vox_offset.*header extensions, more than 1 MiB"):
        open_volume(tmp_path / name)
