"""Memory (issues 16, 27): oversized requests are refused from one estimate, before allocating.

The cases run in one subprocess whose address space is capped (``RLIMIT_AS``) a little
above what the interpreter and the kernels need (``_capped.run_capped``): a request that
allocated first would end in ``MemoryError`` there (or in the OOM killer without the cap),
never in our ValueError.
"""

from pathlib import Path

import numpy as np
import pytest
from _capped import run_capped

from napari_curved_sections._budget import check_output_size, output_budget

resource = pytest.importorskip("resource")

_PRELUDE = """
import numpy as np
from napari_curved_sections import *
from napari_curved_sections.sampling import rasterize
from napari_curved_sections.flatten.radial import RadialFlattener
from napari_curved_sections.vessel import lumen_profile

curve_a = MarkerCurve([[10, 10, 5], [20, 22, 12], [30, 15, 20.0]])
curve_b = MarkerCurve([[10, 5, 5], [12, 20, 8], [10, 33, 10.0]])
curve_c = MarkerCurve([[30, 5, 18], [32, 20, 20], [30, 33, 22.0]])
coons = CoonsSurface([curve_b, curve_c])
ruled = RuledSurface(curve_a, 8.0, 20.0)
flat = flatten_parallel(coons, (0.5, 0.5))  # warm-up: compile before the cap
vol = np.zeros((40, 40, 40), np.float32)
extract_texture(flat, vol, pixel_size=1.0, thickness=2.0)
flatten_radial(coons, (0.5, 0.5))
flatten_ruled(ruled)
"""

CASES = [
    ("extract_texture(flat, vol, pixel_size=1e-3)", "pixel_size"),
    ("extract_texture(flat, vol, pixel_size=2e-3)", "pixel_size"),
    ("extract_texture(flat, vol, pixel_size=1e-9)", "pixel_size"),
    ("extract_texture(flat, vol, pixel_size=0.5, thickness=1e9)", "thickness"),
    ("flatten_parallel(coons, (0.5, 0.5), steps=(1e-4, 1e-4))", "steps"),
    ("flatten_parallel(coons, (0.5, 0.5), steps=(1e-6, 1e-3))", "step"),
    ("flatten_radial(coons, (0.5, 0.5), dtheta=1e-9)", "dtheta"),
    ("RadialFlattener(coons, dr=1e-9)", "dr"),
    ("flatten_ruled(ruled, step=1e-6)", "step"),
    ("extract_texture(flatten_ruled(RuledSurface(curve_a, 1e9)), vol, pixel_size=1)",
     "pixel_size"),
    ("extract_texture(flatten_parallel(CoonsSurface([MarkerCurve([[0, 0, 0], [0, 5, 1e9]]), "
     "MarkerCurve([[9, 0, 0], [9, 5, 1e9]])]), (0.5, 0.5)), vol, pixel_size=0.5)",
     "pixel_size"),
    ("rasterize([[0, 0], [1e6, 0], [0, 1e6]], [[0, 1, 2]], 1e-3)", "pixel_size"),
    ("coons.mesh(2e5, 2e5)", "(nu, nv)"),
    ("surface_texture(coons, vol, atlas_shape=(100000, 100000))", "atlas_shape"),
    ("curve_a.polyline(1e-300, max_depth=60)", "max_height"),
    ("sample(vol, np.broadcast_to(np.zeros(3), (300_000_000, 3)))", "points per call"),
    ("lumen_profile(curve_a, np.ones((40, 40, 40), np.uint8), step=1e-5)", "step"),
]  # fmt: skip


@pytest.fixture(scope="module")
def refusals():
    """Every case's outcome, from one capped process (2 GiB above what the prelude uses)."""
    return run_capped(_PRELUDE, [call for call, _ in CASES], 2 << 30)


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads VmSize from /proc")
@pytest.mark.parametrize("call, param", CASES)
def test_oversized_requests_are_refused_before_allocating(refusals, call, param):
    out = refusals[call]
    assert out.startswith("ValueError:"), out
    assert param in out and any(w in out for w in ("memory", "intervals", "sections")), out


def test_the_suggested_value_fits():
    budget = 10**6
    for exponent, value, nbytes in ((-2, 0.01, 4e7), (-1, 1e-6, 3e9), (1, 1e9, 1e12)):
        with pytest.raises(ValueError, match="use p") as exc:
            check_output_size(nbytes, "p", value, "x", exponent=exponent, budget=budget)
        fit = float(str(exc.value).split("use p ")[1].split()[1])
        assert nbytes * (fit / value) ** exponent <= budget


def test_tuple_parameters_are_scaled_together():
    with pytest.raises(ValueError, match=r"steps=\(0.001, 0.002\).*use steps >= \((\S+), (\S+)\)"):
        check_output_size(1e9, "steps", (1e-3, 2e-3), "the grid", budget=10**6)


def test_output_budget_sets_the_default():
    with output_budget(1000), pytest.raises(ValueError, match="memory budget of 1000 B"):
        check_output_size(2000, "p", 1.0, "x")
    check_output_size(2000, "p", 1.0, "x")  # half the RAM again


def test_a_refusal_is_cheap_for_astronomic_requests():
    # the estimate is a float: 1e-9 mm pixels over 100 mm are 1e22 pixels, no overflow
    with pytest.raises(ValueError, match="pixel_size"):
        check_output_size(1e22 * 53, "pixel_size", 1e-9, "the flat image")
    assert np.isfinite(1e22 * 53)
