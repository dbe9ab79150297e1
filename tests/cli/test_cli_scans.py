"""The batch CLI on real scans: NIfTI and DICOM geometry from the file, the document's
recorded geometry for files without one, surfaces that miss the volume, bad scans."""

import gzip
import importlib.resources
import json
import sys
from pathlib import Path

import nibabel as nib
import numpy as np
import pytest
import tifffile
from scipy.ndimage import map_coordinates

from napari_curved_sections.cli import EXIT_OUTSIDE, main
from napari_curved_sections.io import Document, open_volume, save_document
from napari_curved_sections.io.provenance import volume_spec

sys.path.insert(0, str(Path(__file__).parents[1] / "io"))
from _dicom_writer import write_series

MNI = "/work/shared/data/mni152_gm_1mm.nii.gz"
EXAMPLE4D = str(importlib.resources.files("nibabel") / "tests" / "data" / "example4d.nii.gz")


def _doc(path, rows, *, source_volume=None, pixel_size=1.0):
    """A document with one Coons sheet per pair of curves (world z, y, x)."""
    curves, surfaces = [], []
    for k, (a, b) in enumerate(rows):
        curves += [{"name": f"a{k}", "points": a}, {"name": f"b{k}", "points": b}]
        surfaces.append(
            {"name": f"sheet{k}", "type": "coons", "curves": [f"a{k}", f"b{k}"],
             "flatten": {"method": "parallel", "pixel_size": pixel_size}}
        )  # fmt: skip
    data = {"format": "napari-curved-sections", "version": 1, "units": "mm",
            "curves": curves, "surfaces": surfaces}  # fmt: skip
    if source_volume is not None:
        data["source_volume"] = source_volume.model_dump(exclude_none=True)
    save_document(Document.from_data(data), path)
    return path


# two sheets through the MNI brain (world = (S, A, R) mm)
BRAIN = (
    [[10.0, -60.0, -50.0], [30.0, -10.0, -55.0], [20.0, 40.0, -45.0]],
    [[15.0, -60.0, 50.0], [35.0, -10.0, 55.0], [25.0, 40.0, 45.0]],
)
FAR = ([[500.0, 0.0, -50.0], [520.0, 0.0, 0.0]], [[500.0, 0.0, 50.0], [520.0, 30.0, 0.0]])


def _floats(out):
    """The float samples of an integer volume's flat image (``image_float.tif``)."""
    return tifffile.imread(out / "image_float.tif")


def _reference(out, nifti):
    """image_float.tif against scipy on nibabel's own array at the exported world positions;
    image.tif holds the same values rounded, in the file's integer dtype."""
    img = nib.load(nifti)
    data = np.asarray(img.dataobj, dtype=np.float64)
    data = data[..., 0] if data.ndim == 4 else data
    got = _floats(out)
    stored = tifffile.imread(out / "image.tif")
    assert stored.dtype == img.get_data_dtype()
    np.testing.assert_array_equal(stored, np.rint(got))
    mask = tifffile.imread(out / "mask.tif").astype(bool)
    world = tifffile.imread(out / "coords.tif")[mask]
    ijk = nib.affines.apply_affine(np.linalg.inv(img.affine), world[:, ::-1])
    ref = map_coordinates(data, ijk.T, order=1, mode="constant")
    np.testing.assert_allclose(got[mask], ref, rtol=1e-6, atol=1e-6)
    return mask


def test_nifti_geometry_comes_from_the_file(tmp_path, capsys):
    doc = _doc(tmp_path / "brain.curved.json", [BRAIN])
    rc = main(["flatten", str(doc), MNI, "--out", str(tmp_path / "o"), "--json"])
    assert rc == 0, capsys.readouterr().err
    summary = json.loads(capsys.readouterr().out.splitlines()[0])
    assert summary["inside"] == pytest.approx(1.0)
    assert summary["chunks_read"] >= 1 and summary["bytes_read"] > 0
    mask = _reference(tmp_path / "o" / "sheet0", MNI)
    assert tifffile.imread(tmp_path / "o" / "sheet0" / "image.tif")[mask].max() > 100  # GM


def test_oblique_nifti_and_its_dicom_series(tmp_path, capsys):
    vol = open_volume(EXAMPLE4D)
    c = vol.affine @ np.r_[(np.asarray(vol.shape) - 1) / 2, 1.0]
    sheet = (
        [list(c[:3] + [-4, -30, -40]), list(c[:3] + [0, 0, -45]), list(c[:3] + [3, 30, -40])],
        [list(c[:3] + [-4, -30, 40]), list(c[:3] + [2, 0, 45]), list(c[:3] + [3, 30, 40])],
    )
    doc = _doc(tmp_path / "d.curved.json", [sheet])
    assert main(["flatten", str(doc), EXAMPLE4D, "--out", str(tmp_path / "n")]) == 0
    _reference(tmp_path / "n" / "sheet0", EXAMPLE4D)
    write_series(tmp_path / "dcm", vol.levels[0].compute(), vol.affine, modality="MR")
    assert main(["flatten", str(doc), str(tmp_path / "dcm"), "--out", str(tmp_path / "d")]) == 0
    a = _floats(tmp_path / "n" / "sheet0")
    b = _floats(tmp_path / "d" / "sheet0")
    np.testing.assert_allclose(a, b, atol=1e-3)
    # frame 1 differs from frame 0 and matches scipy on frame 1
    assert (
        main(["flatten", str(doc), EXAMPLE4D, "--frame", "1", "--out", str(tmp_path / "f")]) == 0
    )
    assert not np.allclose(a, _floats(tmp_path / "f" / "sheet0"))
    capsys.readouterr()


def test_frame_all_writes_one_flat_image_per_frame(tmp_path, capsys):
    import zarr

    vol = open_volume(EXAMPLE4D)
    c = vol.affine @ np.r_[(np.asarray(vol.shape) - 1) / 2, 1.0]
    sheet = (
        [list(c[:3] + [-4, -30, -40]), list(c[:3] + [3, 30, -40])],
        [list(c[:3] + [-4, -30, 40]), list(c[:3] + [3, 30, 40])],
    )
    doc = _doc(tmp_path / "d.curved.json", [sheet])
    args = ["flatten", str(doc), EXAMPLE4D, "--format", "tiff,zarr"]
    assert main([*args, "--frame", "all", "--out", str(tmp_path / "all")]) == 0
    stack = tifffile.imread(tmp_path / "all" / "sheet0" / "image.tif")
    assert stack.shape[0] == 2
    for k in range(2):
        assert main([*args, "--frame", str(k), "--out", str(tmp_path / f"f{k}")]) == 0
        one = tifffile.imread(tmp_path / f"f{k}" / "sheet0" / "image.tif")
        np.testing.assert_array_equal(stack[k], one)
    group = zarr.open_group(str(tmp_path / "all" / "sheet0" / "flat.ome.zarr"), mode="r")
    axes = group["image"].attrs["ome"]["multiscales"][0]["axes"]
    assert [a["name"] for a in axes] == ["t", "y", "x"] and axes[0]["type"] == "time"
    np.testing.assert_array_equal(group["image"]["0"][...], stack)
    capsys.readouterr()


def test_a_surface_outside_the_volume_is_reported_and_the_rest_written(tmp_path, capsys):
    doc = _doc(tmp_path / "two.curved.json", [BRAIN, FAR])
    rc = main(["flatten", str(doc), MNI, "--out", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    assert rc == EXIT_OUTSIDE != 0
    assert len(out.splitlines()) == 2  # both summaries printed, both written
    assert (tmp_path / "o" / "sheet0" / "image.tif").exists()
    assert (tmp_path / "o" / "sheet1" / "image.tif").exists()
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: surface 'sheet1' misses the volume")
    assert "100.0% of its pixels lie outside" in lines[0]
    # --min-inside 0 accepts it
    assert main(["flatten", str(doc), MNI, "--out", str(tmp_path / "p"), "--min-inside", "0"]) == 0


def test_files_without_geometry_use_the_recorded_affine(tmp_path, capsys):
    vol = open_volume(MNI)
    npy = tmp_path / "mni.npy"
    np.save(npy, vol.levels[0].compute())
    spec = volume_spec(MNI, vol.affine, vol.shape, "uint8", "mm", document=tmp_path / "x.json")
    doc = _doc(tmp_path / "rec.curved.json", [BRAIN], source_volume=spec)
    assert main(["flatten", str(doc), str(npy), "--out", str(tmp_path / "o")]) == 0
    _reference(tmp_path / "o" / "sheet0", MNI)
    # without the record the .npy is 1 voxel = 1 mm at the origin: the sheet misses
    bare = _doc(tmp_path / "bare.curved.json", [BRAIN])
    assert main(["flatten", str(bare), str(npy), "--out", str(tmp_path / "b")]) == EXIT_OUTSIDE
    # a NIfTI whose geometry differs from the record: a warning naming the difference
    moved = vol.affine.copy()
    moved[:3, 3] += 5.0
    spec2 = volume_spec(MNI, moved, vol.shape, "uint8", "mm")
    doc2 = _doc(tmp_path / "moved.curved.json", [BRAIN], source_volume=spec2)
    capsys.readouterr()
    assert main(["flatten", str(doc2), MNI, "--out", str(tmp_path / "m")]) == 0
    err = capsys.readouterr().err
    assert "warning:" in err and "origin" in err


def test_bad_scans_give_one_error_line_and_status_2(tmp_path, cli_error):
    doc = _doc(tmp_path / "brain.curved.json", [BRAIN])
    o = tmp_path / "o"
    raw = gzip.decompress(Path(MNI).read_bytes())
    (tmp_path / "trunc.nii").write_bytes(raw[: len(raw) // 2])
    assert "truncated NIfTI" in cli_error(["flatten", doc, tmp_path / "trunc.nii", "--out", o])
    (tmp_path / "trunc.nii.gz").write_bytes(Path(MNI).read_bytes()[:200_000])
    assert "trunc.nii.gz" in cli_error(["flatten", doc, tmp_path / "trunc.nii.gz", "--out", o])
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "a.txt").write_text("hello")
    assert "no DICOM images" in cli_error(["flatten", doc, tmp_path / "junk", "--out", o])
    from pydicom.data import get_testdata_file

    short = get_testdata_file("emri_small_jpeg_2k_lossless_too_short.dcm")  # pydicom-data
    if short is not None:
        msg = cli_error(["flatten", doc, short, "--out", o])
        assert "truncated compressed PixelData (7FE0,0010)" in msg and short in msg
    bad = bytearray(raw[:400_000])
    nib.save(nib.Nifti1Image(np.zeros((4, 5, 6), np.uint8), np.eye(4)), tmp_path / "det.nii")
    bad = bytearray((tmp_path / "det.nii").read_bytes())
    bad[296:312] = bytes(16)
    bad[252:254] = bytes(2)
    (tmp_path / "det.nii").write_bytes(bytes(bad))
    assert "zero determinant" in cli_error(["flatten", doc, tmp_path / "det.nii", "--out", o])
    nib.save(nib.Nifti1Image(np.zeros((9, 9), np.uint8), np.eye(4)), tmp_path / "2d.nii")
    assert "2D image" in cli_error(["flatten", doc, tmp_path / "2d.nii", "--out", o])
    (tmp_path / "v.mha").write_text("?")
    assert "unknown kind of file" in cli_error(["flatten", doc, tmp_path / "v.mha", "--out", o])
    assert "frame 5 out of range" in cli_error(
        ["flatten", doc, EXAMPLE4D, "--frame", "5", "--out", o]
    )
    assert "--min-inside" in cli_error(["flatten", doc, MNI, "--out", o, "--min-inside", "2"])


def test_a_dicom_folder_with_two_series_needs_series(tmp_path, cli_error):
    vol = open_volume(EXAMPLE4D)
    data = vol.levels[0].compute()
    write_series(tmp_path / "f" / "a", data, vol.affine, description="frame0")
    write_series(tmp_path / "f" / "b", data // 2, vol.affine, description="half")
    c = vol.affine @ np.r_[(np.asarray(vol.shape) - 1) / 2, 1.0]
    sheet = ([list(c[:3] + [0, -20, -30]), list(c[:3] + [2, 20, -30])],
             [list(c[:3] + [0, -20, 30]), list(c[:3] + [2, 20, 30])])  # fmt: skip
    doc = _doc(tmp_path / "d.curved.json", [sheet])
    line = cli_error(["flatten", doc, tmp_path / "f", "--out", tmp_path / "o"])
    assert "holds 2 DICOM series" in line and "'half'" in line and "--series" in line
    for name in ("frame0", "half"):
        out = tmp_path / name
        assert main(["flatten", str(doc), str(tmp_path / "f"), "--series", name,
                     "--out", str(out)]) == 0  # fmt: skip
    full = _floats(tmp_path / "frame0" / "sheet0")
    half = _floats(tmp_path / "half" / "sheet0")
    mask = tifffile.imread(tmp_path / "half" / "sheet0" / "mask.tif").astype(bool)
    assert mask.mean() > 0.5
    # trilinear sampling is linear in the data: floor(v / 2) differs from v / 2 by < 0.5
    np.testing.assert_allclose(half[mask], full[mask] / 2, atol=0.5)


@pytest.mark.parametrize("frame", [[], ["--frame", "1"], ["--frame", "all"]])
def test_a_session_of_a_4d_series_matches_every_frame_of_it(tmp_path, capsys, frame):
    vol = open_volume(EXAMPLE4D, frame="all")
    assert vol.shape[0] == 2 and len(vol.shape) == 4  # the 4D layer's shape, frame axis first
    c = vol.affine @ np.r_[(np.asarray(vol.shape[1:]) - 1) / 2, 1.0]
    sheet = (
        [list(c[:3] + [-4, -30, -40]), list(c[:3] + [3, 30, -40])],
        [list(c[:3] + [-4, -30, 40]), list(c[:3] + [3, 30, 40])],
    )
    rec = volume_spec(EXAMPLE4D, vol.affine, vol.shape, vol.levels[0].dtype, "mm")
    doc = _doc(tmp_path / "d.curved.json", [sheet], source_volume=rec)
    capsys.readouterr()
    assert main(["flatten", str(doc), EXAMPLE4D, *frame, "--out", str(tmp_path / "o")]) == 0
    assert "differs" not in capsys.readouterr().err  # was: shape (…) (recorded (2, …))
