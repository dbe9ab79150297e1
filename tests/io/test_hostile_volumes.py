"""Hostile volume files end in one clear ValueError, never in a hang or a huge allocation:
FIFOs in place of zarr chunks, pyramids of 100 000 levels, a tiny .zarray declaring a
billion chunks, oversized zarr metadata and NIfTI header extensions. (The DICOM rows —
FIFOs in a folder, deflate bombs, one graph layer per series, slices with their own pixel
description — are in test_dicom_frames.py.)"""

import itertools
import json
import os
import subprocess
import sys
import tempfile

import nibabel as nib
import numpy as np
import pytest
import zarr
from hypothesis import given, settings
from hypothesis import strategies as st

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


def _multi_member_nii_gz(path, data, members, *, declare=None):
    """A .nii.gz written as ``members`` gzip members (header first), as pigz / cat do."""
    import gzip

    img = nib.Nifti1Image(data, np.eye(4))
    img.header.set_data_dtype(data.dtype)
    hdr = img.header.copy()
    if declare is not None:
        hdr.set_data_shape(declare)
    hdr["vox_offset"] = 352
    raw = hdr.binaryblock + b"\0" * 4
    body = data.tobytes(order="F")
    cuts = np.linspace(0, len(body), members + 1).astype(int)
    with open(path, "wb") as fh:
        fh.write(gzip.compress(raw))
        for a, b in itertools.pairwise(cuts):
            fh.write(gzip.compress(body[a:b]))


@settings(max_examples=8, deadline=None)
@given(members=st.integers(1, 5), frame=st.sampled_from([None, 0, 2, "all"]))
def test_a_multi_member_nii_gz_reads_right_in_one_pass(members, frame):
    rng = np.random.default_rng(members)
    data = rng.integers(-500, 500, (7, 6, 5, 3)).astype(np.int16)
    if frame is None:
        data = data[..., 0]
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "v.nii.gz")
        _multi_member_nii_gz(path, data, members)
        vol = open_volume(path, frame=frame)
        passes = []
        real = nifti_mod._GzipData._read
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(nifti_mod._GzipData, "_read", lambda self: passes.append(1) or real(self))
            arr = vol.levels[0]
            last, first = arr[-1:].compute(), arr[:1].compute()  # a backward seek
            whole = arr.compute()
    assert len(passes) == 1  # read once, never restarted from the first byte
    want = data.T if frame in (None, "all") else data[..., frame].T  # (T,) K, J, I
    np.testing.assert_array_equal(whole, want)
    np.testing.assert_array_equal(last, want[-1:])
    np.testing.assert_array_equal(first, want[:1])


def test_a_nii_gz_declaring_more_than_the_budget_is_refused_before_reading(tmp_path):
    from napari_curved_sections._budget import output_budget

    path = tmp_path / "big.nii.gz"
    _multi_member_nii_gz(path, np.zeros((64, 64, 64), np.int16), 4)  # 512 KiB of data
    with output_budget(256 * 1024):
        with pytest.raises(ValueError, match=r"big\.nii\.gz: its data take 512 KiB, more than "
                           r"the memory budget of 256 KiB.*gunzip it to \.nii"):  # fmt: skip
            open_volume(path)
    assert open_volume(path).shape == (64, 64, 64)  # fits the default budget


def test_a_nii_gz_declaring_more_than_deflate_can_hold_is_refused_up_front(tmp_path):
    path = tmp_path / "lying.nii.gz"
    # 4 KiB of data, a header declaring 1024^3 int16 (2 GiB): no gzip of this size holds it
    _multi_member_nii_gz(path, np.zeros((16, 16, 8), np.int16), 3, declare=(1024,) * 3)
    with pytest.raises(ValueError, match=r"lying\.nii\.gz: truncated \.nii\.gz: the header "
                       r"declares 2 GiB of data"):  # fmt: skip
        open_volume(path)


def test_a_truncated_multi_member_nii_gz_is_one_error_at_the_first_read(tmp_path):
    path = tmp_path / "cut.nii.gz"
    _multi_member_nii_gz(path, np.ones((40, 40, 40), np.int16), 3)
    blob = path.read_bytes()
    path.write_bytes(blob[: len(blob) * 2 // 3])
    vol = open_volume(path)
    with pytest.raises(ValueError, match=r"cut\.nii\.gz: (truncated|cannot read the data)"):
        vol.levels[0].compute()


MNI = "/work/shared/data/mni152_gm_1mm.nii.gz"


@pytest.mark.skipif(not os.path.exists(MNI), reason="needs the shared MNI volume")
def test_a_nii_gz_damaged_mid_stream_is_an_error_when_read_not_wrong_data(tmp_path):
    gz = open(MNI, "rb").read()
    path = tmp_path / "damaged.nii.gz"
    path.write_bytes(gz[:5000] + bytes(3000) + gz[8000:])  # decodes, to the wrong length
    vol = open_volume(path)
    with pytest.raises(ValueError, match=r"damaged\.nii\.gz: cannot read the data.*CRC"):
        vol.levels[0].compute()
