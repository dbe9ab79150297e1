"""Missing chunk files in a zarr volume (methods §11): zarr omits chunks equal to the fill
value, so a sparse array written by zarr itself is valid; an interrupted copy lacks chunks
of data and must not give an all-fill image with exit 0."""

import shutil

import numpy as np
import pytest
import tifffile
import zarr

from napari_curved_sections.cli import EXIT_OK, EXIT_OUTSIDE, main
from napari_curved_sections.io import Document, open_volume, save_document


def _doc(path):
    a = [[10.0, 4.0, 4.0], [10.0, 28.0, 4.0]]
    b = [[10.0, 4.0, 28.0], [10.0, 28.0, 28.0]]
    data = {"format": "napari-curved-sections", "version": 1, "units": "pixel",
            "curves": [{"name": "a", "points": a}, {"name": "b", "points": b}],
            "surfaces": [{"name": "sheet", "type": "coons", "curves": ["a", "b"],
                          "flatten": {"method": "parallel", "pixel_size": 1.0}}]}  # fmt: skip
    save_document(Document.from_data(data), path)
    return str(path)


def _volume(path, data):
    z = zarr.create_array(str(path), shape=data.shape, chunks=(8, 8, 8), dtype=data.dtype)
    z[...] = data  # zarr 3: chunks equal to the fill value (0) are not written
    return path


def _run(tmp_path, vol, *extra):
    out = tmp_path / "out"
    shutil.rmtree(out, ignore_errors=True)
    code = main(["flatten", _doc(tmp_path / "d.curved.json"), str(vol), "--out", str(out),
                 "--no-mesh", "--quiet", *extra])  # fmt: skip
    return code, out / "sheet"


def test_a_sparse_zarr_written_by_zarr_reads_as_written_with_fill(tmp_path, capsys):
    data = np.zeros((24, 32, 32), np.uint16)
    data[8:16, 8:24, 0:16] = 700  # half the sheet's chunks hold data, the rest are omitted
    vol = _volume(tmp_path / "sparse.zarr", data)
    assert len(list((vol / "c").rglob("*"))) < 4 * 4 * 3 + 12  # some chunks were omitted
    code, _ = _run(tmp_path, vol)  # absent chunks: not assumed to be fill unasked
    assert (
        code == EXIT_OUTSIDE and "--missing-chunks fill if it is sparse" in capsys.readouterr().err
    )
    code, sheet = _run(tmp_path, vol, "--missing-chunks", "fill")
    err = capsys.readouterr().err
    assert code == EXIT_OK, err
    assert "read as the fill value (--missing-chunks fill)" in err
    img = tifffile.imread(sheet / "image.tif")
    assert (img == 700).any() and (img == 0).any()  # as written: data and fill


def test_an_interrupted_copy_is_an_error_naming_the_absent_chunks(tmp_path, capsys):
    data = np.full((24, 32, 32), 500, np.uint16)  # every chunk holds data: all written
    vol = _volume(tmp_path / "copy.zarr", data)
    for f in sorted((vol / "c" / "1").rglob("*"))[:6]:  # the copy stopped part-way
        if f.is_file():
            f.unlink()
    code, _ = _run(tmp_path, vol)
    err = capsys.readouterr().err
    assert code == EXIT_OUTSIDE
    lines = [ln for ln in err.splitlines() if "absent" in ln]
    assert len(lines) == 1 and lines[0].startswith("error: surface 'sheet' read ")
    assert "copy.zarr" in lines[0] and "c/1/" in lines[0] and "--missing-chunks fill" in lines[0]


def test_a_complete_zarr_reports_nothing(tmp_path, capsys):
    vol = _volume(tmp_path / "full.zarr", np.full((24, 32, 32), 9, np.uint8))
    code, _ = _run(tmp_path, vol)
    assert code == EXIT_OK and "absent" not in capsys.readouterr().err


@pytest.mark.parametrize("fmt", [2, 3])
def test_missing_chunks_are_counted_once_each_by_the_reader(tmp_path, fmt):
    path = tmp_path / "v.zarr"
    z = zarr.create_array(str(path), shape=(16, 16, 16), chunks=(8, 8, 8), dtype="f4",
                          zarr_format=fmt)  # fmt: skip
    z[:8] = 1.0  # the 4 chunks of z >= 8 are all fill: not written
    vol = open_volume(path)
    assert vol.missing_chunks.count == 0  # nothing read yet
    np.testing.assert_array_equal(vol.levels[0][8:].compute(), 0.0)
    vol.levels[0].compute()
    assert vol.missing_chunks.count == 4
