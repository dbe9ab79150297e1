"""The batch CLI on colour and multichannel volumes: RGB / C-sample TIFFs, OME-Zarr with a
channel axis, the coordinate map; bad channel layouts refused before anything is written.
References: scipy's map_coordinates per channel at the exported coords."""

import numpy as np
import pytest
import tifffile
import zarr
from scipy import ndimage as ndi

from napari_curved_sections.cli import main
from napari_curved_sections.io import Document, save_document

SCALE = np.array([1.5, 1.0, 0.75])
SHIFT = np.array([2.0, -1.0, 0.5])
PX = 0.5


def colour_field(shape=(40, 40, 40), channels=3, dtype=np.uint8):
    z, y, x = np.indices(shape, dtype=float)
    top = np.iinfo(dtype).max
    fields = [
        0.5 + 0.4 * np.sin(z / 5.0),
        0.2 + 0.6 * y / shape[1],
        0.5 + 0.45 * np.cos(x / 4.0 + z / 9.0),
        0.1 + 0.8 * (x + y) / (shape[1] + shape[2]),
    ][:channels]
    return np.rint(np.stack(fields, -1) * top).astype(dtype)


@pytest.fixture(scope="module")
def doc(tmp_path_factory):
    d = Document.from_data(
        {
            "format": "napari-curved-sections",
            "version": 1,
            "units": "mm",
            "curves": [
                {"name": "b", "points": [[10.0, 5.0, 5.0], [12.0, 20.0, 8.0], [10.0, 33.0, 10.0]]},
                {"name": "c", "points": [[40.0, 5.0, 18.0], [42.0, 20.0, 20.0], [40, 33, 22.0]]},
            ],
            "surfaces": [
                {"name": "sheet", "type": "coons", "curves": ["b", "c"],
                 "flatten": {"method": "parallel", "pixel_size": PX, "focus": [0.5, 0.5]}},
            ],
        }
    )  # fmt: skip
    path = tmp_path_factory.mktemp("doc") / "colour.curved.json"
    save_document(d, path)
    return path


def _argv(doc, volume, out, *extra):
    return ["flatten", doc, volume, "--out", out, "--no-mesh", "--scale", *SCALE,
            "--translate", *SHIFT, *extra]  # fmt: skip


def _run(doc, volume, out, *extra):
    return main([str(a) for a in _argv(doc, volume, out, *extra)])


def _reference(vol, coords):
    vox = ((coords - SHIFT) / SCALE).T
    return np.stack(
        [
            ndi.map_coordinates(vol[..., c].astype(float), vox, order=1)
            for c in range(vol.shape[-1])
        ],
        -1,
    )


def _check(out, vol, photometric):
    with tifffile.TiffFile(out / "image.tif") as tif:
        page = tif.pages[0]
        image = page.asarray()
        assert page.samplesperpixel == vol.shape[-1]
        assert page.photometric == photometric
        res = page.tags["XResolution"].value, page.tags["YResolution"].value
        unit = page.tags["ResolutionUnit"].value
    with tifffile.TiffFile(out / "mask.tif") as tif:
        mask_page = tif.pages[0]
        assert (mask_page.tags["XResolution"].value, mask_page.tags["YResolution"].value) == res
        assert mask_page.tags["ResolutionUnit"].value == unit
        mask = mask_page.asarray().astype(bool)
    assert unit == tifffile.RESUNIT.CENTIMETER
    assert res[0][0] / res[0][1] == pytest.approx(1.0 / (PX * 0.1))
    assert image.dtype == vol.dtype and image.shape == (*mask.shape, vol.shape[-1])
    coords = tifffile.imread(out / "coords.tif")
    assert mask.mean() > 0.3
    ref = _reference(vol, coords[mask])
    assert np.abs(image[mask].astype(float) - ref).max() <= 0.5 + 1e-9
    return image, mask


def test_rgb_npy_flattens_to_an_rgb_uint8_tiff(tmp_path, doc, capsys):
    vol = colour_field()
    np.save(tmp_path / "rgb.npy", vol)
    assert _run(doc, tmp_path / "rgb.npy", tmp_path / "o") == 0, capsys.readouterr().err
    _check(tmp_path / "o" / "sheet", vol, tifffile.PHOTOMETRIC.RGB)


def test_rgb_tiff_volume_input(tmp_path, doc, capsys):
    vol = colour_field()
    tifffile.imwrite(tmp_path / "rgb.tif", vol, photometric="rgb")
    assert _run(doc, tmp_path / "rgb.tif", tmp_path / "o") == 0, capsys.readouterr().err
    _check(tmp_path / "o" / "sheet", vol, tifffile.PHOTOMETRIC.RGB)


def test_multichannel_zarr_gives_c_sample_tiff_and_ome_zarr_channel_axis(tmp_path, doc, capsys):
    vol = colour_field(channels=2, dtype=np.uint16)
    z = zarr.open_array(
        str(tmp_path / "mc.zarr"), mode="w", shape=vol.shape, chunks=(16, 16, 16, 2), dtype="u2"
    )
    z[...] = vol
    rc = _run(doc, tmp_path / "mc.zarr", tmp_path / "o", "--format", "tiff,zarr")
    assert rc == 0, capsys.readouterr().err
    out = tmp_path / "o" / "sheet"
    image, _ = _check(out, vol, tifffile.PHOTOMETRIC.MINISBLACK)
    root = zarr.open_group(str(out / "flat.ome.zarr"), mode="r")
    ms = root["image"].attrs["ome"]["multiscales"][0]
    assert [a["name"] for a in ms["axes"]] == ["c", "y", "x"]
    np.testing.assert_array_equal(np.moveaxis(root["image/0"][...], 0, -1), image)
    np.testing.assert_allclose(
        root["coords/0"][...].transpose(1, 2, 0), tifffile.imread(out / "coords.tif")
    )
    # a 3-channel uint8 volume forced to one sample per channel
    vol3 = colour_field()
    np.save(tmp_path / "rgb.npy", vol3)
    rc = _run(doc, tmp_path / "rgb.npy", tmp_path / "p", "--photometric", "minisblack")
    assert rc == 0
    _check(tmp_path / "p" / "sheet", vol3, tifffile.PHOTOMETRIC.MINISBLACK)


def test_bad_channel_layouts_are_refused_before_writing(tmp_path, doc, cli_error):
    np.save(tmp_path / "rgba.npy", colour_field(channels=4))
    out = tmp_path / "o"
    err = cli_error(_argv(doc, tmp_path / "rgba.npy", out, "--photometric", "rgb"))
    assert "4 channels" in err and "RGB needs exactly 3" in err
    np.save(tmp_path / "czyx.npy", np.moveaxis(colour_field(), -1, 0).copy())
    err = cli_error(_argv(doc, tmp_path / "czyx.npy", out))
    assert "channels must be the last axis" in err and "np.moveaxis(volume, 0, -1)" in err
    assert not out.exists()


def test_colour_phantom_sample_flattens_to_rgb(tmp_path, capsys):
    from napari_curved_sections.io import document_for_phantom
    from napari_curved_sections.sample_data import make_phantom
    from napari_curved_sections.sample_data.colour import colour_levels

    doc = tmp_path / "phantom.curved.json"
    save_document(document_for_phantom(), doc)
    argv = ["flatten", doc, "sample:phantom_colour", "--out", tmp_path / "o", "--no-mesh",
            "--surface", "chest_wall", "--pixel-size", "2.0"]  # fmt: skip
    assert main([str(a) for a in argv]) == 0, capsys.readouterr().err
    out = tmp_path / "o" / "chest_wall"
    with tifffile.TiffFile(out / "image.tif") as tif:
        assert tif.pages[0].photometric == tifffile.PHOTOMETRIC.RGB
        image = tif.pages[0].asarray()
    mask = tifffile.imread(out / "mask.tif").astype(bool)
    coords = tifffile.imread(out / "coords.tif")[mask]
    # the colour volume (its chunks equal evaluate_rgb: tests/sample_data) sampled by scipy
    p = make_phantom("small")
    vol = np.asarray(colour_levels(p)[0])
    vox = ((coords - p.translate) / p.scale).T
    ref = np.stack(
        [ndi.map_coordinates(vol[..., c].astype(float), vox, order=1) for c in range(3)], -1
    )
    assert np.abs(image[mask].astype(float) - ref).max() <= 0.5 + 1e-9
