"""Issue 16: lost/inconsistent outputs and unclear messages (CLI, session save, readers)."""

import json
import os
import re
import signal
import stat

import numpy as np
import pytest
import tifffile

from napari_curved_sections import (
    CoonsSurface,
    MarkerCurve,
    RuledSurface,
    distortion,
    flatten_parallel,
)
from napari_curved_sections._outputs import locked, unique_dirs
from napari_curved_sections.cli import main
from napari_curved_sections.io import Document, save_document
from napari_curved_sections.io._files import atomic_write_text
from napari_curved_sections.io.volumes import open_volume


def _run(capsys, *args):
    rc = main(["flatten", *map(str, args)])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err.strip().splitlines()


# ---- CLI outputs --------------------------------------------------------------------------
def test_empty_out_is_refused(doc_path, npy_volume, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run(capsys, doc_path, npy_volume, "--out", "")
    assert rc == 2 and err == ["error: --out is empty; give the output directory, e.g. --out out/"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small.curved.json", "vol.npy"]


@pytest.mark.parametrize("names", [("a/b", "a_b"), ("肺", "心"), ("..", "surface"), (".x", "x")])
def test_colliding_surface_names_get_unique_directories(
    names, doc_data, npy_volume, tmp_path, capsys
):
    data = doc_data
    data["surfaces"][0]["name"], data["surfaces"][1]["name"] = names
    doc = tmp_path / "c.curved.json"
    save_document(Document.from_data(data), doc)
    rc, out, err = _run(capsys, doc, npy_volume, "--out", tmp_path / "o", "--json")
    assert rc == 0, err
    dirs = [json.loads(line)["out"] for line in out.splitlines()]
    assert len(set(dirs)) == 2 and all(os.path.isdir(d) for d in dirs)
    metas = [json.load(open(os.path.join(d, "flat.json")))["surface"] for d in dirs]
    assert metas == list(names)
    assert len(err) == 1 and err[0].startswith("note: surface") and "collides" in err[0]


def test_unique_dirs_ignores_case():
    dirs, renamed = unique_dirs(["Chest", "chest"])
    assert dirs == {"Chest": "Chest", "chest": "chest-2"} and renamed == [("chest", "chest-2")]


def test_interrupted_rerun_leaves_the_old_surface_directory_intact(
    doc_path, npy_volume, tmp_path, capsys, monkeypatch
):
    out = tmp_path / "o"
    assert _run(capsys, doc_path, npy_volume, "--out", out)[0] == 0
    before = {p.name: p.read_bytes() for p in (out / "cpr").iterdir()}
    import napari_curved_sections.io.export as export

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(export, "write_ply", killed)  # dies after the TIFFs were written
    rc, _, err = _run(capsys, doc_path, npy_volume, "--out", out)
    assert rc == 130 and err == ["error: interrupted"]
    assert {p.name: p.read_bytes() for p in (out / "cpr").iterdir()} == before
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".napari")) == [
        "cpr",
        "sheet",
    ]  # no .partial directory left behind


def test_sigterm_is_handled_like_sigint(doc_path, npy_volume, tmp_path, capsys, monkeypatch):
    import napari_curved_sections.flatview as nfv

    real = nfv.texture_from_spec

    def terminated(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        return real(*args, **kwargs)

    monkeypatch.setattr(nfv, "texture_from_spec", terminated)
    before = signal.getsignal(signal.SIGTERM)
    rc, _, err = _run(capsys, doc_path, npy_volume, "--out", tmp_path / "o")
    assert rc == 143 and err == ["error: terminated"]
    assert signal.getsignal(signal.SIGTERM) is before  # restored
    assert not (tmp_path / "o" / "cpr").exists()


def test_a_second_run_into_a_locked_out_refuses(doc_path, npy_volume, tmp_path, capsys):
    out = tmp_path / "o"
    with locked(out):
        rc, _, err = _run(capsys, doc_path, npy_volume, "--out", out)
    assert rc == 2 and len(err) == 1 and "in use by another napari-curved-sections run" in err[0]
    assert str(os.getpid()) in err[0]
    assert _run(capsys, doc_path, npy_volume, "--out", out)[0] == 0  # released


def test_pixel_size_too_small_is_one_line_naming_a_pixel_size(
    doc_path, npy_volume, tmp_path, capsys
):
    rc, _, err = _run(
        capsys, doc_path, npy_volume, "--out", tmp_path / "o", "--pixel-size", "1e-9"
    )
    assert rc == 2 and len(err) == 1 and "use pixel_size >=" in err[0], err


# ---- session save -------------------------------------------------------------------------
def test_save_keeps_the_mode_and_uses_an_unpredictable_temp_name(tmp_path, doc_data):
    path = tmp_path / "s.curved.json"
    path.write_text("old")
    path.chmod(0o600)
    planted = tmp_path / "victim"
    planted.write_text("keep")
    os.symlink(planted, f"{path}.tmp-{os.getpid()}")  # the old predictable name
    save_document(Document.from_data(doc_data), path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert planted.read_text() == "keep"
    assert Document.from_json(path.read_text()).surfaces[0].name == "cpr"
    leftovers = {p.name for p in tmp_path.iterdir()} - {
        path.name,
        "victim",
        f"{path.name}.tmp-{os.getpid()}",
    }
    assert not leftovers


def test_save_through_a_symlink_writes_its_target(tmp_path, doc_data):
    real = tmp_path / "real.curved.json"
    real.write_text("old")
    link = tmp_path / "link.curved.json"
    link.symlink_to(real)
    save_document(Document.from_data(doc_data), link)
    assert link.is_symlink() and "napari-curved-sections" in real.read_text()


def test_a_new_file_gets_the_umask_mode(tmp_path):
    old = os.umask(0o027)
    try:
        written = atomic_write_text(tmp_path / "n.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(written).st_mode) == 0o640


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


# ---- degenerate geometry and messages -----------------------------------------------------
def test_complex_control_points_are_refused():
    with pytest.raises(ValueError, match="must be real coordinates; got complex"):
        MarkerCurve(np.array([[0, 0, 0], [1, 1j, 0]]))


def test_points_at_1e200_get_our_message():
    with pytest.raises(ValueError, match=r"coordinate of 1e\+200.*check the units"):
        MarkerCurve([[0, 0, 0], [1e200, 0, 0]])


@pytest.mark.parametrize("width", [1e300, 1e-300])
def test_degenerate_ruled_width_is_refused(width):
    curve = MarkerCurve([[10, 10, 5], [20, 22, 12], [30, 15, 20.0]])
    with pytest.raises(ValueError, match=re.escape(f"width={width:g} is degenerate")):
        RuledSurface(curve, width)


def test_collinear_coons_is_a_clear_message_not_linalgerror():
    line = CoonsSurface(
        [MarkerCurve([[0, 0, 0], [0, 0, 1.0]]), MarkerCurve([[0, 0, 3], [0, 0, 4.0]])]
    )
    with pytest.raises(ValueError, match="the surface is degenerate"):
        flatten_parallel(line, (0.5, 0.5))


def test_a_huge_plane_normal_is_normalized_without_overflow():
    b = MarkerCurve([[10, 5, 5], [12, 20, 8], [10, 33, 10.0]])
    c = MarkerCurve([[30, 5, 18], [32, 20, 20], [30, 33, 22.0]])
    surf = CoonsSurface([b, c])
    big = flatten_parallel(surf, (0.5, 0.5), normal=(1e308, 1e308, 0.0))
    unit = flatten_parallel(surf, (0.5, 0.5), normal=(1.0, 1.0, 0.0))
    np.testing.assert_allclose(big.normal, unit.normal)


def test_distortion_of_a_mesh_without_faces_is_an_error_not_inf():
    from napari_curved_sections import FlatMesh

    empty = FlatMesh(np.zeros((3, 2)), np.zeros((3, 3)), np.zeros((3, 2)), np.zeros((0, 3), int))
    with pytest.raises(ValueError, match="degenerate: it has no faces"):
        distortion(empty)
    collapsed = FlatMesh([[0, 0], [1, 0], [2, 0]], np.zeros((3, 3)), np.zeros((3, 2)), [[0, 1, 2]])
    with pytest.raises(ValueError, match="no face has a finite distortion"):
        distortion(collapsed)


@pytest.mark.parametrize("error", ["linalg", "numba"])
def test_linalg_and_numba_errors_never_reach_the_user_raw(
    error, doc_path, npy_volume, tmp_path, capsys, monkeypatch
):
    import napari_curved_sections.flatten as nfl

    def broken(*args, **kwargs):
        if error == "linalg":
            raise np.linalg.LinAlgError("Eigenvalues did not converge")
        from numba.core.errors import TypingError

        raise TypingError("No implementation of function\nmany\nlines")

    monkeypatch.setattr(nfl, "flatten", broken)
    rc, _, err = _run(capsys, doc_path, npy_volume, "--out", tmp_path / "o")
    assert rc == 2 and len(err) == 1
    assert "degenerate" in err[0] and "Traceback" not in err[0], err
