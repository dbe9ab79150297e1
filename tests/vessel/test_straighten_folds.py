"""Straightened CPRs of hairpins and zigzags report their folded rows; a CPR wholly
outside the volume warns instead of returning a blank image silently."""

import warnings

import numpy as np
import pytest

from napari_curved_sections import MarkerCurve
from napari_curved_sections.vessel import FoldedSectionWarning, straighten
from napari_curved_sections.vessel.straighten import OutsideVolumeWarning

VOL = np.random.default_rng(0).random((40, 60, 60))


def _backward_rows(img):
    """Rows where some pixel steps backwards along the centre line (numpy reference)."""
    step = np.diff(img.coords, axis=0)  # (H-1, W, 3)
    along = np.diff(img.points, axis=0)  # the centre line's own step per row
    back = np.einsum("rck,rk->rc", step, along) < 0
    return np.flatnonzero(back.any(axis=1)) + 1


@pytest.mark.parametrize(
    "points",
    [
        [[20, 10, 10], [20, 50, 12], [20, 10, 14.0]],  # a 3-point hairpin
        [[20, 10, 5], [20, 20, 50], [20, 30, 5], [20, 40, 50], [20, 50, 5.0]],  # zigzag
    ],
)
def test_hairpins_and_zigzags_report_their_folded_rows(points):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        img = straighten(MarkerCurve(points), VOL, width=20.0, pixel_size=0.5)
    back = _backward_rows(img)
    assert len(back) > 0  # the reference sees pixels stepping backwards
    assert set(back) <= set(np.flatnonzero(img.folded_rows))
    assert any(issubclass(w.category, FoldedSectionWarning) for w in caught)


def test_a_cpr_outside_the_volume_warns():
    far = MarkerCurve([[500, 10, 10], [500, 30, 20], [500, 50, 10.0]])
    with pytest.warns(OutsideVolumeWarning, match="wholly outside the volume"):
        img = straighten(far, VOL, width=10.0, pixel_size=0.5)
    assert not img.mask.any()


def test_a_gentle_curve_folds_nowhere():
    gentle = MarkerCurve([[20, 10, 10], [20, 30, 14], [20, 50, 10.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        img = straighten(gentle, VOL, width=6.0, pixel_size=0.5)
    assert not img.folded.any() and img.mask.all()
