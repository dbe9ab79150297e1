"""What modern scanners and archives write: enhanced multi-frame objects, compressed
transfer syntaxes, colour, time series — against independent references (dcm2niix's NIfTI
read by nibabel, highdicom's enhanced objects, pydicom's RLE encoder, the pydicom-data
files), and bad input refused at open with one error naming the file and the tag."""

import os
import shutil
import subprocess
import sys

import nibabel as nib
import numpy as np
import pydicom
import pytest
from _dicom_writer import write_series
from pydicom.uid import RLELossless, generate_uid

from napari_curved_sections.io import open_volume
from napari_curved_sections.io.volumes import dicom as dicom_mod

pydicom_data = pytest.importorskip("data_store", reason="pydicom-data (pip install pydicom-data)")
highdicom = pytest.importorskip("highdicom")
DCM2NIIX = shutil.which("dcm2niix") or os.path.join(os.path.dirname(sys.executable), "dcm2niix")


def _testfile(name):
    from pydicom.data import get_testdata_file

    path = get_testdata_file(name)
    if path is None:
        pytest.skip(f"{name} not in the pydicom test data")
    return path


def _oblique(voxel=(2.0, 0.8, 0.7), angles=(12.0, -7.0, 21.0), origin=(-30.0, 14.0, 52.0)):
    """A data index → world (z, y, x) affine: rotated voxel axes of the given lengths."""
    rad = np.deg2rad(angles)
    rot = np.eye(3)
    for axis, a in enumerate(rad):
        c, s = np.cos(a), np.sin(a)
        i, j = [k for k in range(3) if k != axis]
        r = np.eye(3)
        r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
        rot = rot @ r
    m = np.eye(4)
    m[:3, :3] = rot @ np.diag(voxel)
    m[:3, 3] = origin
    return m


def _series(tmp_path, shape=(7, 12, 14), affine=None, seed=0, **kw):
    vol = np.random.default_rng(seed).integers(-900, 900, size=shape).astype(np.int16)
    affine = _oblique() if affine is None else affine
    paths = write_series(tmp_path / "series", vol, affine, modality="CT", **kw)
    return tmp_path / "series", paths, vol, affine


def _enhanced(paths, out, **kw):
    """highdicom's Legacy Converted Enhanced CT of a single-frame series."""
    from highdicom.legacy import LegacyConvertedEnhancedCTImage

    datasets = []
    for p in paths:
        ds = pydicom.dcmread(p)
        ds.PatientName, ds.PatientID, ds.PatientBirthDate, ds.PatientSex = "Test^A", "1", "", ""
        ds.StudyDate, ds.StudyTime, ds.StudyID = "20200101", "000000", "1"
        ds.AccessionNumber = ds.ReferringPhysicianName = ""
        ds.Manufacturer, ds.KVP, ds.FrameOfReferenceUID = "test", "120", "1.2.3.4"
        ds.ImageType = ["ORIGINAL", "PRIMARY", "AXIAL"]
        ds.BitsStored = 16
        datasets.append(ds)
    enh = LegacyConvertedEnhancedCTImage(datasets, generate_uid(), 9, generate_uid(), 1, **kw)
    out.parent.mkdir(parents=True, exist_ok=True)
    enh.save_as(out)
    return out


def _dcm2niix(src, tmp_path) -> nib.Nifti1Image:
    """dcm2niix's conversion of a DICOM folder (or one file's folder), read by nibabel."""
    if not os.path.exists(DCM2NIIX):
        pytest.skip("dcm2niix not installed (pip install dcm2niix)")
    folder = src if os.path.isdir(src) else tmp_path / "dcm2niix_in"
    if not os.path.isdir(src):
        folder.mkdir(parents=True, exist_ok=True)
        shutil.copy(src, folder)
    out = tmp_path / "dcm2niix_out"
    out.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        [DCM2NIIX, "-z", "n", "-f", "ref", "-o", str(out), str(folder)],
        check=True,
        capture_output=True,
        timeout=120,
    )
    found = sorted(out.glob("ref*.nii"))
    assert found, "dcm2niix wrote no NIfTI"
    return nib.load(found[0])


def _agrees_with_dcm2niix(vol, img, n=400, seed=1):
    """Sampled voxels: their world position (ours) is a voxel of dcm2niix's NIfTI holding
    the same value."""
    data = np.asarray(vol.levels[0].compute(), float)
    ref = np.asarray(img.get_fdata(), float)
    while ref.ndim > 3:
        ref = ref[..., 0]
    idx = np.random.default_rng(seed).integers(0, data.shape[:3], size=(n, 3))
    world = idx @ vol.affine[:3, :3].T + vol.affine[:3, 3]
    ijk = nib.affines.apply_affine(np.linalg.inv(img.affine), world[:, ::-1])
    np.testing.assert_allclose(ijk, np.round(ijk), atol=2e-3)
    ijk = np.round(ijk).astype(int)
    np.testing.assert_allclose(data[tuple(idx.T)], ref[tuple(ijk.T)], atol=1e-3)


# ---- enhanced multi-frame ---------------------------------------------------------------
def test_enhanced_object_equals_its_single_frame_series_and_dcm2niix(tmp_path):
    folder, paths, vol, affine = _series(tmp_path, slope=0.5, intercept=-100.0)
    enh = _enhanced(paths, tmp_path / "enh" / "enh.dcm")
    single = open_volume(folder)
    multi = open_volume(enh)  # a single .dcm path opens its object
    assert "Enhanced" in multi.metadata["sop_class"]
    assert multi.shape == single.shape == vol.shape
    np.testing.assert_allclose(multi.affine, single.affine, atol=1e-5)
    np.testing.assert_allclose(multi.affine, affine, atol=1e-5)
    np.testing.assert_array_equal(multi.levels[0].compute(), single.levels[0].compute())
    np.testing.assert_allclose(multi.levels[0].compute(), vol)  # stored (v + 100) / 0.5
    _agrees_with_dcm2niix(multi, _dcm2niix(enh, tmp_path), seed=2)
    _agrees_with_dcm2niix(single, _dcm2niix(folder, tmp_path / "b"), seed=3)


def test_enhanced_ct_from_pydicom_data_agrees_with_dcm2niix(tmp_path):
    path = _testfile("eCT_Supplemental.dcm")
    vol = open_volume(path)
    assert vol.shape == (2, 512, 512) and vol.has_geometry and vol.units == "mm"
    _agrees_with_dcm2niix(vol, _dcm2niix(path, tmp_path))


def test_multi_frame_objects_without_geometry_open_in_voxel_units():
    vol = open_volume(_testfile("emri_small.dcm"))
    assert vol.shape == (10, 64, 64) and not vol.has_geometry
    assert "no patient geometry" in vol.metadata["notice"]
    ref = pydicom.dcmread(_testfile("emri_small.dcm")).pixel_array
    np.testing.assert_array_equal(vol.levels[0].compute(), ref)


@pytest.mark.parametrize(
    "name",
    [
        "emri_small_RLE.dcm",
        "emri_small_jpeg_2k_lossless.dcm",
        "emri_small_jpeg_ls_lossless.dcm",
        "emri_small_big_endian.dcm",
    ],
)
def test_compressed_and_big_endian_variants_equal_the_uncompressed_file(name):
    ref = open_volume(_testfile("emri_small.dcm")).levels[0].compute()
    got = open_volume(_testfile(name))
    np.testing.assert_array_equal(got.levels[0].compute(), ref)


def test_rle_series_written_by_pydicom_equals_the_uncompressed_one(tmp_path):
    _, paths, vol, _ = _series(tmp_path)
    rle = tmp_path / "rle"
    rle.mkdir()
    for p in paths:
        ds = pydicom.dcmread(p)
        ds.compress(RLELossless, encoding_plugin="pydicom")
        ds.save_as(rle / p.name)
    got = open_volume(rle)
    assert got.metadata["transfer_syntax"] == "RLE Lossless"
    np.testing.assert_array_equal(got.levels[0].compute(), vol)


def test_a_syntax_without_decoder_names_the_package(tmp_path, monkeypatch):
    import pydicom.pixels

    class Missing:
        is_available = False

    monkeypatch.setattr(pydicom.pixels, "get_decoder", lambda uid: Missing())
    path = _testfile("emri_small_jpeg_2k_lossless.dcm")
    with pytest.raises(ValueError) as err:
        open_volume(path)
    msg = str(err.value)
    assert len(msg.splitlines()) == 1
    assert "JPEG 2000" in msg and "pylibjpeg-openjpeg" in msg and path in msg


# ---- colour -----------------------------------------------------------------------------------
def test_colour_multiframe_jpeg_baseline_is_rgb_uint8():
    path = _testfile("color3d_jpeg_baseline.dcm")
    vol = open_volume(path)
    assert vol.shape == (120, 480, 640, 3) and vol.levels[0].dtype == np.uint8
    frame = vol.levels[0][60].compute()
    ref = pydicom.dcmread(path).pixel_array[60]  # pydicom's YBR → RGB
    np.testing.assert_array_equal(frame, ref)


def test_ybr_and_16_bit_colour_match_the_rgb_original():
    rgb = open_volume(_testfile("SC_rgb_2frame.dcm")).levels[0].compute()
    sixteen = open_volume(_testfile("SC_rgb_16bit_2frame.dcm")).levels[0].compute()
    assert sixteen.dtype == np.uint8
    np.testing.assert_allclose(sixteen.astype(int), rgb.astype(int), atol=1)
    with pytest.raises(ValueError, match="2D image"):
        open_volume(_testfile("SC_rgb.dcm"))


def test_rgb_series_with_geometry_opens_as_a_colour_volume(tmp_path):
    vol = np.random.default_rng(5).integers(0, 256, size=(5, 9, 11, 3)).astype(np.uint8)
    write_series(tmp_path / "rgb", vol, _oblique())
    got = open_volume(tmp_path / "rgb")
    assert got.metadata["colour"] == "rgb" and got.levels[0].dtype == np.uint8
    np.testing.assert_array_equal(got.levels[0].compute(), vol)
    np.testing.assert_allclose(got.affine, _oblique(), atol=1e-5)


def test_nifti_rgb24_opens_as_rgb_uint8(tmp_path):
    rgb = np.random.default_rng(6).integers(0, 256, size=(6, 7, 8, 3)).astype(np.uint8)
    data = np.zeros((6, 7, 8), dtype=[("R", "u1"), ("G", "u1"), ("B", "u1")])
    for k, c in enumerate("RGB"):
        data[c] = rgb[..., k]
    nib.save(nib.Nifti1Image(data, np.diag([2.0, 3.0, 4.0, 1.0])), tmp_path / "rgb.nii.gz")
    vol = open_volume(tmp_path / "rgb.nii.gz")
    assert vol.metadata["colour"] == "rgb" and vol.levels[0].dtype == np.uint8
    np.testing.assert_array_equal(vol.levels[0].compute(), rgb.transpose(2, 1, 0, 3))


# ---- 4D ---------------------------------------------------------------------------------------
def test_dicom_time_series_is_one_4d_volume(tmp_path):
    rng = np.random.default_rng(7)
    vols = rng.integers(0, 1000, size=(3, 5, 8, 9)).astype(np.int16)
    uid = generate_uid()
    for t in range(3):
        write_series(
            tmp_path / "ts" / f"t{t}", vols[t], _oblique(), uid=uid, shuffle_seed=t,
            extra={"TemporalPositionIdentifier": t + 1},
        )  # fmt: skip
    whole = open_volume(tmp_path / "ts", frame="all")
    assert whole.time_axis and whole.shape == (3, 5, 8, 9) and whole.n_frames == 3
    np.testing.assert_array_equal(whole.levels[0].compute(), vols)
    for t in range(3):
        one = open_volume(tmp_path / "ts", frame=t)
        assert not one.time_axis and one.metadata["frame"] == t
        np.testing.assert_array_equal(one.levels[0].compute(), vols[t])
        np.testing.assert_array_equal(whole.frame(t).levels[0].compute(), vols[t])
    np.testing.assert_allclose(whole.affine, _oblique(), atol=1e-5)
    kw = whole.layer_kwargs()
    assert len(kw["scale"]) == 4 and kw["scale"][0] == 1.0


def test_nifti_4d_is_one_lazy_4d_volume():
    import importlib.resources

    path = str(importlib.resources.files("nibabel") / "tests" / "data" / "example4d.nii.gz")
    whole = open_volume(path, frame="all")
    assert whole.time_axis and whole.shape == (2, 24, 96, 128)
    assert all(c == 1 for c in whole.levels[0].chunks[0])  # each chunk within one frame
    ref = np.asarray(nib.load(path).dataobj).transpose(3, 2, 1, 0)
    np.testing.assert_array_equal(whole.frame(1).levels[0].compute(), ref[1])
    np.testing.assert_allclose(whole.affine, open_volume(path).affine)


# ---- bad input --------------------------------------------------------------------------------
def _bad_enhanced(tmp_path, edit):
    _, paths, _, _ = _series(tmp_path)
    enh = _enhanced(paths, tmp_path / "enh" / "enh.dcm")
    ds = pydicom.dcmread(enh)
    edit(ds)
    ds.save_as(enh)
    return str(enh)


def _drop_position(ds):
    per = ds.PerFrameFunctionalGroupsSequence[2]
    if "PlanePositionSequence" in per:
        del per.PlanePositionSequence
    shared = ds.SharedFunctionalGroupsSequence[0]
    if "PlanePositionSequence" in shared:
        del shared.PlanePositionSequence


def _tilt_one_frame(ds):
    item = pydicom.Dataset()
    item.ImageOrientationPatient = [1, 0, 0, 0, 0.8, 0.6]
    ds.PerFrameFunctionalGroupsSequence[3].PlaneOrientationSequence = [item]


@pytest.mark.parametrize(
    ("edit", "tag"),
    [
        (lambda ds: setattr(ds, "NumberOfFrames", 9), "NumberOfFrames (0028,0008)"),
        (_drop_position, "PlanePositionSequence > ImagePositionPatient"),
        (_tilt_one_frame, "ImageOrientationPatient (0020,0037)"),
    ],
    ids=["frame-count", "no-position", "mixed-orientation"],
)
def test_bad_enhanced_objects_are_refused_at_open(tmp_path, edit, tag):
    path = _bad_enhanced(tmp_path, edit)
    with pytest.raises(ValueError) as err:
        open_volume(path)
    msg = str(err.value)
    assert tag in msg and path in msg and len(msg.splitlines()) == 1


def test_truncated_compressed_frames_are_refused_at_open(tmp_path):
    path = _testfile("emri_small_jpeg_2k_lossless_too_short.dcm")
    with pytest.raises(ValueError, match=r"truncated compressed PixelData \(7FE0,0010\)") as err:
        open_volume(path)
    assert path in str(err.value)
    # an RLE file cut inside its last fragment
    data = open(_testfile("emri_small_RLE.dcm"), "rb").read()
    cut = tmp_path / "cut.dcm"
    cut.write_bytes(data[: len(data) - 500])
    with pytest.raises(ValueError, match=r"truncated compressed PixelData.*fragment"):
        open_volume(cut)


def test_dicom_series_is_one_graph_layer_whatever_its_length(tmp_path):
    """Sampling cost must not grow with the slice count: one graph layer for the series."""
    small = open_volume(_series(tmp_path / "a", shape=(4, 6, 6))[0])
    large = open_volume(_series(tmp_path / "b", shape=(60, 6, 6))[0])
    assert len(small.levels[0].dask.layers) == len(large.levels[0].dask.layers) <= 2


def test_slices_with_their_own_pixel_description_read_exactly(tmp_path):
    """One slice stored 32-bit (70000), one signed (-5) in a 16-bit unsigned series."""
    vol = np.random.default_rng(8).integers(0, 3000, size=(5, 6, 7)).astype(np.int16)
    paths = write_series(tmp_path / "mix", vol, np.diag([2.0, 1.0, 1.0, 1.0]))
    expected = vol.astype(np.int64)
    for k, p in enumerate(paths):
        ds = pydicom.dcmread(p)
        s = round(float(ds.ImagePositionPatient[2]) / 2.0)
        if k == 0:
            px = ds.pixel_array.astype(np.int32)
            px[0, 0] = 70000
            ds.BitsAllocated, ds.BitsStored, ds.HighBit = 32, 32, 31
            ds.PixelData = px.astype("<i4").tobytes()
        elif k == 1:
            px = ds.pixel_array.astype(np.int16)
            px[0, 0] = -5
            ds.PixelData = px.tobytes()
        else:
            px = ds.pixel_array.astype(np.uint16)
            ds.PixelRepresentation = 0
            ds.PixelData = px.tobytes()
        expected[s] = px
        ds.save_as(p)
    got = open_volume(tmp_path / "mix").levels[0].compute()
    np.testing.assert_array_equal(got, expected)
    assert (got == 70000).sum() == 1 and (got == -5).sum() == 1


def test_a_fifo_in_a_dicom_folder_does_not_block(tmp_path):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this platform")
    folder, _, vol, _ = _series(tmp_path)
    os.mkfifo(folder / "fifo")
    os.symlink(folder / "fifo", folder / "link.dcm")
    code = (
        "import sys; from napari_curved_sections.io import open_volume;"
        f"v = open_volume({str(folder)!r}); print(v.shape)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str(vol.shape)


def test_a_deflate_bomb_stops_at_the_bound(tmp_path, monkeypatch):
    from pydicom.uid import DeflatedExplicitVRLittleEndian

    _, paths, _, _ = _series(tmp_path, shape=(3, 6, 6))
    ds = pydicom.dcmread(paths[0])
    ds.add_new(0x00091010, "OB", bytes(8 * 2**20))  # 8 MiB of zeros: a few KiB deflated
    ds.file_meta.TransferSyntaxUID = DeflatedExplicitVRLittleEndian
    bomb = tmp_path / "bomb.dcm"
    ds.save_as(bomb, enforce_file_format=True)
    assert bomb.stat().st_size < 2**20
    monkeypatch.setattr(dicom_mod, "MAX_INFLATED_BYTES", 2**20)
    with pytest.raises(ValueError, match=r"Deflated.*inflates to more than 1 MiB") as err:
        open_volume(bomb)
    assert str(bomb) in str(err.value)
