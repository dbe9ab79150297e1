"""Issue 16, hangs: a marker curve's length is bounded work whatever its control points
(zigzags, near-cusps, 100k points), and matches adaptive quadrature."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from napari_curved_sections import MarkerCurve

SRC = Path(__file__).resolve().parents[2] / "src"


# ---- curve length -------------------------------------------------------------------------
def _zigzag(n):
    pts = np.zeros((n, 3))
    pts[:, 2] = np.arange(n)
    pts[:, 1] = (np.arange(n) % 2) * 50.0
    return pts


def _quad_length(curve, pieces):
    speed = lambda s: np.linalg.norm(curve._spline(s, 1))  # noqa: E731
    k = curve.knots
    return sum(quad(speed, k[i], k[i + 1], epsabs=0, epsrel=1e-13, limit=500)[0] for i in pieces)


def test_zigzag_curve_length_matches_adaptive_quadrature():
    # near-cusps at every knot: the case that sent scipy's quad into minutes per piece
    c = MarkerCurve(_zigzag(25))
    assert c.length == pytest.approx(_quad_length(c, range(24)), rel=1e-11)


@pytest.mark.parametrize("seed", range(5))
def test_near_cusp_curve_length_matches_adaptive_quadrature(seed):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(6, 3))
    pts[3] = pts[2] + 10 ** rng.uniform(-6, -1) * rng.normal(size=3)
    c = MarkerCurve(pts)
    assert c.length == pytest.approx(_quad_length(c, range(5)), rel=1e-9)


def test_100k_zigzag_control_points_in_bounded_time():
    script = (
        "import numpy as np\nfrom napari_curved_sections import MarkerCurve\n"
        "n = 100_000\np = np.zeros((n, 3))\n"
        "p[:, 2] = np.arange(n)\np[:, 1] = (np.arange(n) % 2) * 50\n"
        "c = MarkerCurve(p)\nprint(c.length)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script],
        env={**os.environ, "PYTHONPATH": str(SRC)},
        capture_output=True,
        text=True,
        timeout=240,  # was 350 s per spline piece; now seconds for all of them
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    # each piece is the 25-point curve's middle piece: same length up to the ends
    middle = MarkerCurve(_zigzag(25))
    per_piece = _quad_length(middle, [12])
    assert float(proc.stdout) == pytest.approx(per_piece * 99_999, rel=1e-4)
