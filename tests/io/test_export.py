"""Flat-view exports read back with tifffile / zarr / numpy reproduce measurements."""

import json

import numpy as np
import pytest
import tifffile
import zarr

import napari_curved_sections as ncs
from napari_curved_sections.io import (
    distortion_map,
    export_flat_view,
    flat_image_texcoords,
    read_ply,
    write_obj,
    write_ply,
    write_tiff,
)


@pytest.fixture(scope="module")
def ruled_view():
    """A ruled surface through a small in-memory volume whose value is z + 2y + 3x."""
    z, y, x = np.meshgrid(*(np.arange(40.0),) * 3, indexing="ij")
    scale = np.array([1.5, 1.0, 0.75])
    vol = z * scale[0] + 2 * y * scale[1] + 3 * x * scale[2]  # linear in world coords
    curve = ncs.MarkerCurve([[10, 10, 5], [20, 22, 12], [30, 15, 25.0]])
    ruled = ncs.RuledSurface(curve, 8.0, 20.0)
    flat = ncs.flatten_ruled(ruled)
    image = ncs.extract_texture(flat, vol, pixel_size=0.4, scale=scale)
    return flat, image, ncs.distortion(flat)


@pytest.fixture(scope="module")
def exported(ruled_view, tmp_path_factory):
    flat, image, dist = ruled_view
    out = tmp_path_factory.mktemp("export")
    files = export_flat_view(out, image, flat, dist=dist, formats=("tiff", "zarr"))
    return files


def test_files_and_sidecar(exported, ruled_view):
    _, image, dist = ruled_view
    for role in ("image", "mask", "distortion", "coords", "zarr", "ply", "obj", "sidecar"):
        assert exported[role].exists(), role
    info = json.loads(exported["sidecar"].read_text())
    assert info["pixel_size"] == image.pixel_size and info["units"] == "mm"
    assert info["origin"] == image.origin.tolist()
    assert info["shape"] == list(image.shape)
    assert info["distortion_mean"] == dist.mean
    assert info["files"]["coords"] == "coords.tif"


def test_tiff_maps_and_resolution(exported, ruled_view):
    _, image, dist = ruled_view
    coords = tifffile.imread(exported["coords"])
    assert coords.shape == (*image.shape, 3) and coords.dtype == np.float64
    np.testing.assert_array_equal(coords, image.coords)
    np.testing.assert_array_equal(tifffile.imread(exported["image"]), image.data)
    np.testing.assert_array_equal(tifffile.imread(exported["mask"]), image.mask.astype(np.uint8))
    d = tifffile.imread(exported["distortion"])
    on = image.face >= 0
    np.testing.assert_array_equal(d[on], dist.per_face[image.face[on]])
    assert np.isnan(d[~on]).all()
    with tifffile.TiffFile(exported["coords"]) as tif:
        page = tif.pages[0]
        num, den = page.tags["XResolution"].value
        assert page.tags["ResolutionUnit"].value == tifffile.RESUNIT.CENTIMETER
        px_mm = 10.0 * den / num  # pixels per cm -> mm per pixel
        assert px_mm == pytest.approx(image.pixel_size, rel=1e-6)
        meta = tif.shaped_metadata[0]
    assert meta["pixel_size"] == image.pixel_size and meta["origin"] == image.origin.tolist()


def test_measurement_reproduced_from_the_coordinate_map(exported, ruled_view):
    """Along an image row of a ruled flat view the surface is a straight ruling: the 3D
    distance of two pixels read from coords.tif equals their flat distance and to_world."""
    _, image, _ = ruled_view
    coords = tifffile.imread(exported["coords"])
    with tifffile.TiffFile(exported["coords"]) as tif:
        px = tif.shaped_metadata[0]["pixel_size"]
    rows, cols = np.nonzero(image.face >= 0)
    r = int(np.median(rows))
    on_row = cols[rows == r]
    c1, c2 = int(on_row.min()), int(on_row.max())
    d_file = np.linalg.norm(coords[r, c2] - coords[r, c1])
    assert d_file == pytest.approx((c2 - c1) * px, rel=1e-9)
    w = image.to_world([r, r], [c1, c2])
    assert d_file == pytest.approx(np.linalg.norm(w[1] - w[0]), rel=1e-12)
    # a fractional position through the flat mesh agrees with interpolating the map
    mid = image.to_world(r, 0.5 * (c1 + c2))
    np.testing.assert_allclose(mid, 0.5 * (coords[r, c1] + coords[r, c2]), atol=1e-9)


def test_image_values_match_the_volume_at_the_mapped_points(exported):
    img = tifffile.imread(exported["image"])
    mask = tifffile.imread(exported["mask"]).astype(bool)
    c = tifffile.imread(exported["coords"])[mask]
    expected = c[:, 0] + 2 * c[:, 1] + 3 * c[:, 2]  # the volume is linear in world coords
    np.testing.assert_allclose(img[mask], expected, atol=1e-9)


def test_ome_zarr(exported, ruled_view):
    _, image, dist = ruled_view
    root = zarr.open_group(str(exported["zarr"]), mode="r")
    assert root.metadata.zarr_format == 3
    ms = root["coords"].attrs["ome"]["multiscales"][0]
    assert [a["name"] for a in ms["axes"]] == ["c", "y", "x"]
    assert ms["axes"][1]["unit"] == "millimeter"
    tr = ms["datasets"][0]["coordinateTransformations"]
    assert tr[0] == {"type": "scale", "scale": [1.0, image.pixel_size, image.pixel_size]}
    assert tr[1]["translation"][1:] == image.origin.tolist()
    np.testing.assert_array_equal(np.moveaxis(root["coords/0"][...], 0, -1), image.coords)
    np.testing.assert_array_equal(root["image/0"][...], image.data)
    np.testing.assert_array_equal(root["distortion/0"][...], distortion_map(image, dist))
    assert root.attrs["napari-curved-sections"]["pixel_size"] == image.pixel_size


@pytest.mark.parametrize("binary", [True, False])
def test_ply_round_trip_is_exact(ruled_view, tmp_path, binary):
    flat, _, dist = ruled_view
    path = tmp_path / "s.ply"
    write_ply(path, flat, face_distortion=dist.per_face, binary=binary)
    back = read_ply(path)
    v = back["vertex"]
    np.testing.assert_array_equal(np.stack([v["z"], v["y"], v["x"]], -1), flat.xyz)
    np.testing.assert_array_equal(np.stack([v["u"], v["v"]], -1), flat.uv)
    np.testing.assert_array_equal(np.stack([v["flat_row"], v["flat_col"]], -1), flat.xy)
    np.testing.assert_array_equal(back["faces"], flat.faces)
    np.testing.assert_array_equal(back["face"]["D"], dist.per_face)


def test_ply_mesh_keeps_3d_areas(ruled_view, tmp_path):
    """A measurement outside napari: the PLY's 3D area equals the flat area (isometry)."""
    flat, _, _ = ruled_view
    write_ply(tmp_path / "s.ply", flat)
    m = read_ply(tmp_path / "s.ply")
    p = np.stack([m["vertex"][k] for k in ("x", "y", "z")], -1)[m["faces"]]
    area3 = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    q = np.stack([m["vertex"]["flat_row"], m["vertex"]["flat_col"]], -1)[m["faces"]]
    e1, e2 = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]
    area2 = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    assert area3 == pytest.approx(area2, rel=1e-9)


def test_obj_with_image_texcoords(ruled_view, tmp_path):
    flat, image, _ = ruled_view
    path = tmp_path / "s.obj"
    vt = flat_image_texcoords(flat, image)
    write_obj(path, flat, texcoords=vt)
    lines = path.read_text().splitlines()
    v = np.array([[float(x) for x in ln.split()[1:]] for ln in lines if ln.startswith("v ")])
    t = np.array([[float(x) for x in ln.split()[1:]] for ln in lines if ln.startswith("vt ")])
    f = np.array(
        [[int(tok.split("/")[0]) for tok in ln.split()[1:]] for ln in lines if ln.startswith("f ")]
    )
    np.testing.assert_array_equal(v[:, ::-1], flat.xyz)
    np.testing.assert_array_equal(t, vt)
    np.testing.assert_array_equal(f - 1, flat.faces)
    assert t.min() >= 0 and t.max() <= 1
    # a vertex's texel is the image pixel whose centre is nearest to its flat position
    h, w = image.shape
    k = flat.faces[len(flat.faces) // 2, 0]
    r, c = int((1 - t[k, 1]) * h), int(t[k, 0] * w)
    np.testing.assert_allclose(
        image.origin + np.array([r, c]) * image.pixel_size, flat.xy[k], atol=image.pixel_size
    )


def test_tiff_non_metric_units_and_channels(tmp_path):
    data = np.arange(24, dtype=np.uint16).reshape(2, 4, 3)
    write_tiff(tmp_path / "a.tif", data, pixel_size=0.25, units="px")
    np.testing.assert_array_equal(tifffile.imread(tmp_path / "a.tif"), data)
    with tifffile.TiffFile(tmp_path / "a.tif") as tif:
        assert tif.pages[0].tags["ResolutionUnit"].value == tifffile.RESUNIT.NONE
        assert tif.pages[0].tags["XResolution"].value == (4, 1)


def test_unknown_format_is_refused(ruled_view, tmp_path):
    flat, image, _ = ruled_view
    with pytest.raises(ValueError, match="unknown export formats"):
        export_flat_view(tmp_path, image, flat, formats=("png",))
