"""Order of marker curves across a Coons sheet, against sheets built in a known order."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from napari_curved_sections.geometry.ordering import coons_order


def _sheet_curves(n, bend):
    """Curves v = k / (n - 1) of a bent sheet (z, y, x) = (40 v, bend sin(pi u), 100 u)."""
    u = np.linspace(0.0, 1.0, 7)
    return [
        np.column_stack([np.full(7, 40.0 * v), bend * np.sin(np.pi * u) + 3 * v, 100 * u])
        for v in np.linspace(0.0, 1.0, n)
    ]


@settings(max_examples=30, deadline=None)
@given(
    n=st.integers(2, 6),
    bend=st.floats(0.0, 30.0),
    seed=st.integers(0, 2**31),
    flip=st.lists(st.booleans(), min_size=6, max_size=6),
)
def test_shuffled_sheet_order_is_recovered(n, bend, seed, flip):
    curves = _sheet_curves(n, bend)
    curves = [c[::-1] if f else c for c, f in zip(curves, flip, strict=False)]
    perm = np.random.default_rng(seed).permutation(n)
    order = coons_order([curves[i] for i in perm])
    across = perm[order]  # back to sheet positions
    assert sorted(across.tolist()) == list(range(n))
    assert np.all(np.abs(np.diff(across)) == 1)  # neighbours across the sheet
    assert order[0] < order[-1]  # the end listed first comes first


def test_far_and_unlike_curves_are_left_out():
    sheet = _sheet_curves(4, 10.0)
    far = sheet[0] + [400.0, 0.0, 0.0]  # alike but far away
    across = np.column_stack([np.linspace(0, 40, 7), np.full(7, 5.0), np.full(7, 50.0)])
    order = coons_order([far, sheet[2], across, sheet[0], sheet[3], sheet[1]])
    # sheet curves 0, 1, 2, 3 sit at positions 3, 5, 1, 4; the end listed first comes first
    assert order.tolist() == [3, 5, 1, 4]


def test_no_sheet_and_bad_arguments():
    a = _sheet_curves(2, 0.0)[0]
    assert coons_order([a]).size == 0
    assert coons_order([a, a[:, ::-1] * [1, 1, 0.1] + 500]).size == 0
    with pytest.raises(ValueError, match="max_gap"):
        coons_order([a, a + 1], max_gap=0)
    with pytest.raises(ValueError, match="min_alike"):
        coons_order([a, a + 1], min_alike=1.5)
