"""Real scans: the MNI grey-matter map (1 mm, 197 × 233 × 189, ``.nii.gz``).

Rows:

* ``scans: open GM .nii.gz in napari → first slice`` — ``viewer.open(path, plugin=...)``
  (the npe2 reader: header, lazy dask array, geometry) until the first axial slice is
  drawn (non-blank canvas). Peer: ``viewer.add_image`` of the same volume already in
  memory as a numpy array (drawing only).
* ``scans: flatten Coons over the cortex (.nii.gz)`` — the CLI's path: ``open_volume`` +
  the document's flattening + ``texture_from_spec`` (only the touched chunks read; the
  note gives chunks and bytes read). Peer: nibabel ``get_fdata()`` of the whole volume +
  the same flat mesh + ``scipy.ndimage.map_coordinates`` at every pixel.
* ``scans: flatten Coons over the cortex (.nii)`` — the same on the uncompressed file
  (memory-mapped, 64³ blocks). Same peer.

Needs a display for the first row: without ``DISPLAY`` it re-runs itself under
``xvfb-run -a``.
"""

from __future__ import annotations

import gzip
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._cortex import MNI, cortex_document
from benchmarks._harness import Row, median_time, with_display

_PLUGIN = "napari-curved-sections"


def run(quick: bool) -> list[Row]:
    """Benchmark rows (see the module docstring)."""
    rows = _flatten_rows(quick)
    res = with_display("benchmarks.bench_scans", "_open", quick)
    rows.insert(
        0,
        Row(
            "scans: open GM .nii.gz in napari → first slice",
            res["open"],
            "add_image(numpy in memory)",
            res["peer"],
            f"median of {res['n']}; includes reading the header and the slab of the slice",
        ),
    )
    return rows


def _first_slice(viewer, layer, app, t0) -> float:
    while time.perf_counter() - t0 < 60:
        app.processEvents()
        if layer.loaded:
            shot = viewer.screenshot(canvas_only=True, flash=False)
            if shot[..., :3].std() > 5:
                break
    return time.perf_counter() - t0


def _open(quick: bool) -> dict:
    import napari
    from qtpy.QtWidgets import QApplication

    from napari_curved_sections.io import open_volume

    app = QApplication.instance() or QApplication([])
    arr = open_volume(MNI).levels[0].compute()
    n = 3 if quick else 7
    ours, peer = [], []
    for _ in range(n):
        for key, out in (("ours", ours), ("peer", peer)):
            viewer = napari.Viewer(show=True)
            app.processEvents()
            t0 = time.perf_counter()
            if key == "ours":
                (layer,) = viewer.open(MNI, plugin=_PLUGIN)
            else:
                layer = viewer.add_image(arr, colormap="gray", contrast_limits=(0, 255))
            out.append(_first_slice(viewer, layer, app, t0))
            viewer.close()
            app.processEvents()
    return {"open": float(np.median(ours)), "peer": float(np.median(peer)), "n": n}


def _flatten_rows(quick: bool) -> list[Row]:
    import nibabel as nib
    from scipy.ndimage import map_coordinates

    from napari_curved_sections import flatten, texture_from_spec
    from napari_curved_sections.io import open_volume
    from napari_curved_sections.sampling import rasterize

    doc = cortex_document(open_volume(MNI))
    surface = doc.build_surfaces()["cortex"]
    spec = doc.surface("cortex").flatten
    tmp = Path(tempfile.mkdtemp())
    plain = tmp / "mni.nii"
    with gzip.open(MNI) as src, open(plain, "wb") as dst:
        shutil.copyfileobj(src, dst)
    repeat = 3 if quick else 7

    def peer(path):
        flat = flatten(surface, spec)
        img = nib.load(path)
        data = img.get_fdata()
        r = rasterize(flat.xy, flat.faces, spec.pixel_size, xyz=flat.xyz, uv=flat.uv)
        ijk = nib.affines.apply_affine(np.linalg.inv(img.affine), r.xyz[..., ::-1])
        return map_coordinates(data, np.moveaxis(ijk, -1, 0), order=1, mode="constant")

    rows = []
    for label, path in ((".nii.gz", MNI), (".nii", str(plain))):
        last = {}

        def ours(path=path, last=last):
            vol = open_volume(path)
            flat = flatten(surface, spec)
            last["image"] = texture_from_spec(flat, vol.levels, spec, affine=vol.affine)
            last["vol"] = vol

        t_ours = median_time(ours, repeat=repeat)
        t_peer = median_time(lambda path=path: peer(path), repeat=repeat)
        image, vol = last["image"], last["vol"]
        st = image.read_stats
        h, w = image.shape
        rows.append(
            Row(
                f"scans: flatten Coons over the cortex ({label})",
                t_ours,
                "get_fdata + map_coordinates",
                t_peer,
                f"{h}x{w} px 0.5 mm; read {st.chunks} of {int(np.prod(vol.levels[0].numblocks))}"
                f" chunks, {st.bytes / 2**20:.1f} of {vol.nbytes / 2**20:.1f} MiB",
            )
        )
    shutil.rmtree(tmp, ignore_errors=True)
    return rows
