"""The CLI's output folders: unique names, staged writes, the marker, the tree lock."""

import json
import os
import re
import shutil
import signal
import stat

import numpy as np
import pytest
import tifffile
from hypothesis import given
from hypothesis import strategies as st

from napari_curved_sections.cli import main
from napari_curved_sections.cli.outputs import (
    MARKER,
    MAX_NAME,
    RESERVED,
    locked,
    safe_name,
    sweep,
    unique_dirs,
)
from napari_curved_sections.io import Document, save_document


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


# ---- never delete what the CLI did not write ----------------------------------------------
def _named(doc_data, tmp_path, *names, file="named.curved.json"):
    for surf, name in zip(doc_data["surfaces"], names, strict=True):
        surf["name"] = name
    path = tmp_path / "docs" / file
    path.parent.mkdir(exist_ok=True)
    save_document(Document.from_data(doc_data), path)
    return path


def _tree(folder):
    return {
        str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None
        for p in sorted(folder.rglob("*"))
    }


def test_surfaces_named_like_the_users_files_are_refused_and_nothing_is_deleted(
    doc_data, npy_volume, tmp_path, capsys
):
    out = tmp_path / "mine"
    (out / "data").mkdir(parents=True)
    (out / "data" / "important.txt").write_text("keep me")
    np.save(out / "vol.npy", np.arange(5))
    before = _tree(out)
    doc = _named(doc_data, tmp_path, "vol.npy", "data")
    rc, stdout, err = _run(capsys, doc, npy_volume, "--out", out)
    assert rc == 2 and len(err) == 1 and stdout == "", err
    assert "surface 'vol.npy'" in err[0] and "not a folder napari-curved-sections wrote" in err[0]
    assert _tree(out) == before


def test_a_surface_named_0_never_touches_an_ome_zarr_level(doc_data, npy_volume, tmp_path, capsys):
    zarr = pytest.importorskip("zarr")
    other = tmp_path / "other.ome.zarr"
    root = zarr.open_group(str(other), mode="w", zarr_format=3)
    root.create_array("0", shape=(8, 8, 8), dtype="f4", chunks=(4, 4, 4))[...] = 7.0
    before = _tree(other)
    doc = _named(doc_data, tmp_path, "0", "sheet")
    rc, _, err = _run(capsys, doc, npy_volume, "--out", other)
    assert rc == 2 and len(err) == 1 and "was not written by napari-curved-sections" in err[0]
    assert _tree(other) == before
    assert np.all(zarr.open_array(str(other / "0"))[...] == 7.0)


def test_a_file_added_to_a_surface_folder_is_kept(doc_path, npy_volume, tmp_path, capsys):
    out = tmp_path / "o"
    assert _run(capsys, doc_path, npy_volume, "--out", out)[0] == 0
    (out / "cpr" / "notes.txt").write_text("mine")
    rc, _, err = _run(capsys, doc_path, npy_volume, "--out", out)
    assert rc == 2 and len(err) == 1 and "holds 'notes.txt'" in err[0], err
    assert (out / "cpr" / "notes.txt").read_text() == "mine"
    (out / "cpr" / "notes.txt").unlink()
    assert _run(capsys, doc_path, npy_volume, "--out", out)[0] == 0  # ours again: replaced


@pytest.mark.parametrize("where", ["volume folder", "inside the volume", "document folder"])
def test_out_equal_to_inside_or_containing_an_input_is_refused(where, doc_path, tmp_path, capsys):
    zarr = pytest.importorskip("zarr")
    vol = tmp_path / "v.zarr"
    z, y, x = np.meshgrid(*(np.arange(40.0),) * 3, indexing="ij")
    zarr.open_array(str(vol), mode="w", shape=(40,) * 3, chunks=(20,) * 3, dtype="f8")[...] = (
        z + 2 * y + 3 * x
    )
    out = {"volume folder": vol, "inside the volume": vol / "sub", "document folder": tmp_path}
    before = _tree(tmp_path)
    rc, _, err = _run(capsys, doc_path, vol, "--out", out[where])
    assert rc == 2 and len(err) == 1, err
    assert re.search(r"--out .* (is|is inside|contains) the (volume|document)", err[0]), err
    assert _tree(tmp_path) == before


def test_a_dangling_symlink_out_is_named(doc_path, npy_volume, tmp_path, capsys):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "gone")
    rc, _, err = _run(capsys, doc_path, npy_volume, "--out", link)
    assert rc == 2 and len(err) == 1
    assert "symbolic link" in err[0] and "gone" in err[0] and "does not exist" in err[0]


def test_a_full_disk_names_the_surface(doc_path, npy_volume, tmp_path, capsys, monkeypatch):
    import errno

    import napari_curved_sections.io.export as export

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(export, "write_tiff", full)
    rc, _, err = _run(capsys, doc_path, npy_volume, "--out", tmp_path / "o")
    assert rc == 2 and len(err) == 1
    assert err[0].startswith("error: surface 'cpr': cannot write") and "No space left" in err[0]
    assert not (tmp_path / "o").exists()  # created for the run, empty: removed again


# ---- the lock ---------------------------------------------------------------------------
@pytest.mark.parametrize(("held", "run"), [("X", "X/sheet"), ("X/sheet", "X"), ("X", "X")])
def test_the_lock_covers_ancestors_and_descendants(
    held, run, doc_path, npy_volume, tmp_path, capsys
):
    with locked(tmp_path / held):
        rc, _, err = _run(capsys, doc_path, npy_volume, "--out", tmp_path / run)
    assert rc == 2 and len(err) == 1, err
    assert "another napari-curved-sections run" in err[0] and str(os.getpid()) in err[0]


def test_siblings_run_at_once_and_no_lock_is_left_behind(doc_path, npy_volume, tmp_path, capsys):
    with locked(tmp_path / "X" / "a"):
        rc, _, err = _run(capsys, doc_path, npy_volume, "--out", tmp_path / "X" / "b")
    assert rc == 0, err
    assert sorted(os.listdir(tmp_path / "X" / "b")) == ["cpr", "sheet"]
    for d in ("cpr", "sheet"):
        assert not any(
            ".lock" in n or n.endswith((".partial", ".old"))
            for n in os.listdir(tmp_path / "X" / "b" / d)
        )
    # a failed run leaves no lock either
    rc, _, _ = _run(capsys, doc_path, npy_volume, "--out", tmp_path / "X" / "b", "--level", "9")
    assert rc == 2 and sorted(os.listdir(tmp_path / "X" / "b")) == ["cpr", "sheet"]


def test_output_folders_follow_the_umask(doc_path, npy_volume, tmp_path, capsys):
    old = os.umask(0o027)
    try:
        assert _run(capsys, doc_path, npy_volume, "--out", tmp_path / "o" / "deep")[0] == 0
    finally:
        os.umask(old)
    for d in (tmp_path / "o", tmp_path / "o" / "deep", tmp_path / "o" / "deep" / "cpr"):
        assert stat.S_IMODE(d.stat().st_mode) == 0o750, d


# ---- leftovers of a killed run ------------------------------------------------------------
def test_killed_runs_are_swept_and_an_interrupted_swap_is_rolled_back(
    doc_path, npy_volume, tmp_path, capsys
):
    out = tmp_path / "o"
    assert _run(capsys, doc_path, npy_volume, "--out", out, "--surface", "cpr")[0] == 0
    before = _tree(out / "cpr")
    # SIGKILL between the two renames: the old result is aside, the new one still staged
    os.rename(out / "cpr", out / ".cpr.0123abcd.old")
    staged = out / ".cpr.89abcdef.partial"
    staged.mkdir()
    (staged / MARKER).write_text(json.dumps(
        {"written_by": "napari-curved-sections", "folder": "cpr", "entries": []}
    ))  # fmt: skip
    (staged / "image.tif").write_bytes(b"truncated")
    foreign = out / ".cpr.deadbeef.partial"  # no marker: not ours, left alone
    foreign.mkdir()
    notes = sweep(out)
    assert len(notes) == 1 and "restored" in notes[0]
    assert _tree(out / "cpr") == before
    assert sorted(os.listdir(out)) == [".cpr.deadbeef.partial", "cpr"]
    # an .old whose target is back is removed by the next run
    shutil.copytree(out / "cpr", out / ".cpr.00000000.old")
    rc, _, err = _run(capsys, doc_path, npy_volume, "--out", out, "--surface", "cpr")
    assert rc == 0 and sorted(os.listdir(out)) == [".cpr.deadbeef.partial", "cpr"], err


# ---- names ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("name", "folder"),
    [("CON", "_CON"), ("nul", "_nul"), ("COM1.txt", "_COM1.txt"), ("lpt9.tar.gz", "_lpt9.tar.gz"),
     ("console", "console"), ("a\x85b\u2028c", "a_b_c"), ("x" * 300, "x" * MAX_NAME)],
)  # fmt: skip
def test_reserved_names_and_line_separators_are_sanitized(name, folder):
    assert safe_name(name) == folder


@given(st.text(max_size=300))
def test_safe_name_is_always_a_portable_folder_name(name):
    out = safe_name(name)
    assert re.fullmatch(r"[A-Za-z0-9_.\-]+", out) and not out.startswith(".")
    assert not out.endswith(".") and len(out) <= MAX_NAME + 1
    assert out.split(".")[0].upper() not in RESERVED


def test_line_separators_in_a_surface_name_keep_the_summary_on_one_line(
    doc_data, npy_volume, tmp_path, capsys
):
    doc = _named(doc_data, tmp_path, "cp\x85r\u2028x", "sh\u2029eet")
    rc, stdout, err = _run(capsys, doc, npy_volume, "--out", tmp_path / "o")
    assert rc == 0, err
    assert len(stdout.splitlines()) == 2  # str.splitlines splits at NEL, U+2028, U+2029
    assert stdout.startswith("cp\\x85r\\u2028x: ruled")


# ---- every surface accounted for; integer dtypes kept ---------------------------------------
def test_every_surface_is_written_or_skipped_with_the_reason(
    doc_data, npy_volume, tmp_path, capsys
):
    doc_data["surfaces"].append({"name": "plain", "type": "coons", "curves": ["b", "c"]})
    doc = _named(doc_data, tmp_path, "cpr", "sheet", "plain")
    rc, stdout, err = _run(capsys, doc, npy_volume, "--out", tmp_path / "o")
    assert rc == 0 and len(stdout.splitlines()) == 2
    assert err == [
        "skipped: surface 'plain': no saved flattening; pass --surface 'plain' --method METHOD "
        "--pixel-size PX to flatten it"
    ]
    rc, stdout, err = _run(capsys, doc, npy_volume, "--out", tmp_path / "p", "--surface", "sheet")
    assert rc == 0 and err == [
        "skipped: surface 'cpr': not selected (--surface)",
        "skipped: surface 'plain': not selected (--surface)",
    ]


@pytest.mark.parametrize("dtype", ["uint8", "int16", "uint16", "bool"])
def test_integer_grey_volumes_keep_their_dtype_in_image_tif(dtype, doc_path, tmp_path, capsys):
    z, y, x = np.meshgrid(*(np.arange(40.0),) * 3, indexing="ij")
    values = {"uint8": z + 2 * y + 3 * x, "int16": 40 * (z - 2 * y + 3 * x) - 3000,
              "uint16": 300 * (z + y + x), "bool": (z + y + x) % 2}[dtype]  # fmt: skip
    vol = tmp_path / "v" / f"{dtype}.npy"
    vol.parent.mkdir()
    np.save(vol, values.astype(dtype))
    rc, _, err = _run(capsys, doc_path, vol, "--out", tmp_path / "o", "--surface", "sheet")
    assert rc == 0, err
    d = tmp_path / "o" / "sheet"
    image, floats = tifffile.imread(d / "image.tif"), tifffile.imread(d / "image_float.tif")
    mask = tifffile.imread(d / "mask.tif").astype(bool)
    stored = "uint8" if dtype == "bool" else dtype  # TIFF has no bool: 0 / 1 bytes
    assert image.dtype == np.dtype(stored) and floats.dtype == np.float64
    if dtype == "bool":
        ref = (np.rint(floats) > 0).astype(np.uint8)
    else:
        info = np.iinfo(dtype)
        ref = np.clip(np.rint(floats), info.min, info.max).astype(dtype)
    np.testing.assert_array_equal(image[mask], ref[mask])
    if dtype != "bool":  # linear data: trilinear sampling is exact in the float map
        c = tifffile.imread(d / "coords.tif")[mask]
        lin = {"uint8": [1, 2, 3], "int16": [40, -80, 120], "uint16": [300, 300, 300]}[dtype]
        np.testing.assert_allclose(floats[mask], c @ lin + (-3000 if dtype == "int16" else 0))
    assert json.loads((d / "flat.json").read_text())["files"]["image_float"] == "image_float.tif"
