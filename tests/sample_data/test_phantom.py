"""Tests of the procedural phantom: chunks vs direct evaluation, determinism, anatomy."""

import subprocess
import sys

import numpy as np
import pytest

from napari_curved_sections.sample_data import (
    LABEL_NAMES,
    evaluate_hu,
    evaluate_labels,
    make_phantom,
)
from napari_curved_sections.sample_data import phantom as ph

ID = {name: i for i, name in LABEL_NAMES.items()}


def voxel_points(scale, translate, region):
    """World coordinates of the voxels of ``region`` (tuple of slices), shape (..., 3)."""
    idx = np.meshgrid(*[np.arange(s.start, s.stop) for s in region], indexing="ij")
    return np.stack([translate[k] + idx[k] * scale[k] for k in range(3)], axis=-1)


# regions crossing chunk borders: aortic arch + trachea + ribs, the jaw, the spine
REGIONS = [
    (slice(66, 84), slice(100, 170), slice(110, 170)),
    (slice(14, 30), slice(60, 140), slice(80, 180)),
    (slice(100, 108), slice(150, 210), slice(100, 160)),
]


@pytest.mark.parametrize("chunks", [(32, 128, 128), (7, 45, 61), (160, 256, 256)])
@pytest.mark.parametrize("region", REGIONS)
def test_chunks_equal_direct_evaluation(chunks, region):
    p = make_phantom("small", chunks=chunks)
    pts = voxel_points(p.scale, p.translate, region)
    np.testing.assert_array_equal(p.levels[0][region].compute(), evaluate_hu(pts))
    np.testing.assert_array_equal(p.labels[0][region].compute(), evaluate_labels(pts))


def test_pyramid_level_equals_direct_evaluation():
    p = make_phantom("large", chunks=(5, 70, 90))  # many small chunks, borders inside
    lvl = 3
    region = (slice(70, 80), slice(40, 120), slice(60, 150))
    scale = p.level_scales[lvl]
    pts = voxel_points(scale, p.translate, region)
    np.testing.assert_array_equal(p.levels[lvl][region].compute(), evaluate_hu(pts))
    # levels are evaluated at their own resolution, on the grid napari draws them on
    assert p.levels[lvl].shape == tuple(-(-s // 2**lvl) for s in p.levels[0].shape)


def test_deterministic_and_chunking_independent():
    a = make_phantom("small", chunks=(16, 64, 64)).levels[0][40:60].compute()
    b = make_phantom("small", chunks=(16, 64, 64)).levels[0][40:60].compute()
    c = make_phantom("small", chunks=(9, 100, 33)).levels[0][40:60].compute()
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    # the noise is there (not a piecewise-constant image) and small
    clean = make_phantom("small").levels[0][50]
    pts = voxel_points(make_phantom("small").scale, make_phantom("small").translate,
                       (slice(50, 51), slice(0, 256), slice(0, 256)))[0]  # fmt: skip
    diff = clean.compute().astype(int) - evaluate_hu(pts, noise=False)
    assert diff.std() > 1
    assert np.abs(diff).max() <= ph.NOISE_AMPLITUDE


def test_points_shape_and_validation():
    pts = np.zeros((2, 5, 3)) + [200.0, 230.0, 216.0]
    assert evaluate_hu(pts).shape == (2, 5)
    assert evaluate_hu(pts).dtype == np.int16
    assert evaluate_labels(pts).dtype == np.uint8
    with pytest.raises(ValueError, match="points"):
        evaluate_hu(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="size"):
        make_phantom("medium")


def test_tissue_values_at_known_points():
    lbl = lambda p: int(evaluate_labels([p])[0])  # noqa: E731
    hu = lambda p: int(evaluate_hu([p], noise=False)[0])  # noqa: E731
    assert hu([250.0, 5.0, 5.0]) == ph.HU_AIR and lbl([250.0, 5.0, 5.0]) == 0
    # just under the skin at the lateral chest: fat; deeper: soft tissue / lung
    a, _, yc = ph._body_params(300.0)
    assert hu([300.0, yc, ph.X_MID + a - 3.0]) == ph.HU_FAT
    assert lbl([280.0, 240.0, 140.0]) == ID["lung"] == lbl([280.0, 240.0, 292.0])
    assert hu([280.0, 240.0, 140.0]) == ph.HU_LUNG
    # a vertebral body (cancellous centre), the canal behind it, a disc
    yv, _, ry, rc, in_body = ph._spine_params(np.array([250.0]))
    assert in_body[0]
    assert lbl([250.0, yv[0], ph.X_MID]) == ID["spine"]
    assert hu([250.0, yv[0], ph.X_MID]) == ph.HU_CANCELLOUS
    assert lbl([250.0, yv[0] + ry[0] + rc[0] + 1.0, ph.X_MID]) == ID["spinal canal"]
    disc_z = 22.0 * np.floor(250.0 / 22.0) + 2.0
    assert hu([disc_z, yv[0], ph.X_MID]) == ph.HU_DISC
    # heart centre, trachea lumen, tooth crown enamel
    assert lbl([318.0, 188.0, 236.0]) == ID["heart"]
    assert lbl([150.0, 206.0, 216.0]) == ID["airway"] and hu([150.0, 206.0, 216.0]) < -900
    tooth = ph._anatomy().teeth[0]
    tip = tooth.points[0] + [1.0, 0.0, tooth.radii[0] - 0.5]
    assert lbl(tip) == ID["teeth"] and hu(tip) == ph.HU_ENAMEL


def test_example_curves_lie_in_their_structures():
    p = make_phantom("small")
    c = p.curves
    assert set(c) == {"aorta", "coons_1", "coons_2", "coons_3", "coons_4", "jaw"}
    for pts in c.values():
        assert pts.ndim == 2 and pts.shape[1] == 3 and 5 <= len(pts) <= 12
    # aorta: contrast-enhanced blood all along the arch centreline (densely sampled)
    dense = ph._catmull_rom(c["aorta"], 10)
    assert np.isin(evaluate_labels(dense), [ID["aorta"], ID["branch vessels"]]).all()
    assert (np.abs(evaluate_hu(dense).astype(int) - ph.HU_BLOOD) <= ph.NOISE_AMPLITUDE).all()
    # the arch goes up (to smaller z) and back down
    assert c["aorta"][:, 0].argmin() not in (0, len(c["aorta"]) - 1)
    # Coons curves: rib / cartilage / sternum at every control point, same direction,
    # ordered head to feet
    for k in range(1, 5):
        pts = c[f"coons_{k}"]
        assert np.isin(evaluate_labels(pts), [ID["rib"], ID["sternum"]]).all()
        assert (evaluate_hu(pts) > 100).all()
        assert (np.diff(pts[:, 2]) > 0).all()
        assert evaluate_labels(pts[len(pts) // 2 : len(pts) // 2 + 1])[0] == ID["sternum"]
    mids = [c[f"coons_{k}"][:, 0].mean() for k in range(1, 5)]
    assert (np.diff(mids) > 0).all()
    # jaw: planar (one axial plane), inside the mandible, a horseshoe (ends behind the chin)
    jaw = c["jaw"]
    assert np.ptp(jaw[:, 0]) == 0
    dense = ph._catmull_rom(jaw, 10)  # the tooth roots sit in the mandible
    assert np.isin(evaluate_labels(dense), [ID["mandible"], ID["teeth"]]).all()
    assert (evaluate_hu(dense) > ph.HU_MANDIBLE_CORE - ph.NOISE_AMPLITUDE).all()
    assert jaw[[0, -1], 1].min() > jaw[:, 1].min() + 40


def test_large_phantom_is_virtual_and_reads_only_needed_chunks():
    p = make_phantom("large")
    assert p.nbytes >= 10e9
    assert len(p.levels) >= 4
    for lvl in (0, len(p.levels) - 1):
        arr = p.levels[lvl]
        fn = p._chunk_functions[lvl]["hu"]
        before = fn.calls
        z = arr.shape[0] // 2
        sl = arr[z].compute()
        assert sl.shape == arr.shape[1:] and sl.dtype == np.int16
        # one layer of chunks in z, nothing else
        assert fn.calls - before == len(arr.chunks[1]) * len(arr.chunks[2])
        # body, lungs and bone are all in a mid-thorax slice
        assert sl.min() < -700 and sl.max() > 500


def test_core_does_not_import_napari():
    code = (
        "import sys, napari_curved_sections.sample_data.phantom; "
        "import napari_curved_sections.sample_data._contrib; "
        "bad = [m for m in ('napari', 'qtpy', 'magicgui', 'PyQt6') if m in sys.modules]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_phantom_graph_pickles_for_distributed_workers():
    import pickle

    ph = make_phantom("small")
    level = ph.levels[0][:8, :40, :40]
    clone = pickle.loads(pickle.dumps(level))
    np.testing.assert_array_equal(clone.compute(scheduler="sync"), level.compute())
