"""The vessel images share the flat view's sampler: one budget, refused before allocating.

``straighten``, ``straighten_volume``, ``cross_section`` and ``lumen_profile`` check their
output against the budget (``memory_budget`` when passed, else the default) before anything
of output size exists, and name the parameter and a value that fits (issue 21: the vessel
copy of the sampler skipped the budget without ``memory_budget`` and died with a 44 GiB
``MemoryError``; issue 27: wide bands, small pixels and thick slabs did the same, and a
3-point hairpin cost 0.75–0.99 GB for 81 × 21 pixels).
"""

import re
from pathlib import Path

import numpy as np
import pytest
from _capped import run_capped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from napari_curved_sections import MarkerCurve
from napari_curved_sections._budget import output_budget
from napari_curved_sections.vessel import (
    cross_section,
    lumen_profile,
    straighten,
    straighten_volume,
)

CURVE = MarkerCurve([[5.0, 5.0, 5.0], [20.0, 30.0, 10.0], [35.0, 20.0, 30.0]])
VOL = np.zeros((40, 40, 40), np.float32)
BUDGET = 4 << 20
# wide bands around this curve fold; the folding warning is tested in test_straighten
pytestmark = pytest.mark.filterwarnings(
    "ignore::napari_curved_sections.vessel.FoldedSectionWarning"
)
_FIT = re.compile(r"use (pixel_size|thickness) ([<>]=) ([0-9.e+-]+)")


def _suggestion(exc) -> tuple[str, float]:
    m = _FIT.search(str(exc.value))
    assert m, str(exc.value)
    return m.group(1), float(m.group(3))


_PRELUDE = """
import numpy as np
from napari_curved_sections import MarkerCurve
from napari_curved_sections.vessel import cross_section, straighten, straighten_volume

curve = MarkerCurve([[5.0, 5.0, 5.0], [20.0, 30.0, 10.0], [35.0, 20.0, 30.0]])
vol = np.zeros((40, 40, 40), np.float32)
straighten(curve, vol, width=4, pixel_size=1.0, thickness=2.0)  # compile before the cap
cross_section(curve, vol, 10.0, size=4, pixel_size=1.0)
"""

CASES = [
    # the case: no memory_budget passed, 44 GiB of output
    ("straighten(curve, vol, width=2000, pixel_size=0.01)", "pixel_size"),
    ("straighten(curve, vol, width=2000, pixel_size=0.01, memory_budget=1 << 30)",
     "pixel_size"),
    ("straighten(curve, vol, width=200, pixel_size=0.01, thickness=300)", "pixel_size"),
    ("straighten(curve, vol, width=300, pixel_size=0.1, thickness=300)", "thickness"),
    ("straighten(curve, vol, width=5, pixel_size=1e-9)", "pixel_size"),
    ("cross_section(curve, vol, 10.0, size=1e5, pixel_size=0.01)", "pixel_size"),
    ("cross_section(curve, vol, 10.0, size=300, pixel_size=0.1, thickness=300)",
     "thickness"),
    ("straighten_volume(curve, vol, width=2000, depth=2000, pixel_size=0.01)",
     "pixel_size"),
]  # fmt: skip


@pytest.fixture(scope="module")
def refusals():
    """Every case's outcome, from one capped process (1 GiB above what the prelude uses)."""
    return run_capped(_PRELUDE, [call for call, _ in CASES], 1 << 30)


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads VmSize from /proc")
@pytest.mark.parametrize("call, param", CASES)
def test_oversized_vessel_images_are_refused_before_allocating(refusals, call, param):
    out = refusals[call]
    assert out.startswith("ValueError:"), out
    assert f"use {param} " in out and "memory_budget" in out, out


def test_the_budget_applies_without_memory_budget():
    with output_budget(BUDGET), pytest.raises(ValueError, match="pixel_size") as exc:
        straighten(CURVE, VOL, width=2000, pixel_size=0.01)
    name, fit = _suggestion(exc)
    assert name == "pixel_size" and fit > 0.01
    with output_budget(BUDGET):
        img = straighten(CURVE, VOL, width=2000, pixel_size=fit)
    assert img.data.size > 0


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    width=st.floats(200, 2000),
    pixel=st.floats(0.01, 0.2),
    thickness=st.sampled_from([0.0, 3.0, 30.0, 300.0]),
    passed=st.booleans(),
)
def test_a_refused_cpr_names_a_value_that_fits(width, pixel, thickness, passed):
    kw = dict(width=width, thickness=thickness)
    budget = {"memory_budget": BUDGET} if passed else {}
    with output_budget(BUDGET), pytest.raises(ValueError, match="memory_budget") as exc:
        straighten(CURVE, VOL, pixel_size=pixel, **kw, **budget)
    name, fit = _suggestion(exc)
    kw["pixel_size" if name == "pixel_size" else "thickness"] = fit
    kw.setdefault("pixel_size", pixel)
    with output_budget(BUDGET):
        img = straighten(CURVE, VOL, **kw, **budget)  # the suggestion fits
    assert img.mask.shape == img.data.shape[:2]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    size=st.floats(200, 1e5),
    pixel=st.floats(0.01, 0.5),
    thickness=st.sampled_from([0.0, 30.0, 300.0]),
)
def test_a_refused_cross_section_names_a_value_that_fits(size, pixel, thickness):
    kw = dict(size=size, pixel_size=pixel, thickness=thickness)
    with output_budget(BUDGET), pytest.raises(ValueError, match="memory_budget") as exc:
        cross_section(CURVE, VOL, 10.0, **kw)
    name, fit = _suggestion(exc)
    kw[name] = fit
    with output_budget(BUDGET):
        sec = cross_section(CURVE, VOL, 10.0, **kw)
    assert sec.data.shape[0] == sec.data.shape[1]


def test_a_straightened_volume_block_must_fit():
    with output_budget(BUDGET), pytest.raises(ValueError, match="use pixel_size >= ") as exc:
        straighten_volume(CURVE, VOL, width=2000, depth=2000, pixel_size=0.01)
    _, fit = _suggestion(exc)
    with output_budget(BUDGET):
        vol = straighten_volume(CURVE, VOL, width=2000, depth=2000, pixel_size=fit)
    assert vol.data.chunks[0][0] >= 1
    with output_budget(BUDGET), pytest.raises(ValueError, match="chunk_rows"):
        straighten_volume(CURVE, VOL, width=20, depth=20, pixel_size=0.1, chunk_rows=10**6)


def test_a_lumen_profile_with_a_tiny_step_is_refused():
    labels = np.ones((40, 40, 40), np.uint8)
    with output_budget(BUDGET), pytest.raises(ValueError, match=r"use step >= "):
        lumen_profile(CURVE, labels, step=1e-5)


@pytest.mark.parametrize(
    "points",
    [
        [[0, 0, 0], [20, 0, 0], [0, 1e-9, 0]],  # a hairpin (near cusp)
        [[0, 0, 0], [0, 0, 20], [0, 0.001, 0]],
        [[5, 5, 5], [25, 5, 5], [5, 5, 5]],  # an exact cusp
    ],
)
def test_a_hairpin_costs_memory_in_proportion_to_its_image(points):
    # the frames' propagation grid follows the turning of the curve: a few hundred nodes
    # for a hairpin (it was 2**20, 0.6 GB), while every step still turns T by <= 0.02 rad
    # (except across the cusp itself, where the tangent flips)
    from napari_curved_sections.geometry.frames import CurveFrames

    curve = MarkerCurve(points)
    frames = CurveFrames(curve)
    assert len(frames.grid) < 5000
    t = frames._t
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", t[:-1], t[1:]), -1, 1))
    assert (turn > 0.021).sum() <= 2
    img = straighten(curve, VOL, width=10, pixel_size=0.5)
    assert img.shape == (81, 21)
