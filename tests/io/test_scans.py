"""Real scans: NIfTI (nibabel's test files, the MNI grey-matter map), DICOM series written
with pydicom, OME-Zarr; world positions checked against nibabel and against each other."""

import gzip
import importlib.resources
import shutil
from pathlib import Path

import nibabel as nib
import numpy as np
import pytest
import zarr
from _dicom_writer import write_series
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from napari_curved_sections.io import open_volume
from napari_curved_sections.io.dicom import list_dicom_series, series_geometry

NIB_DATA = importlib.resources.files("nibabel") / "tests" / "data"
ANATOMICAL = str(NIB_DATA / "anatomical.nii")
EXAMPLE4D = str(NIB_DATA / "example4d.nii.gz")
MNI = "/work/shared/data/mni152_gm_1mm.nii.gz"
REAL = [ANATOMICAL, EXAMPLE4D, MNI]


def _world(affine, index):
    """World (z, y, x) of data indices (N, 3) by a 4 x 4 affine."""
    return index @ affine[:3, :3].T + affine[:3, 3]


@pytest.fixture(scope="module", params=REAL, ids=["anatomical", "example4d", "mni_gm"])
def real(request):
    return request.param


def test_nifti_world_is_nibabel_ras_reversed(real):
    img = nib.load(real)
    vol = open_volume(real)
    assert vol.shape == tuple(img.shape[:3][::-1])
    rng = np.random.default_rng(0)
    ijk = rng.integers(0, img.shape[:3], size=(200, 3)).astype(float)
    world = _world(vol.affine, ijk[:, ::-1])  # our index is (k, j, i)
    np.testing.assert_allclose(world[:, ::-1], nib.affines.apply_affine(img.affine, ijk))
    assert vol.units == "mm"
    # the napari layer kwargs describe the same map (scale * voxel, then the direction)
    kw = vol.layer_kwargs()
    lin = np.diag(kw["scale"])
    m = kw.get("affine", np.eye(4))
    again = (ijk[:, ::-1] @ lin.T + kw["translate"]) @ m[:3, :3].T + m[:3, 3]
    np.testing.assert_allclose(again, world, atol=1e-9)


def test_nifti_data_equal_nibabel_transposed(real):
    img = nib.load(real)
    vol = open_volume(real)
    ref = np.asarray(img.dataobj)
    ref = ref[..., 0] if ref.ndim == 4 else ref
    got = vol.levels[0].compute()
    assert got.dtype.isnative
    np.testing.assert_array_equal(got, ref.transpose(2, 1, 0))


def test_big_endian_int16_comes_back_native():
    vol = open_volume(ANATOMICAL)
    assert vol.metadata["endianness"] == "big"
    assert vol.levels[0].dtype == np.dtype("int16") and vol.levels[0].dtype.isnative


def test_4d_frames_are_a_choice():
    img = nib.load(EXAMPLE4D)
    assert open_volume(EXAMPLE4D).metadata["n_frames"] == 2
    for frame in (0, 1):
        got = open_volume(EXAMPLE4D, frame=frame).levels[0].compute()
        np.testing.assert_array_equal(got, np.asarray(img.dataobj)[..., frame].T)
    with pytest.raises(ValueError, match=r"frame 2 out of range.*2 frame"):
        open_volume(EXAMPLE4D, frame=2)
    with pytest.raises(ValueError, match="frame applies to 4D NIfTI"):
        open_volume("sample:phantom_small", frame=0)


def test_slope_and_intercept_are_applied(tmp_path):
    raw = np.arange(4 * 5 * 6, dtype=np.int16).reshape(4, 5, 6)
    img = nib.Nifti1Image(raw, np.diag([0.5, 0.7, 0.9, 1.0]))
    img.header.set_slope_inter(2.5, -10.0)
    path = tmp_path / "scaled.nii"
    nib.save(img, path)
    got = open_volume(path).levels[0].compute()
    assert got.dtype == np.float32
    np.testing.assert_allclose(got, (raw * 2.5 - 10.0).T)


def test_gz_volume_is_chunked_in_plane_slabs_and_nii_in_blocks(tmp_path):
    vol = open_volume(MNI)
    assert vol.levels[0].numblocks[0] > 1  # slabs of k planes: several chunks
    assert vol.levels[0].chunksize[1:] == vol.shape[1:]
    plain = tmp_path / "mni.nii"
    with gzip.open(MNI) as src, open(plain, "wb") as dst:
        shutil.copyfileobj(src, dst)
    blocks = open_volume(plain).levels[0]
    assert max(blocks.chunksize) <= 64 and np.prod(blocks.numblocks) > 8


# ---- DICOM ------------------------------------------------------------------------------
def _rotation(angles_deg):
    a, b, c = np.radians(angles_deg)
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return rx @ ry @ rz


def _same_world_values(a, b):
    """Every voxel of ``b`` lands on a voxel of ``a`` with the same value (both opened)."""
    idx = np.stack(np.meshgrid(*(np.arange(n) for n in b.shape), indexing="ij"), -1)
    idx = idx.reshape(-1, 3).astype(float)
    world = _world(b.affine, idx)
    # the voxel of ``a`` at each world point is an integer index
    inv = np.linalg.inv(a.affine)
    ia = world @ inv[:3, :3].T + inv[:3, 3]
    np.testing.assert_allclose(ia, np.round(ia), atol=1e-3)
    ia = np.round(ia).astype(int)
    assert (ia >= 0).all() and (ia < a.shape).all()
    values = a.levels[0].compute()[tuple(ia.T)]
    np.testing.assert_allclose(values, b.levels[0].compute().reshape(-1), rtol=0, atol=1e-3)


@pytest.mark.parametrize(
    ("path", "slope", "intercept"),
    [(ANATOMICAL, 1.0, -1000.0), (EXAMPLE4D, 0.25, 3.0)],
    ids=["anatomical", "example4d"],
)
def test_dicom_written_from_nifti_reads_back_voxel_by_voxel(tmp_path, path, slope, intercept):
    nii = open_volume(path)
    write_series(
        tmp_path / "s", nii.levels[0].compute(), nii.affine, slope=slope, intercept=intercept
    )
    dcm = open_volume(tmp_path / "s")
    assert dcm.metadata["series_description"] == "test series"
    assert dcm.metadata["modality"] == "MR" and dcm.units == "mm"
    np.testing.assert_allclose(dcm.metadata["voxel_size"], nii.metadata["voxel_size"], rtol=1e-5)
    _same_world_values(nii, dcm)


def test_oblique_lps_series_matches_the_nifti_of_the_same_geometry(tmp_path):
    """A rotated MNI block: written as NIfTI (nibabel) and DICOM (pydicom), read by both paths."""
    data = np.asarray(nib.load(MNI).dataobj)[60:110:2, 70:130:2, 50:100:2].astype(np.int16)
    ras = np.eye(4)
    ras[:3, :3] = _rotation((17.0, -23.0, 31.0)) @ np.diag([1.2, 0.9, 2.5])
    ras[:3, 3] = (-40.0, 12.5, 33.0)
    nib.save(nib.Nifti1Image(data, ras), tmp_path / "oblique.nii.gz")
    nii = open_volume(tmp_path / "oblique.nii.gz")
    assert nii.metadata["oblique"] and not nii.axis_aligned
    write_series(tmp_path / "dcm", nii.levels[0].compute(), nii.affine, shuffle_seed=3)
    dcm = open_volume(tmp_path / "dcm")
    assert dcm.metadata["oblique"]
    _same_world_values(nii, dcm)
    # and the reverse: every NIfTI voxel is a DICOM voxel of the same value
    _same_world_values(dcm, nii)


def test_mni_dicom_series_world_positions(tmp_path):
    nii = open_volume(MNI)
    block = nii.levels[0][40:80].compute()  # 40 axial slices
    affine = nii.affine.copy()
    affine[:3, 3] += affine[:3, 0] * 40
    write_series(tmp_path / "mni", block, affine, modality="MR", description="MNI GM")
    dcm = open_volume(tmp_path / "mni")
    np.testing.assert_allclose(dcm.affine, affine, atol=1e-5)
    np.testing.assert_array_equal(dcm.levels[0].compute(), block)


def _two_series(tmp_path):
    vol = np.random.default_rng(1).integers(0, 100, size=(5, 8, 9)).astype(np.int16)
    aff = np.diag([2.0, 1.0, 1.0, 1.0])
    write_series(tmp_path / "f" / "a", vol, aff, description="T1 axial")
    write_series(tmp_path / "f" / "b", vol[:, ::-1], aff, description="T2 axial")
    return tmp_path / "f", vol


def test_several_series_need_a_choice(tmp_path):
    folder, vol = _two_series(tmp_path)
    found = list_dicom_series(folder)
    assert sorted(s.description for s in found) == ["T1 axial", "T2 axial"]
    with pytest.raises(ValueError, match="holds 2 DICOM series") as err:
        open_volume(folder)
    assert "'T1 axial'" in str(err.value) and "'T2 axial'" in str(err.value)
    t2 = open_volume(folder, series="T2 axial")
    np.testing.assert_array_equal(t2.levels[0].compute(), vol[:, ::-1])
    by_uid = open_volume(folder, series=found[0].uid)
    assert by_uid.metadata["series_uid"] == found[0].uid
    assert open_volume(folder, series=1).metadata["series_uid"] == found[1].uid
    with pytest.raises(ValueError, match="no DICOM series 'PD'"):
        open_volume(folder, series="PD")


def test_missing_slices_and_uneven_spacing_are_refused(tmp_path):
    vol = np.zeros((8, 6, 6), np.int16)
    aff = np.diag([3.0, 1.0, 1.0, 1.0])
    write_series(tmp_path / "gap", vol, aff, skip=(4,))
    with pytest.raises(ValueError, match=r"1 missing slice.*gap of 6 mm.*spacing is 3 mm"):
        open_volume(tmp_path / "gap")
    paths = write_series(tmp_path / "uneven", vol, aff)
    import pydicom

    ds = pydicom.dcmread(paths[0])
    ds.ImagePositionPatient = [0, 0, float(ds.ImagePositionPatient[2]) + 1.0]
    ds.save_as(paths[0])
    with pytest.raises(ValueError, match="non-uniform slice spacing"):
        open_volume(tmp_path / "uneven")


def test_folders_without_a_3d_series(tmp_path):
    from pydicom.data import get_testdata_file

    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "notes.txt").write_text("not dicom")
    with pytest.raises(ValueError, match="no DICOM images"):
        open_volume(tmp_path / "empty")
    (tmp_path / "one").mkdir()
    shutil.copy(get_testdata_file("CT_small.dcm"), tmp_path / "one")
    with pytest.raises(ValueError, match=r"1 image.*2D image"):
        open_volume(tmp_path / "one")


def test_truncated_dicom_is_refused(tmp_path):
    vol = np.ones((4, 16, 16), np.int16)
    paths = write_series(tmp_path / "t", vol, np.eye(4))
    data = paths[1].read_bytes()
    paths[1].write_bytes(data[: len(data) - 300])
    with pytest.raises(ValueError, match=r"truncated|cannot decode|unreadable"):
        open_volume(tmp_path / "t").levels[0].compute()


# ---- bad NIfTI input ---------------------------------------------------------------------
def _nifti(tmp_path, data=None, affine=None, name="v.nii"):
    data = np.arange(60, dtype=np.int16).reshape(3, 4, 5) if data is None else data
    path = tmp_path / name
    nib.save(nib.Nifti1Image(data, np.eye(4) if affine is None else affine), path)
    return path


def test_bad_nifti_inputs_give_one_clear_value_error(tmp_path):
    path = _nifti(tmp_path)
    data = path.read_bytes()
    (tmp_path / "trunc.nii").write_bytes(data[:-20])
    with pytest.raises(ValueError, match="truncated NIfTI"):
        open_volume(tmp_path / "trunc.nii")
    (tmp_path / "junk.nii").write_bytes(b"\x07" * 400)
    with pytest.raises(ValueError, match="not a readable NIfTI"):
        open_volume(tmp_path / "junk.nii")
    with pytest.raises(ValueError, match="2D image"):
        open_volume(_nifti(tmp_path, np.zeros((8, 9, 1), np.uint8), name="flat.nii"))
    raw = bytearray(data)
    raw[296:312] = bytes(16)  # srow_y = 0: the voxel axes collapse
    raw[252:254] = bytes(2)  # qform_code = 0: no fallback
    (tmp_path / "det.nii").write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="zero determinant"):
        open_volume(tmp_path / "det.nii")
    (tmp_path / "v.xyz").write_text("?")
    with pytest.raises(ValueError, match="unknown kind of file"):
        open_volume(tmp_path / "v.xyz")
    gz = tmp_path / "trunc.nii.gz"
    gz.write_bytes(gzip.compress(data)[:-40])
    with pytest.raises(ValueError, match=r"trunc\.nii\.gz"):
        open_volume(gz).levels[0].compute()


_VALID = None


def _valid_header_bytes():
    global _VALID
    if _VALID is None:
        img = nib.Nifti1Image(np.arange(2 * 3 * 4, dtype=np.int16).reshape(2, 3, 4), np.eye(4))
        _VALID = img.header.binaryblock + b"\0" * 4 + img.dataobj.tobytes(order="F")
    return _VALID


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(edits=st.lists(st.tuples(st.integers(0, 347), st.integers(0, 255)), min_size=1, max_size=8))
def test_fuzzed_nifti_headers_only_raise_value_error(tmp_path, edits):
    data = bytearray(_valid_header_bytes())
    for pos, byte in edits:
        data[pos] = byte
    path = tmp_path / "fuzz.nii"
    path.write_bytes(bytes(data))
    try:
        vol = open_volume(path)
        vol.levels[0].compute()
    except ValueError:
        pass


_NUM = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-10, 10),
    st.text(max_size=5),
    st.none(),
)


@settings(max_examples=200, deadline=None)
@given(
    iop=st.one_of(st.lists(_NUM, max_size=7), _NUM),
    ipp=st.lists(st.one_of(st.lists(_NUM, max_size=4), _NUM), min_size=0, max_size=4),
    ps=st.one_of(st.lists(_NUM, max_size=3), _NUM),
    rows=_NUM,
    bits=st.sampled_from([8, 16, 32, 12, None, "x"]),
    slope=_NUM,
)
def test_fuzzed_dicom_geometry_only_raises_value_error(iop, ipp, ps, rows, bits, slope):
    headers = [
        {
            "ImageOrientationPatient": iop,
            "ImagePositionPatient": p,
            "PixelSpacing": ps,
            "Rows": rows,
            "Columns": 4,
            "BitsAllocated": bits,
            "RescaleSlope": slope,
        }
        for p in ipp
    ]
    try:
        geo = series_geometry(headers)
    except ValueError:
        return
    assert np.isfinite(geo["lps_affine"]).all()


def test_good_headers_pass_the_geometry_parser():
    headers = [
        {
            "ImageOrientationPatient": [1, 0, 0, 0, 1, 0],
            "ImagePositionPatient": [0, 0, z],
            "PixelSpacing": [0.5, 0.7],
            "Rows": 4,
            "Columns": 5,
            "BitsAllocated": 16,
            "PixelRepresentation": 1,
        }
        for z in (6.0, 0.0, 3.0)
    ]
    geo = series_geometry(headers)
    assert geo["order"] == [1, 2, 0] and geo["spacing"] == 3.0
    np.testing.assert_allclose(geo["lps_affine"][:3, :3], [[0, 0, 0.7], [0, 0.5, 0], [3, 0, 0]])


# ---- OME-Zarr -----------------------------------------------------------------------------
def test_ome_zarr_04_multiscale_transforms_and_units(tmp_path):
    path = tmp_path / "v.ome.zarr"
    root = zarr.open_group(str(path), mode="w", zarr_format=2)
    base = np.random.default_rng(0).random((16, 16, 16))
    root.create_array("0", shape=base.shape, dtype="f8", chunks=(8, 8, 8))[...] = base
    root.create_array("1", shape=(8, 8, 8), dtype="f8", chunks=(8, 8, 8))[...] = base[
        ::2, ::2, ::2
    ]
    ds = [
        {"path": "0", "coordinateTransformations": [
            {"type": "scale", "scale": [1.0, 0.5, 0.25]},
            {"type": "translation", "translation": [1.0, 2.0, 3.0]}]},
        {"path": "1", "coordinateTransformations": [
            {"type": "scale", "scale": [2.0, 1.0, 0.5]},
            {"type": "translation", "translation": [1.5, 2.25, 3.125]}]},
    ]  # fmt: skip
    root.attrs["multiscales"] = [
        {
            "version": "0.4",
            "axes": [{"name": n, "type": "space", "unit": "micrometer"} for n in "zyx"],
            "datasets": ds,
            "coordinateTransformations": [{"type": "scale", "scale": [2.0, 2.0, 2.0]}],
        }
    ]
    vol = open_volume(path)
    assert len(vol.levels) == 2 and vol.units == "µm"
    # global scale after the dataset's: world = 2 * (s * index + t)
    np.testing.assert_allclose(vol.scale, [2.0, 1.0, 0.5])
    np.testing.assert_allclose(vol.translate, [2.0, 4.0, 6.0])
    assert vol.metadata["ngff_version"] == "0.4"


def test_files_without_geometry_say_so(tmp_path):
    np.save(tmp_path / "v.npy", np.zeros((3, 4, 5)))
    assert not open_volume(tmp_path / "v.npy").has_geometry
    assert open_volume(MNI).has_geometry
    assert Path(open_volume(MNI).metadata["path"]).name == "mni152_gm_1mm.nii.gz"


_SERIES = {}


def _series_bytes():
    """The files of a small valid 3-slice series (written once)."""
    if not _SERIES:
        import tempfile

        folder = Path(tempfile.mkdtemp())
        vol = np.arange(3 * 6 * 7, dtype=np.int16).reshape(3, 6, 7)
        for p in write_series(folder, vol, np.diag([2.0, 0.5, 0.5, 1.0])):
            _SERIES[p.name] = p.read_bytes()
    return _SERIES


@settings(
    max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    which=st.integers(0, 2),
    edits=st.lists(st.tuples(st.integers(132, 900), st.integers(0, 255)), min_size=1, max_size=6),
    cut=st.one_of(st.none(), st.integers(132, 1200)),
)
def test_fuzzed_dicom_files_only_raise_value_error(tmp_path, which, edits, cut):
    folder = tmp_path / "fz"
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir()
    for k, (name, data) in enumerate(sorted(_series_bytes().items())):
        if k == which:
            data = bytearray(data)
            for pos, byte in edits:
                if pos < len(data):
                    data[pos] = byte
            data = bytes(data[:cut] if cut is not None else data)
        (folder / name).write_bytes(data)
    try:
        open_volume(folder).levels[0].compute()
    except ValueError:
        pass


def test_the_core_imports_without_nibabel_or_pydicom():
    import subprocess
    import sys

    code = (
        "import sys, napari_curved_sections.io, napari_curved_sections.io.nifti, "
        "napari_curved_sections.io.dicom, napari_curved_sections.cli;"
        "print([m for m in ('nibabel', 'pydicom') if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"
