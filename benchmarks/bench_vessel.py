"""Vessel benchmarks (issue 13): straightened CPR and cross-sections vs scipy.

Rows (ratios against ``scipy.ndimage.map_coordinates(order=1)`` on the same points, i.e.
the peer is given the sample positions our call computes; ours includes computing them —
arc-length inversion, rotation-minimizing frames — so the ratio is conservative; a curve's
frames are cached with it, as when a CPR is redone at another angle, width or frame, and
the note gives the time for a curve never seen, e.g. after an edit):

* ``straighten`` — a CPR of 2001 rows × 161 columns (501 × 81 with ``--quick``) along a
  helix (radius of curvature 62 voxels, band 40 voxels wide) through a 256³ float32 numpy
  volume.
* ``cross_section`` — one 257² section (129² quick) perpendicular to that helix, the unit of
  work of a slider step (a new section on screen).
* ``straighten zarr`` — the CPR from a 512³ uint8 zarr volume on disk (64³ chunks): ours
  reads only the chunks the band touches (the note counts them against all chunks), the peer
  is ``dask_image.ndinterp.map_coordinates`` (benchmark-only; n/a when missing).

* ``slider step`` — in a shown viewer (Xvfb), one step of the cross-section panel
  (``CrossSectionView.set_position``: new section sampled, layer updated, marker moved,
  canvas repainted) on a 256³ volume, 201² section (101² quick) vs napari's floor in the
  same run: the same canvas taking new data of that shape for its Image layer and
  repainting. Without ``DISPLAY`` the measurement re-runs itself under ``xvfb-run -a``.
* ``CPR angle step`` — in the same viewer, one step of the CPR's rotation slider
  (``CPRView.set_angle``: the CPR re-straightened, its layers updated, the flat canvas
  repainted; the ``helix`` CPR, 40 voxels wide) vs the same canvas taking new data of that
  shape and repainting.

The note gives the largest difference from scipy (float64 trilinear at the same points).
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._harness import Row, median_time, with_display


def _helix(center=128.0, a=60.0, c=12.0, turns=2.5):
    from napari_curved_sections import MarkerCurve

    th = np.linspace(0, 2 * np.pi * turns, 60)
    z = center - c * np.pi * turns + c * th
    return MarkerCurve(np.stack([z, center + a * np.sin(th), center + a * np.cos(th)], 1))


def _scipy(vol, world):
    from scipy import ndimage as ndi

    v = np.moveaxis(world, -1, 0).reshape(3, -1)
    return ndi.map_coordinates(vol, v, order=1, mode="constant", output=np.float64)


def run(quick: bool) -> list[Row]:
    return [_row_straighten(quick), _row_section(quick), _row_zarr(quick), *_rows_slider(quick)]


def _rows_slider(quick: bool) -> list[Row]:
    res = with_display("benchmarks.bench_vessel", "_slider", quick)
    n = res["shape"][0]
    h, w = res["cpr_shape"]
    return [
        Row(
            f"slider step: cross-section {n}² on screen",
            res["step"],
            "napari image set + repaint",
            res["floor"],
            f"median of {res['n']}; p95 {res['p95'] * 1e3:.0f} ms; speedup < 1: how many "
            "repaints' worth a step takes",
        ),
        Row(
            f"CPR angle step: {h}x{w} CPR on screen",
            res["angle_step"],
            "napari image set + repaint",
            res["angle_floor"],
            f"median of {res['n']}; re-straightened each step",
        ),
    ]


def _slider(quick: bool) -> dict:
    """Median seconds of a section step and of napari's floor on the same canvas."""
    import napari
    from qtpy.QtWidgets import QApplication

    from napari_curved_sections.plugin import vessel
    from napari_curved_sections.plugin.viewer_api import add_marker_curve

    viewer = napari.Viewer(show=True)
    try:
        viewer.window.resize(1600, 1000)
        viewer.add_image(_volume(), name="vol")
        curve = _helix()
        add_marker_curve(viewer, curve.points, name="helix")
        n = 100 if quick else 200
        xs = vessel.add_cross_sections(viewer, "helix", "vol", size=n * 0.5, pixel_size=0.5)
        steps = 20 if quick else 60

        def timed(action, canvas=xs.canvas.qt_viewer.canvas._scene_canvas):
            times = []
            for k in range(steps + 3):
                QApplication.processEvents()
                t0 = time.perf_counter()
                action(k)
                canvas.native.repaint()
                QApplication.processEvents()
                times.append(time.perf_counter() - t0)
            return np.asarray(times[3:])

        ds = curve.length / (steps + 4)
        step = timed(lambda k: xs.set_position((k + 1) * ds))
        data = np.asarray(xs.layer.data, dtype=np.float64)
        floor = timed(lambda k: setattr(xs.layer, "data", data + 1e-3 * k))
        cpr = vessel.add_straightened_cpr(viewer, "helix", "vol", width=40.0, pixel_size=1.0)
        flat_canvas = cpr.canvas.qt_viewer.canvas._scene_canvas
        angle = timed(lambda k: cpr.set_angle(5.0 * (k + 1)), flat_canvas)
        cpr_data = np.asarray(cpr.layer.data, dtype=np.float64)
        angle_floor = timed(lambda k: setattr(cpr.layer, "data", cpr_data + 1e-3 * k), flat_canvas)
        return {
            "angle_step": float(np.median(angle)),
            "angle_floor": float(np.median(angle_floor)),
            "cpr_shape": list(cpr_data.shape),
            "step": float(np.median(step)),
            "p95": float(np.percentile(step, 95)),
            "floor": float(np.median(floor)),
            "n": steps,
            "shape": list(data.shape),
        }
    finally:
        viewer.close()


def _volume():
    rng = np.random.default_rng(0)
    return rng.random((256, 256, 256), dtype=np.float32)


def _row_straighten(quick: bool) -> Row:
    from napari_curved_sections import MarkerCurve
    from napari_curved_sections.vessel import straighten

    vol = _volume()
    curve = _helix()
    ps = curve.length / (500 if quick else 2000)
    width = 40.0
    repeat = 3 if quick else 7
    img = straighten(curve, vol, width=width, pixel_size=ps)
    ours = median_time(lambda: straighten(curve, vol, width=width, pixel_size=ps), repeat)
    peer = median_time(lambda: _scipy(vol, img.coords), repeat)
    # a curve never seen (a new edit): its arc-length table and frames are computed too
    cold = median_time(
        lambda: straighten(MarkerCurve(curve.points), vol, width=width, pixel_size=ps), repeat
    )
    err = float(np.max(np.abs(img.data.ravel() - _scipy(vol, img.coords))))
    h, w = img.shape
    folded = " (folds!)" if img.folded.any() else ""
    return Row(
        f"straighten {h}x{w} (numpy 256³ f32)",
        ours,
        "scipy map_coordinates o1",
        peer,
        f"same points, frames cached with the curve; a new curve {cold * 1e3:.1f} ms "
        f"({peer / cold:.2f}x); max |diff| {err:.1e}{folded}",
    )


def _row_section(quick: bool) -> Row:
    from napari_curved_sections.vessel import cross_section

    vol = _volume()
    curve = _helix()
    n = 128 if quick else 256
    size, ps = 64.0, 64.0 / n
    s = 0.37 * curve.length
    repeat = 5 if quick else 21
    sec = cross_section(curve, vol, s, size=size, pixel_size=ps)
    ours = median_time(lambda: cross_section(curve, vol, s, size=size, pixel_size=ps), repeat)
    peer = median_time(lambda: _scipy(vol, sec.coords), repeat)
    err = float(np.max(np.abs(sec.data.ravel() - _scipy(vol, sec.coords))))
    return Row(
        f"cross_section {sec.shape[0]}² (numpy 256³ f32)",
        ours,
        "scipy map_coordinates o1",
        peer,
        f"one slider step; same points; max |diff| {err:.1e}",
    )


def _row_zarr(quick: bool) -> Row:
    import zarr

    from napari_curved_sections.vessel import straighten

    shape, chunk = (512, 512, 512), 64
    tmp = Path(tempfile.mkdtemp(prefix="bench_vessel_"))
    try:
        path = str(tmp / "vol.zarr")
        z = zarr.create_array(store=path, shape=shape, chunks=(chunk,) * 3, dtype="uint8")
        zz = np.arange(chunk)
        for k in range(0, shape[0], chunk):
            slab = np.add.outer(np.add.outer(zz + k, np.arange(512) // 3), np.arange(512) // 5)
            z[k : k + chunk] = slab.astype(np.uint8)
        arr = zarr.open_array(path, mode="r")
        curve = _helix(center=256.0, a=120.0, c=24.0)
        ps = curve.length / (500 if quick else 2000)
        width = 80.0
        repeat = 3 if quick else 5
        img = straighten(curve, arr, width=width, pixel_size=ps)
        ours = median_time(lambda: straighten(curve, arr, width=width, pixel_size=ps), repeat)
        n_chunks = (shape[0] // chunk) ** 3
        err = float(np.max(np.abs(img.data.ravel() - _scipy(np.asarray(arr), img.coords))))
        note = f"read {img.read_stats.chunks} of {n_chunks} chunks; max |diff| {err:.1e}"
        try:
            import dask.array as da
            from dask_image.ndinterp import map_coordinates as dmc
        except ImportError:
            return Row("straighten zarr 512³ u8", ours, "dask_image map_coordinates", None, note)
        lazy = da.from_zarr(arr)
        coords = np.moveaxis(img.coords, -1, 0).reshape(3, -1)

        def peer_fn():
            return np.asarray(dmc(lazy, coords, order=1))

        peer = median_time(peer_fn, repeat=1 if quick else 3, warmup=0)
        h, w = img.shape
        return Row(
            f"straighten zarr {h}x{w} (512³ u8, 64³ chunks)",
            ours,
            "dask_image map_coordinates",
            peer,
            f"{note} (peer: uint8 out)",
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
