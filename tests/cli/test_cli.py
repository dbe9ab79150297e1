"""The batch CLI: end to end in subprocesses, volumes of every kind, pipeline-friendly errors."""

import argparse
import json
import subprocess
import sys

import numpy as np
import pytest
import tifffile
import zarr

from napari_curved_sections.cli import add_flatten_parser, byte_size, main
from napari_curved_sections.io import Document, document_for_phantom, save_document

SCALE = np.array([1.5, 1.0, 0.75])
SHIFT = np.array([2.0, -1.0, 0.5])


def _world_linear(shape=(40, 40, 40), scale=SCALE, shift=SHIFT):
    """A volume whose value is the world function z + 2y + 3x (so trilinear is exact)."""
    z, y, x = np.meshgrid(*(np.arange(n, dtype=np.float64) for n in shape), indexing="ij")
    return (
        (z * scale[0] + shift[0]) + 2 * (y * scale[1] + shift[1]) + 3 * (x * scale[2] + shift[2])
    )


def _cli(*args, check_rc=0):
    proc = subprocess.run(
        [sys.executable, "-m", "napari_curved_sections.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == check_rc, proc.stdout + proc.stderr
    return proc


@pytest.fixture(scope="module")
def small_doc(tmp_path_factory):
    doc = Document.from_data(
        {
            "format": "napari-curved-sections",
            "version": 1,
            "units": "mm",
            "curves": [
                {"name": "a", "points": [[10.0, 10.0, 5.0], [20.0, 22.0, 12.0], [30, 15, 20.0]]},
                {"name": "b", "points": [[10.0, 5.0, 5.0], [12.0, 20.0, 8.0], [10.0, 33.0, 10.0]]},
                {"name": "c", "points": [[40.0, 5.0, 18.0], [42.0, 20.0, 20.0], [40, 33, 22.0]]},
            ],
            "surfaces": [
                {"name": "cpr", "type": "ruled", "curves": ["a"], "width": 8.0, "theta": 20.0,
                 "flatten": {"method": "ruled", "pixel_size": 0.5}},
                {"name": "sheet", "type": "coons", "curves": ["b", "c"],
                 "flatten": {"method": "parallel", "pixel_size": 0.5, "focus": [0.5, 0.5]}},
            ],
        }
    )  # fmt: skip
    path = tmp_path_factory.mktemp("doc") / "small.curved.json"
    save_document(doc, path)
    return path


@pytest.fixture(scope="module")
def ome_zarr(tmp_path_factory):
    """An OME-NGFF 0.5 (zarr v3) volume with scale and translation."""
    path = tmp_path_factory.mktemp("vol") / "vol.ome.zarr"
    root = zarr.open_group(str(path), mode="w", zarr_format=3)
    arr = root.create_array("0", shape=(40, 40, 40), dtype="f8", chunks=(16, 16, 16))
    arr[...] = _world_linear()
    axes = [{"name": n, "type": "space", "unit": "millimeter"} for n in "zyx"]
    tr = [
        {"type": "scale", "scale": SCALE.tolist()},
        {"type": "translation", "translation": SHIFT.tolist()},
    ]
    root.attrs["ome"] = {
        "version": "0.5",
        "multiscales": [
            {"axes": axes, "datasets": [{"path": "0", "coordinateTransformations": tr}]}
        ],
    }
    return path


def _check_linear(out_dir):
    """Sampled values equal the world function at the exported coordinates."""
    img = tifffile.imread(out_dir / "image.tif")
    mask = tifffile.imread(out_dir / "mask.tif").astype(bool)
    c = tifffile.imread(out_dir / "coords.tif")
    assert mask.mean() > 0.5
    np.testing.assert_allclose(img[mask], c[mask] @ np.array([1.0, 2.0, 3.0]), atol=1e-9)


def test_sample_phantom_end_to_end(tmp_path):
    doc = tmp_path / "phantom.curved.json"
    save_document(document_for_phantom(), doc)
    proc = _cli("flatten", doc, "sample:phantom_small", "--out", tmp_path / "out", "--json")
    assert proc.stderr == ""  # not a terminal: no progress bar
    lines = [json.loads(x) for x in proc.stdout.splitlines()]
    assert [s["surface"] for s in lines] == ["aorta_cpr", "chest_wall"]
    ruled, coons = lines
    assert ruled["d_mean"] == pytest.approx(1.0, abs=1e-6)
    assert 1.0 < coons["d_mean"] < coons["d_max"] < 2.0
    assert ruled["bytes_read"] > 0 and ruled["chunks_read"] > 0
    for s in lines:
        d = tmp_path / "out" / s["surface"]
        img = tifffile.imread(d / "image.tif")
        assert img.shape == (s["height"], s["width"])
        info = json.loads((d / "flat.json").read_text())
        assert info["pixel_size"] == 0.5 and info["units"] == "mm"
        assert info["surface"] == s["surface"]
        assert (d / "surface.ply").exists() and (d / "surface.obj").exists()


def test_ome_zarr_volume_in_a_subprocess(tmp_path, small_doc, ome_zarr):
    out = tmp_path / "out"
    proc = _cli("flatten", small_doc, ome_zarr, "--out", out, "--format", "tiff,zarr")
    lines = proc.stdout.splitlines()
    assert len(lines) == 2 and lines[0].startswith("cpr: ruled ")
    assert "D mean 1.0000" in lines[0] and "-> " in lines[0]
    for name in ("cpr", "sheet"):
        _check_linear(out / name)
        assert (out / name / "flat.ome.zarr" / "zarr.json").exists()


def test_distributed_scheduler_gives_identical_output(tmp_path, small_doc, ome_zarr):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:
        rc = main(["flatten", str(small_doc), str(ome_zarr), "--out", str(tmp_path / "dist"),
                   "--scheduler", cluster.scheduler_address,
                   "--memory-budget", "8M"])  # fmt: skip
        assert rc == 0
    main(["flatten", str(small_doc), str(ome_zarr), "--out", str(tmp_path / "thr"),
          "--memory-budget", "8M"])  # fmt: skip
    for name in ("cpr", "sheet"):
        for f in ("image.tif", "coords.tif", "distortion.tif", "mask.tif"):
            a = tifffile.imread(tmp_path / "dist" / name / f)
            b = tifffile.imread(tmp_path / "thr" / name / f)
            np.testing.assert_array_equal(a, b)
        assert (tmp_path / "dist" / name / "surface.ply").read_bytes() == (
            tmp_path / "thr" / name / "surface.ply"
        ).read_bytes()


def test_plain_zarr_tiff_and_npy_volumes(tmp_path, small_doc, capsys):
    vol = _world_linear()
    z = zarr.open_array(
        str(tmp_path / "plain.zarr"), mode="w", shape=vol.shape, chunks=(16,) * 3, dtype="f8"
    )
    z[...] = vol
    np.save(tmp_path / "v.npy", vol)
    # ImageJ TIFF: spacing gives z, the resolution tags y/x; the origin comes from --translate
    tifffile.imwrite(
        tmp_path / "v.tif", vol.astype(np.float32), imagej=True,
        resolution=(1 / SCALE[2], 1 / SCALE[1]),
        metadata={"spacing": SCALE[0], "unit": "mm", "axes": "ZYX"},
    )  # fmt: skip
    cases = {
        "plain.zarr": ["--scale", *SCALE, "--translate", *SHIFT],
        "v.npy": ["--scale", *SCALE, "--translate", *SHIFT],
        "v.tif": ["--translate", *SHIFT],
    }
    for vname, extra in cases.items():
        out = tmp_path / vname.replace(".", "_")
        rc = main(["flatten", str(small_doc), str(tmp_path / vname), "--out", str(out),
                   "--surface", "sheet", "--no-mesh", *map(str, extra)])  # fmt: skip
        assert rc == 0, capsys.readouterr().err
        _check_linear(out / "sheet")
        assert not (out / "sheet" / "surface.ply").exists()
    assert capsys.readouterr().out.count("sheet: parallel") == 3


def test_overrides_method_pixel_size_and_focus(tmp_path, small_doc, ome_zarr, capsys):
    rc = main(["flatten", str(small_doc), str(ome_zarr), "--out", str(tmp_path),
               "--surface", "sheet", "--method", "radial", "--pixel-size", "0.25",
               "--focus", "0.5", "0.5", "--json"])  # fmt: skip
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["method"] == "radial" and s["pixel_size"] == 0.25
    assert json.loads((tmp_path / "sheet" / "flat.json").read_text())["method"] == "radial"


def test_bad_input_gives_one_line_and_status_2(tmp_path, small_doc, ome_zarr, cli_error):
    out = tmp_path / "o"
    bad = tmp_path / "bad.curved.json"
    bad.write_text('{"format": "napari-curved-sections", "version": 1, "curves": [{"name": 1}]}')
    future = tmp_path / "future.curved.json"
    future.write_text('{"format": "napari-curved-sections", "version": 7}')
    flat2d = tmp_path / "flat.zarr"
    zarr.open_array(str(flat2d), mode="w", shape=(4, 4), dtype="u1")[...] = 0
    assert "curves[0].name" in cli_error(["flatten", bad, ome_zarr, "--out", out])
    assert "version" in cli_error(["flatten", future, ome_zarr, "--out", out])
    assert "does not exist" in cli_error(["flatten", small_doc, tmp_path / "nope", "--out", out])
    assert "unknown sample" in cli_error(["flatten", small_doc, "sample:huge", "--out", out])
    assert "shape" in cli_error(["flatten", small_doc, flat2d, "--out", out])
    assert "ruled" in cli_error(
        ["flatten", small_doc, ome_zarr, "--out", out, "--surface", "sheet", "--method", "ruled"],
    )
    assert "no surface 'x'" in cli_error(
        ["flatten", small_doc, ome_zarr, "--out", out, "--surface", "x"]
    )
    assert "outside" in cli_error(
        ["flatten", small_doc, ome_zarr, "--out", out, "--surface", "sheet", "--focus", "2", "0"],
    )
    assert "--format" in cli_error(
        ["flatten", small_doc, ome_zarr, "--out", out, "--format", "png"]
    )
    assert "--pixel-size" in cli_error(
        ["flatten", small_doc, ome_zarr, "--out", out, "--pixel-size", "nan"]
    )
    assert "memory_budget" in cli_error(
        ["flatten", small_doc, ome_zarr, "--out", out, "--memory-budget", "1K"]
    )
    assert "required" in cli_error(["flatten", small_doc, ome_zarr])


def test_bad_input_in_a_subprocess_has_no_traceback(tmp_path, ome_zarr):
    bad = tmp_path / "bad.curved.json"
    bad.write_text("[" * 10_000)
    proc = _cli("flatten", bad, ome_zarr, "--out", tmp_path, check_rc=2)
    assert proc.stdout == "" and proc.stderr.count("\n") == 1
    assert proc.stderr.startswith("error: bad.curved.json: JSON nested deeper")


def test_mounts_into_another_parser(tmp_path, small_doc, ome_zarr, capsys):
    parser = argparse.ArgumentParser(prog="napari-curved-sections")
    add_flatten_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["flatten", str(small_doc), str(ome_zarr), "--out", str(tmp_path),
                              "--surface", "cpr", "--quiet"])  # fmt: skip
    assert args.func(args) == 0
    assert capsys.readouterr().out.startswith("cpr: ruled")


@pytest.mark.parametrize(
    ("text", "value"), [("1024", 1024), ("2K", 2000), ("1.5MiB", 1572864), ("3g", 3e9)]
)
def test_byte_size(text, value):
    assert byte_size(text) == value


def test_status_line_only_on_a_terminal(tmp_path, small_doc, ome_zarr, capsys, monkeypatch):
    argv = ["flatten", str(small_doc), str(ome_zarr), "--out", str(tmp_path), "--surface", "cpr"]
    assert main(argv) == 0
    assert capsys.readouterr().err == "skipped: surface 'sheet': not selected (--surface)\n"
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "cpr: sampling the volume" in captured.err  # the status line is cleared at the end
    assert captured.err.endswith("\r\x1b[Kskipped: surface 'sheet': not selected (--surface)\n")
    assert captured.out.startswith("cpr: ruled") and "\r" not in captured.out
    assert main([*argv, "--quiet"]) == 0
    assert "\r" not in capsys.readouterr().err


def test_ome_zarr_v04_pyramid(tmp_path, small_doc, capsys):
    """OME-NGFF 0.4 (zarr v2, multiscales at the top level) with two levels."""
    root = zarr.open_group(str(tmp_path / "v04.zarr"), mode="w", zarr_format=2)
    vol = _world_linear()
    root.create_array("0", shape=vol.shape, dtype="f8", chunks=(16,) * 3)[...] = vol
    root.create_array("1", shape=(20, 20, 20), dtype="f8", chunks=(16,) * 3)[...] = vol[
        ::2, ::2, ::2
    ]
    datasets = [
        {
            "path": str(i),
            "coordinateTransformations": [
                {"type": "scale", "scale": (SCALE * 2**i).tolist()},
                {"type": "translation", "translation": SHIFT.tolist()},
            ],
        }
        for i in range(2)
    ]
    root.attrs["multiscales"] = [{"version": "0.4", "axes": list("zyx"), "datasets": datasets}]
    out = tmp_path / "out"
    assert main(["flatten", str(small_doc), str(tmp_path / "v04.zarr"), "--out", str(out),
                 "--surface", "sheet", "--json"]) == 0  # fmt: skip
    s = json.loads(capsys.readouterr().out)
    assert s["level"] == 0  # 0.5 mm pixels need the full-resolution level
    _check_linear(out / "sheet")


def test_console_script_runs_flatten_without_napari(tmp_path, small_doc, ome_zarr):
    code = (
        "import sys; from napari_curved_sections.plugin.app import main;"
        f"rc = main(['flatten', {str(small_doc)!r}, {str(ome_zarr)!r}, '--out', "
        f"{str(tmp_path / 'o')!r}, '--quiet']);"
        "print(rc, 'napari' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.split()[-2:] == ["0", "False"], out.stderr
