"""The CLI's output folders: unique names, staged writes, the marker, the tree lock."""

import json
import os
import signal

import numpy as np
import pytest

from napari_curved_sections.cli import main
from napari_curved_sections.cli.outputs import locked, unique_dirs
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
