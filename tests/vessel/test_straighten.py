"""The straightened CPR and volume: geometry against closed forms, values against scipy."""

from __future__ import annotations

import warnings

import dask.array as da
import numpy as np
import pytest
from _vessel_refs import crossings, map_coords, t_of_arc
from hypothesis import given, settings
from hypothesis import strategies as st

from napari_curved_sections import MarkerCurve, export_flat_view
from napari_curved_sections.vessel import (
    FoldedSectionWarning,
    StraightenedImage,
    straighten,
    straighten_volume,
)


def test_rows_span_the_curve_and_the_centre_column_is_the_curve(tube):
    img = straighten(tube.curve, tube.field, width=10, pixel_size=0.3, scale=tube.scale)
    h, w = img.shape
    assert (h - 1) * img.pixel_size == pytest.approx(tube.curve.length, rel=1e-12)
    assert abs(img.pixel_size - 0.3) <= 0.3 / (h - 1)
    np.testing.assert_allclose(img.s, np.arange(h) * img.pixel_size, rtol=0, atol=1e-9)
    assert w % 2 == 1 and img.lateral[w // 2] == 0
    centre = img.coords[:, w // 2]
    for r in (0, h // 3, h - 1):
        ref = tube.curve(np.array([t_of_arc(tube.curve, img.s[r])]))[0]
        np.testing.assert_allclose(centre[r], ref, atol=1e-8)
    # consecutive rows are one pixel of arc apart (chord = px (1 − κ² px² / 24))
    chords = np.linalg.norm(np.diff(centre, axis=0), axis=1)
    np.testing.assert_allclose(chords, img.pixel_size, rtol=2e-3)


def test_a_cpr_redone_on_cached_frames_equals_one_on_a_new_curve(tube):
    """The rows' frames are cached with the curve (CurveFrames.rows): a second CPR, and one
    at another angle, are the ones of a curve never seen, bit for bit; results are copies."""
    opts = {"width": 8, "pixel_size": 0.4, "scale": tube.scale}
    first = straighten(tube.curve, tube.field, **opts)
    again = straighten(tube.curve, tube.field, **opts, angle=30.0)
    fresh = straighten(MarkerCurve(tube.curve.points), tube.field, **opts, angle=30.0)
    for name in ("data", "coords", "folded", "points", "tangent", "normal", "curvature"):
        np.testing.assert_array_equal(getattr(again, name), getattr(fresh, name), name)
    np.testing.assert_array_equal(first.points, fresh.points)
    assert not np.shares_memory(first.points, again.points)


def test_columns_are_perpendicular_offsets_along_the_frame(tube):
    img = straighten(tube.curve, tube.field, width=10, pixel_size=0.3, scale=tube.scale)
    w = img.shape[1]
    rel = img.coords - img.coords[:, w // 2 : w // 2 + 1]
    np.testing.assert_allclose(np.einsum("hwi,hi->hw", rel, img.tangent), 0, atol=1e-9)
    np.testing.assert_allclose(
        np.linalg.norm(rel, axis=-1), np.abs(img.lateral)[None, :].repeat(len(rel), 0),
        atol=1e-9,
    )  # fmt: skip


def test_the_band_has_the_true_width_and_stays_centred(tube):
    img = straighten(tube.curve, tube.field, width=10, pixel_size=0.25, scale=tube.scale)
    assert img.mask[:, np.abs(img.lateral) <= tube.r + 1.5].all() and not img.folded.any()
    lo, hi = np.array([crossings(row, img.lateral) for row in img.data]).T
    tol = tube.crossing_tol
    np.testing.assert_allclose(hi - lo, 2 * tube.r, atol=2 * tol)
    np.testing.assert_allclose((hi + lo) / 2, 0.0, atol=tol)


def test_values_are_trilinear_samples_at_coords(tube):
    img = straighten(tube.curve, tube.labels, width=8, pixel_size=0.4, scale=tube.scale)
    ref = map_coords(tube.labels, img.coords, tube.scale)
    np.testing.assert_allclose(img.data, ref, atol=1e-12)
    near = straighten(tube.curve, tube.labels, width=8, pixel_size=0.4, scale=tube.scale, order=0)
    assert near.data.dtype == np.uint8
    np.testing.assert_array_equal(near.data, map_coords(tube.labels, img.coords, tube.scale, 0))


@pytest.mark.parametrize("slab", ["mean", "max", "min"])
def test_slab_combines_layers_along_the_binormal(tube, slab):
    kw = dict(width=8, pixel_size=0.4, scale=tube.scale)
    img = straighten(tube.curve, tube.field, thickness=1.2, slab=slab, **kw)
    n = int(np.ceil(1.2 / 0.4 - 1e-9)) + 1  # layers one smallest voxel edge apart at most
    offs = np.linspace(-0.6, 0.6, n)
    layers = np.stack(
        [
            map_coords(tube.field, img.coords + o * img.binormal[:, None, :], tube.scale)
            for o in offs
        ]
    )
    ref = {"mean": layers.mean(0), "max": layers.max(0), "min": layers.min(0)}[slab]
    np.testing.assert_allclose(img.data, ref, atol=1e-12)


def test_angle_turns_the_columns_about_the_curve(tube):
    kw = dict(width=8, pixel_size=0.4, scale=tube.scale)
    a = straighten(tube.curve, tube.field, **kw)
    b = straighten(tube.curve, tube.field, angle=90.0, **kw)
    np.testing.assert_allclose(b.normal, a.binormal, atol=1e-12)
    np.testing.assert_allclose(b.binormal, -a.normal, atol=1e-12)


def test_to_world_is_exact_between_pixels(tube):
    img = straighten(tube.curve, tube.field, width=8, pixel_size=0.4, scale=tube.scale)
    r, c = 10, 7
    np.testing.assert_array_equal(img.to_world(r, c), img.coords[r, c])
    # half a row down: curve(s + px/2) + l N(s + px/2), N rotation-minimizing
    p = img.to_world(r + 0.5, c + 0.25)
    s = (r + 0.5) * img.pixel_size
    x = tube.curve(np.array([t_of_arc(tube.curve, s)]))[0]
    lat = img.lateral[c] + 0.25 * img.pixel_size
    assert np.linalg.norm(p - x) == pytest.approx(abs(lat), abs=1e-9)
    tan = (img.tangent[r] + img.tangent[r + 1]) / 2
    assert abs((p - x) @ tan) < 1e-3 * abs(lat)  # perpendicular to the curve
    assert np.isnan(img.to_world(-1.5, 0)).all() and np.isnan(img.to_world(0, 1e6)).all()


def test_chunked_volume_gives_the_same_image_and_reads_only_touched_chunks(tube):
    kw = dict(width=8, pixel_size=0.4, scale=tube.scale)
    ref = straighten(tube.curve, tube.field, **kw)
    lazy = da.from_array(tube.field, chunks=(16, 16, 16))
    img = straighten(tube.curve, lazy, memory_budget=1 << 20, **kw)
    np.testing.assert_allclose(img.data, ref.data, rtol=0, atol=1e-14)  # summation order
    total = np.prod(lazy.numblocks)
    assert 0 < img.read_stats.chunks < total
    # every chunk read holds a voxel the samples need (independent count from the voxels)
    v = ref.coords.reshape(-1, 3) / tube.scale
    need = set()
    for corner in np.ndindex(2, 2, 2):
        idx = np.minimum(np.floor(v).astype(int) + corner, np.array(tube.shape) - 1) // 16
        need |= set(np.ravel_multi_index(idx.T, lazy.numblocks).tolist())
    assert set(img.read_stats.chunk_ids) <= need


def test_folding_is_flagged_where_the_band_passes_the_centre_of_curvature():
    radius = 5.0
    th = np.linspace(-np.pi / 4, 5 * np.pi / 4, 31)
    curve = MarkerCurve(np.stack([np.zeros_like(th), radius * np.sin(th), radius * np.cos(th)], 1))
    vol = np.ones((3, 50, 50))
    kw = dict(pixel_size=0.25, scale=(1, 1, 1), translate=(-1, -25, -25), up=(1, 0, 0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = straighten(curve, vol, width=7.0, angle=90.0, **kw)  # |l| <= 3.5 < R
    assert not ok.folded.any()
    with pytest.warns(FoldedSectionWarning, match=r"rows of the CPR fold.*use width < "):
        img = straighten(curve, vol, width=14.0, angle=90.0, **kw)
    # columns point along ±(towards the centre); folding exactly where l κ_N >= 1
    inward = img.curvature[:, :1] / np.linalg.norm(img.curvature, axis=1, keepdims=True)
    lat_in = img.lateral[None, :] * inward  # signed offset towards the centre
    # away from the natural spline's ends (straighter there than the circle)
    core = slice(len(img.s) // 6, -len(img.s) // 6)
    expect = lat_in[core] >= radius + 0.3
    assert img.folded[core][expect].all()
    assert not img.folded[core][lat_in[core] <= radius - 0.3].any()
    assert img.folded_rows[core].all()
    assert img.flat.info["folded_faces"].any()


def test_bad_input_says_what_to_change(tube):
    short = MarkerCurve([[0, 0, 0], [0, 0, 0.1]])
    with pytest.raises(ValueError, match=r"shorter than one pixel.*pixel_size <= 0\.1"):
        straighten(short, tube.field, width=5, pixel_size=0.5)
    with pytest.raises(ValueError, match=r"width=0\.1 is less than one pixel"):
        straighten(tube.curve, tube.field, width=0.1, pixel_size=0.5)
    with pytest.raises(TypeError, match="MarkerCurve"):
        straighten(tube.curve.points, tube.field, width=5, pixel_size=0.5)
    with pytest.raises(ValueError, match="memory_budget"):
        straighten(tube.curve, tube.field, width=5, pixel_size=0.1, memory_budget=1000)


def test_result_is_a_read_only_flat_image_that_exports(tube, tmp_path):
    import tifffile

    img = straighten(tube.curve, tube.field, width=6, pixel_size=0.5, scale=tube.scale)
    assert isinstance(img, StraightenedImage)
    with pytest.raises(ValueError, match="read-only"):
        img.data[0, 0] = 1
    flat = img.flat
    assert flat.n_vertices == img.data.size and not flat.flipped().any()
    # every pixel centre is a vertex of its face
    h, w = img.shape
    rr, cc = np.divmod(flat.faces[img.face.ravel()], w)
    here = np.arange(h * w)
    assert ((rr * w + cc) == here[:, None]).any(axis=1).all()
    files = export_flat_view(tmp_path, img, flat)
    np.testing.assert_array_equal(tifffile.imread(files["coords"]), img.coords)


def test_straightened_volume_is_lazy_and_matches_the_cpr(tube):
    kw = dict(width=6, pixel_size=0.4, scale=tube.scale)
    vol = straighten_volume(tube.curve, tube.field, depth=4, chunk_rows=20, **kw)
    assert vol.data.chunks[0][0] == 20 and len(vol.data.chunks[1]) == 1
    data = vol.data.compute()
    mid = data.shape[2] // 2
    assert vol.depth[mid] == 0
    np.testing.assert_allclose(data[:, :, mid], straighten(tube.curve, tube.field, **kw).data)
    coords = vol.coords.compute()
    np.testing.assert_allclose(data, map_coords(tube.field, coords, tube.scale), atol=1e-12)
    np.testing.assert_allclose(coords[5, 2, 7], vol.to_world(5, 2, 7), atol=1e-12)
    w2 = data.shape[1] // 2
    rel = coords - coords[:, w2 : w2 + 1, mid : mid + 1]
    np.testing.assert_allclose(np.einsum("hwdi,hi->hwd", rel, vol.tangent), 0, atol=1e-9)


def test_straightened_volume_exports_block_by_block(tube, tmp_path):
    import zarr

    from napari_curved_sections.vessel import export_straightened_volume

    vol = straighten_volume(
        tube.curve, tube.field, width=4, depth=2, pixel_size=0.5, scale=tube.scale, chunk_rows=32
    )
    path = export_straightened_volume(tmp_path / "cpr.ome.zarr", vol)
    root = zarr.open_group(str(path), mode="r")
    np.testing.assert_allclose(root["image/0"][...], vol.data.compute())
    np.testing.assert_allclose(np.moveaxis(root["coords/0"][...], 0, -1), vol.coords.compute())
    meta = root.attrs["napari-curved-sections"]
    assert meta["pixel_size"] == vol.pixel_size and meta["origin"] == list(vol.origin)
    ms = root["image"].attrs["ome"]["multiscales"][0]
    assert ms["datasets"][0]["coordinateTransformations"][0]["scale"] == [vol.pixel_size] * 3


@settings(max_examples=25)
@given(
    pts=st.lists(st.tuples(*[st.floats(-15, 15)] * 3), min_size=2, max_size=5),
    ps=st.floats(0.2, 2.0),
    angle=st.floats(-180, 180),
)
def test_cpr_grid_invariants(pts, ps, angle):
    pts = np.asarray(pts)
    if np.linalg.norm(np.diff(pts, axis=0), axis=1).min() < 1.0:
        return  # near-duplicate points: not what this tests
    curve = MarkerCurve(pts)
    if curve.length < ps:
        return
    vol = np.zeros((4, 4, 4), np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FoldedSectionWarning)
        img = straighten(curve, vol, width=4 * ps, pixel_size=ps, angle=angle)
    h, w = img.shape
    assert (h - 1) * img.pixel_size == pytest.approx(curve.length, rel=1e-12)
    assert abs(img.pixel_size - ps) <= ps / 2
    frame = np.stack([img.tangent, img.normal, img.binormal], axis=1)  # (H, 3, 3)
    eye = np.broadcast_to(np.eye(3), frame.shape)
    np.testing.assert_allclose(frame @ np.swapaxes(frame, 1, 2), eye, atol=1e-9)
    rel = img.coords - img.coords[:, w // 2 : w // 2 + 1]
    np.testing.assert_allclose(np.einsum("hwi,hi->hw", rel, img.tangent), 0, atol=1e-9)
    np.testing.assert_allclose(
        np.einsum("hwi,hi->hw", rel, img.normal), np.broadcast_to(img.lateral, (h, w)), atol=1e-9
    )
    np.testing.assert_allclose(img.coords[[0, -1], w // 2], curve(np.array([0.0, 1.0])), atol=1e-9)
    # folded exactly where 1 − l κ_N <= 0, or where a pixel steps backwards along the
    # curve from the row before (a corner sharper than the rows resolve)
    expect = img.lateral[None, :] * img.curvature[:, :1] >= 1
    mid = 0.5 * (img.tangent[1:] + img.tangent[:-1])
    expect[1:] |= np.einsum("rck,rk->rc", np.diff(img.coords, axis=0), mid) < 0
    np.testing.assert_array_equal(img.folded, expect)
