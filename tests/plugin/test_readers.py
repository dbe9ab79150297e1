"""Real scans in napari: File ▸ Open of NIfTI files and DICOM folders (npe2 reader), layer
geometry equal to nibabel's, the radiological display, sessions that remember their volume."""

import importlib.resources
import shutil
import sys
from pathlib import Path

import nibabel as nib
import numpy as np
import pytest

from napari_curved_sections.io import load_document, open_volume
from napari_curved_sections.plugin import readers
from napari_curved_sections.plugin import viewer_api as api
from napari_curved_sections.plugin import viewer_api_flat as fa
from napari_curved_sections.plugin.persistence import open_session, save_session

sys.path.insert(0, str(Path(__file__).parents[1] / "io"))
from _dicom_writer import write_series

PLUGIN = "napari-curved-sections"
NIB_DATA = importlib.resources.files("nibabel") / "tests" / "data"
ANATOMICAL = str(NIB_DATA / "anatomical.nii")
EXAMPLE4D = str(NIB_DATA / "example4d.nii.gz")
MNI = "/work/shared/data/mni152_gm_1mm.nii.gz"


def test_get_reader_takes_nifti_and_dicom_folders_only(tmp_path):
    assert readers.get_reader(ANATOMICAL) is readers.read_scan
    assert readers.get_reader([EXAMPLE4D]) is readers.read_scan
    write_series(tmp_path / "dcm", np.zeros((3, 4, 4)), np.eye(4))
    assert readers.get_reader(str(tmp_path / "dcm")) is readers.read_scan
    (tmp_path / "txt").mkdir()
    (tmp_path / "txt" / "a.txt").write_text("x")
    (tmp_path / "s.curved.json").write_text("{}")
    (tmp_path / "v.zarr").mkdir()
    (tmp_path / "v.zarr" / "zarr.json").write_text("{}")
    for other in ("txt", "s.curved.json", "v.zarr"):
        assert readers.get_reader(str(tmp_path / other)) is None
    assert readers.get_reader([ANATOMICAL, EXAMPLE4D]) is None


@pytest.mark.parametrize("path", [ANATOMICAL, EXAMPLE4D, MNI], ids=["las", "oblique", "mni"])
def test_open_gives_a_layer_whose_world_is_nibabel_ras_reversed(make_napari_viewer, path):
    viewer = make_napari_viewer()
    (layer,) = viewer.open(path, plugin=PLUGIN)
    img = nib.load(path)
    # interior voxels: round-off puts an oblique volume's faces a hair outside
    n = np.asarray(img.shape[:3])
    ijk = np.random.default_rng(0).integers(1, n - 1, size=(50, 3)).astype(float)
    four = layer.ndim == 4  # example4d: one 4D layer, frame axis first
    assert four == (path == EXAMPLE4D)
    frame0 = np.c_[np.zeros(len(ijk)), ijk[:, ::-1]] if four else ijk[:, ::-1]
    world = np.asarray(layer._data_to_world(frame0))[:, -3:]
    np.testing.assert_allclose(world[:, ::-1], nib.affines.apply_affine(img.affine, ijk))
    assert [f"{u:~}" for u in layer.units][-3:] == ["mm"] * 3
    meta = layer.metadata["napari_curved_sections"]
    assert meta["role"] == "volume" and Path(meta["source"]).name == Path(path).name
    assert meta["header"]["format"] == "nifti"
    np.testing.assert_allclose(meta["header"]["voxel_size"], img.header.get_zooms()[:3][::-1])
    # the plugin's volume view samples exactly where nibabel says
    src = api.VolumeSource.from_layer(layer)
    vals, inside = src.sample(world, order=0)
    ref = np.asarray(img.dataobj)
    ref = ref[..., 0] if ref.ndim == 4 else ref
    assert inside.all()
    np.testing.assert_array_equal(vals, ref[tuple(ijk.astype(int).T)])


def test_dicom_folder_opens_one_layer_per_series(make_napari_viewer, tmp_path):
    vol = open_volume(EXAMPLE4D)
    data = vol.levels[0].compute()
    write_series(tmp_path / "f" / "a", data, vol.affine, description="BOLD frame 0")
    write_series(tmp_path / "f" / "b", data[:, ::2, ::2] // 2, vol.affine, description="small")
    write_series(tmp_path / "f" / "loc", data[:1], vol.affine, description="localizer")
    viewer = make_napari_viewer()
    layers = viewer.open(str(tmp_path / "f"), plugin=PLUGIN)
    assert sorted(ly.name for ly in layers) == ["BOLD frame 0", "small"]
    bold = viewer.layers["BOLD frame 0"]
    idx = np.array([[0.0, 0.0, 0.0], [5.0, 17.0, 33.0], [23.0, 95.0, 127.0]])
    dcm = open_volume(tmp_path / "f", series="BOLD frame 0")
    np.testing.assert_allclose(
        bold._data_to_world(idx), idx @ dcm.affine[:3, :3].T + dcm.affine[:3, 3], atol=1e-9
    )
    assert bold.metadata["napari_curved_sections"]["header"]["modality"] == "MR"


def test_bad_scans_add_no_layer_and_say_why(make_napari_viewer, notifications, tmp_path):
    viewer = make_napari_viewer()
    (tmp_path / "bad.nii").write_bytes(b"\x01" * 500)
    raw = Path(ANATOMICAL).read_bytes()
    (tmp_path / "short.nii").write_bytes(raw[: len(raw) // 2])
    gz = Path(MNI).read_bytes()
    (tmp_path / "short.nii.gz").write_bytes(gz[: len(gz) // 2])
    (tmp_path / "damaged.nii.gz").write_bytes(gz[:5000] + bytes(3000) + gz[8000:])
    names = ("bad.nii", "short.nii", "short.nii.gz", "damaged.nii.gz")
    for name in names:
        out = readers.read_scan(str(tmp_path / name))
        assert out == [(None,)]
    assert len(viewer.layers) == 0
    errs = notifications["error"]
    assert len(errs) == len(names)
    assert "not a readable NIfTI" in errs[0] and "truncated NIfTI" in errs[1]
    assert "truncated .nii.gz" in errs[2] and "corrupt gzip" in errs[3]
    # a missing slice is no longer refused: opened on its true positions, said once
    write_series(tmp_path / "gap", np.zeros((6, 8, 8)), np.eye(4), skip=(3,))
    ((data, _, kind),) = readers.read_scan(str(tmp_path / "gap"))
    assert kind == "image" and data.shape == (6, 8, 8)
    assert len(notifications["info"]) == 1 and "1 missing slice" in notifications["info"][0]


def _screen_side(viewer, layer):
    """(row, col) centre of the bright voxels on the screen, as fractions of the canvas."""
    shot = viewer.screenshot(canvas_only=True, flash=False)[..., :3].astype(float).sum(-1)
    rows, cols = np.nonzero(shot > 0.5 * shot.max())
    return rows.mean() / shot.shape[0], cols.mean() / shot.shape[1]


def test_radiological_axial_display_by_default(make_napari_viewer, tmp_path):
    """A bright block at the patient's right-anterior: upper left of an axial slice."""
    data = np.zeros((40, 40, 10), np.uint8)  # i = R, j = A, k = S (RAS, 2 mm)
    data[28:36, 28:36, :] = 255  # right (+x) and anterior (+y)
    nib.save(nib.Nifti1Image(data, np.diag([2.0, 2.0, 2.0, 1.0])), tmp_path / "ra.nii")
    viewer = make_napari_viewer(show=True)
    viewer.open(str(tmp_path / "ra.nii"), plugin=PLUGIN)
    viewer.dims.current_step = (5, 0, 0)
    viewer.reset_view()
    row, col = _screen_side(viewer, viewer.layers[0])
    assert row < 0.5 and col < 0.5  # anterior up, patient's right on the screen's left
    readers.set_display_convention(viewer, "neurological")
    row, col = _screen_side(viewer, viewer.layers[0])
    assert row < 0.5 and col > 0.5
    with pytest.raises(ValueError, match="convention must be one of"):
        readers.set_display_convention(viewer, "upside-down")


def _coons_over(viewer, layer):
    rims = []
    for i, s in enumerate((10.0, 30.0)):
        x = np.linspace(-50.0, 50.0, 5)
        pts = np.stack([np.full_like(x, s), -20.0 + 10 * np.cos(x / 30.0) + 5 * i, x], 1)
        rims.append(api.add_marker_curve(viewer, pts, name=f"rim{i}"))
    link = api.add_coons_surface(viewer, rims, layer, name="sheet")
    fa.flatten_surface(viewer, link.layer, method="parallel", pixel_size=2.0)
    return link


def test_sessions_remember_and_reopen_their_volume(make_napari_viewer, notifications, tmp_path):
    (tmp_path / "scans").mkdir()
    scan = tmp_path / "scans" / "gm.nii.gz"
    shutil.copy(MNI, scan)
    v1 = make_napari_viewer(show=True)
    (layer,) = v1.open(str(scan), plugin=PLUGIN)
    _coons_over(v1, layer)
    path = tmp_path / "s.curved.json"
    save_session(v1, path)
    fa.close_flat_views(v1)
    rec = load_document(path).source_volume
    assert rec.source == "scans/gm.nii.gz" and rec.shape == [189, 233, 197]
    assert rec.dtype == "uint8" and rec.units == "mm"
    np.testing.assert_allclose(rec.affine, open_volume(MNI).affine)
    # a new viewer without the volume: it is opened from the recorded (relative) path
    v2 = make_napari_viewer(show=True)
    session = open_session(v2, path)
    assert session.volume_layer is not None and session.volume_layer.name == "gm"
    assert "sheet" in session.surfaces
    assert any("opened the session's volume" in w for w in session.warnings)
    fa.close_flat_views(v2)
    # an open volume of that name with another geometry: a warning naming the difference
    v3 = make_napari_viewer(show=True)
    v3.add_image(np.zeros((189, 233, 197), np.uint8), name="gm", scale=(1, 1, 2), units="mm")
    session = open_session(v3, path)
    assert any("differs from the session's volume" in w and "voxel size" in w
               for w in session.warnings)  # fmt: skip
    fa.close_flat_views(v3)
    # the file is gone: a clear warning, the curves still come back
    scan.unlink()
    v4 = make_napari_viewer(show=True)
    session = open_session(v4, path)
    assert session.volume_layer is None and set(session.curves) == {"rim0", "rim1"}
    assert any("is gone" in w for w in session.warnings)


# ---- what modern scanners write: enhanced .dcm files, 4D, colour ------------------------------
def _enhanced_file(tmp_path):
    sys.path.insert(0, str(Path(__file__).parents[1] / "io"))
    pytest.importorskip("highdicom")
    from test_dicom_frames import _enhanced, _oblique

    vol = np.random.default_rng(2).integers(0, 900, size=(6, 10, 12)).astype(np.int16)
    paths = write_series(tmp_path / "single", vol, _oblique(), modality="CT")
    return _enhanced(paths, tmp_path / "enh" / "enhanced.dcm"), vol


def test_a_dropped_enhanced_dcm_file_opens_as_one_3d_layer(make_napari_viewer, tmp_path):
    from npe2 import PluginManager

    path, vol = _enhanced_file(tmp_path)
    assert readers.get_reader(str(path)) is readers.read_scan
    claimed = [r.command for r in PluginManager.instance().iter_compatible_readers([str(path)])]
    assert "napari-curved-sections.get_scan_reader" in claimed  # napari.yaml claims *.dcm
    viewer = make_napari_viewer()
    (layer,) = viewer.open(str(path), plugin=PLUGIN)
    assert layer.ndim == 3 and layer.data.shape == vol.shape
    np.testing.assert_array_equal(np.asarray(layer.data), vol)
    ref = open_volume(tmp_path / "single")
    idx = np.array([[0.0, 0.0, 0.0], [5.0, 9.0, 11.0]])
    np.testing.assert_allclose(
        layer._data_to_world(idx), idx @ ref.affine[:3, :3].T + ref.affine[:3, 3], atol=1e-5
    )


def test_colour_scans_open_as_rgb_layers(make_napari_viewer, tmp_path):
    rgb = np.random.default_rng(3).integers(0, 256, size=(5, 9, 11, 3)).astype(np.uint8)
    write_series(tmp_path / "rgb", rgb, np.diag([2.0, 1.0, 1.0, 1.0]))
    viewer = make_napari_viewer()
    (layer,) = viewer.open(str(tmp_path / "rgb"), plugin=PLUGIN)
    assert layer.rgb and layer.data.dtype == np.uint8 and layer.data.shape == rgb.shape
    src = api.VolumeSource.from_layer(layer)
    assert src.channels == 3


def _frames_nifti(tmp_path):
    """A 4D NIfTI whose frame t holds 100 (t + 1) everywhere (RAS 2 mm, 3 frames)."""
    data = np.stack([np.full((30, 30, 30), 100.0 * (t + 1), np.float32) for t in range(3)], -1)
    path = tmp_path / "frames.nii.gz"
    nib.save(nib.Nifti1Image(data, np.diag([2.0, 2.0, 2.0, 1.0])), path)
    return path


def test_4d_scan_is_one_layer_and_surfaces_follow_the_time_slider(make_napari_viewer, tmp_path):
    viewer = make_napari_viewer(show=True)
    (layer,) = viewer.open(str(_frames_nifti(tmp_path)), plugin=PLUGIN)
    assert layer.ndim == 4 and layer.axis_labels == ("t", "z", "y", "x")
    viewer.dims.current_step = (0, *viewer.dims.current_step[1:])
    assert api.VolumeSource.from_layer(layer).frame == 0
    x = np.linspace(10.0, 50.0, 5)
    rims = [
        api.add_marker_curve(viewer, np.stack([np.full_like(x, z), 20 + 0 * x, x], 1), name=n)
        for z, n in ((20.0, "a"), (40.0, "b"))
    ]
    link = api.add_coons_surface(viewer, rims, layer, name="sheet")
    ctl = fa.flatten_surface(viewer, link.layer, method="parallel", pixel_size=2.0)
    assert np.allclose(link.result.values[link.result.mask], 100.0)
    flat = np.asarray(ctl.result.image.data)
    assert np.allclose(flat[ctl.result.image.mask], 100.0)
    viewer.dims.current_step = (2, *viewer.dims.current_step[1:])
    assert api.VolumeSource.from_layer(layer).frame == 2
    assert link.wait() and ctl.wait()
    assert np.allclose(link.result.values[link.result.mask], 300.0)
    flat = np.asarray(ctl.result.image.data)
    assert np.allclose(flat[ctl.result.image.mask], 300.0)
    fa.close_flat_views(viewer)
