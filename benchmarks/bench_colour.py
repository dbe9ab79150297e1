"""Cost of colour: RGB against the grey phantom, same surfaces, same process.

Rows:

* ``colour: flat view render, RGB phantom`` — ``FlatView.render()`` (exact: flattening +
  extraction + rounding back to uint8) of the chest-wall Coons surface on the colour
  phantom (in memory, uint8 (160, 256, 256, 3)). Peer: the same render on the grey CT
  phantom (int16), i.e. the speedup is grey time / colour time (< 1: colour costs more).
* ``colour: surface rebuild, RGB phantom`` — ``SurfaceLink.rebuild()`` (geometry,
  sampling, vertex colours and the layer update) of the aorta ruled surface in a shown 3D
  viewer, volumes hidden, without the repaint (here, on software OpenGL under load, one
  window repaint took 3-6 s whatever was drawn). Peer: the same on the grey CT layer
  (vertex values + colormap).

Ours and peer are timed alternately (median of each), so both see the same machine load.

Needs a display for the second row: without ``DISPLAY`` it re-runs itself under
``xvfb-run -a``.
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks._harness import Row, with_display

_PLUGIN = "napari-curved-sections"


def run(quick: bool) -> list[Row]:
    """Benchmark rows (see the module docstring)."""
    res = with_display("benchmarks.bench_colour", "_measure", quick)
    return [
        Row(
            "colour: flat view render, RGB phantom",
            res["flat_rgb"],
            "same render, grey CT",
            res["flat_grey"],
            f"{res['flat_pixels']} pixels; uint8 RGB out",
        ),
        Row(
            "colour: surface rebuild, RGB phantom",
            res["surface_rgb"],
            "same rebuild, grey CT",
            res["surface_grey"],
            f"{res['n_vertices']} vertices; vertex_colors vs values",
        ),
    ]


def _measure(quick: bool) -> dict:
    import napari
    from qtpy.QtWidgets import QApplication

    from napari_curved_sections import CoonsSurface, FlattenSpec
    from napari_curved_sections.flatview import FlatView
    from napari_curved_sections.plugin import viewer_api as api
    from napari_curved_sections.sample_data import make_phantom
    from napari_curved_sections.sample_data.colour import colour_levels

    repeat = 3 if quick else 7
    p = make_phantom("small")
    grey = np.asarray(p.levels[0])
    rgb = np.asarray(colour_levels(p)[0])
    surf = CoonsSurface([np.asarray(p.curves[f"coons_{i}"], float) for i in range(1, 5)])
    spec = FlattenSpec(pixel_size=float(p.scale.min()))
    views = {
        k: FlatView(surf, v, scale=p.scale, translate=p.translate, spec=spec)
        for k, v in (("grey", grey), ("rgb", rgb))
    }
    flat = _interleaved({k: v.render for k, v in views.items()}, repeat)
    res = {f"flat_{k}": t for k, t in flat.items()}
    res["flat_pixels"] = int(np.prod(views["rgb"].render().image.shape))

    app = QApplication.instance() or QApplication([])
    viewer = napari.Viewer(show=True)
    viewer.window.resize(1024, 768)
    viewer.open_sample(_PLUGIN, "phantom_small")
    viewer.open_sample(_PLUGIN, "phantom_colour")
    from napari_curved_sections.plugin.samples import wait_for_sample

    wait_for_sample(viewer)  # the curves come one per event-loop turn
    viewer.dims.ndisplay = 3
    for ly in viewer.layers:  # software OpenGL: 3D volume rendering would dominate
        ly.visible = type(ly).__name__ != "Image"
    links = {
        key: api.add_ruled_surface(viewer, "aorta curve", name, width=40.0, name=key)
        for key, name in (("grey", "phantom CT"), ("rgb", "phantom colour"))
    }
    app.processEvents()
    for key, t in _interleaved({k: lk.rebuild for k, lk in links.items()}, 3 * repeat).items():
        res[f"surface_{key}"] = t
    res["n_vertices"] = len(links["rgb"].layer.data[0])
    viewer.close()
    app.processEvents()
    return res


def _interleaved(fns: dict, repeat: int) -> dict:
    """Median seconds of each ``fns[key]()``, timed alternately (same machine load)."""
    for fn in fns.values():
        fn()  # warm-up
    times = {key: [] for key in fns}
    for _ in range(repeat):
        for key, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[key].append(time.perf_counter() - t0)
    return {key: float(np.median(ts)) for key, ts in times.items()}
