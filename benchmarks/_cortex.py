"""A Coons surface over the cortex of the MNI grey-matter map (benchmarks, docs figure).

Four coronal arcs over the dorsal convexity, from the right to the left hemisphere, each
point ``depth`` mm inside the outer edge of the grey matter along its ray from a centre in
the brain; the Coons surface through them runs inside the cortical ribbon, so its flat
view shows the gyri (grey matter) and sulci. World ``(z, y, x) = (S, A, R)`` mm.
"""

from __future__ import annotations

import numpy as np

MNI = "/work/shared/data/mni152_gm_1mm.nii.gz"
#: coronal planes of the arcs (A, mm)
CORONAL = (-70.0, -40.0, -10.0, 20.0)


def cortex_arcs(volume, *, depth=3.0, threshold=0.35, n=11):
    """The arcs: ``n`` points each, world (S, A, R), ``depth`` mm inside the grey matter.

    Parameters
    ----------
    volume : napari_curved_sections.io.OpenedVolume
        The MNI grey-matter map (uint8 probability 0–255).
    """
    from napari_curved_sections import sample

    arr = volume.levels[0].compute()
    radii = np.arange(20.0, 110.0, 0.5)
    arcs = []
    for a in CORONAL:
        centre = np.array([15.0, a, 0.0])
        pts = []
        for th in np.radians(np.linspace(25.0, 155.0, n)):
            d = np.array([np.sin(th), 0.0, np.cos(th)])  # over the top, right (+R) to left
            ray = centre + radii[:, None] * d
            gm, inside = sample(arr, ray, order=1, affine=volume.affine)
            hit = np.flatnonzero(inside & (gm > threshold * 255))
            r = radii[hit[-1]] if hit.size else radii[0]
            pts.append(centre + (r - depth) * d)
        arcs.append(np.asarray(pts))
    return arcs


def cortex_document(volume, *, pixel_size=0.5, source=None):
    """A ``Document`` with the arcs as curves and one flattened Coons surface ``cortex``."""
    from napari_curved_sections.io import Document
    from napari_curved_sections.io.provenance import volume_spec

    arcs = cortex_arcs(volume)
    data = {
        "format": "napari-curved-sections",
        "version": 1,
        "units": "mm",
        "curves": [{"name": f"arc{i}", "points": a.tolist()} for i, a in enumerate(arcs)],
        "surfaces": [
            {
                "name": "cortex",
                "type": "coons",
                "curves": [f"arc{i}" for i in range(len(arcs))],
                "flatten": {"method": "parallel", "pixel_size": pixel_size},
            }
        ],
    }
    if source is not None:
        spec = volume_spec(source, volume.affine, volume.shape, volume.levels[0].dtype, "mm")
        data["source_volume"] = spec.model_dump(exclude_none=True)
    return Document.from_data(data)


if __name__ == "__main__":  # python -m benchmarks._cortex OUT.curved.json
    import sys

    from napari_curved_sections.io import open_volume, save_document

    save_document(cortex_document(open_volume(MNI), source=MNI), sys.argv[1])
    print(f"written {sys.argv[1]}")
