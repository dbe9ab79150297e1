"""Issue 16, hangs: every step's work is bounded by its input, whatever the input."""

import json
import os
import subprocess
import sys
from pathlib import Path

import dask
import dask.array as da
import numpy as np
import pytest
from scipy.integrate import quad

from napari_curved_sections import FlatMesh, MarkerCurve, extract_texture
from napari_curved_sections.io import DocumentError, load_document
from napari_curved_sections.io._kernels import json_depth
from napari_curved_sections.io.document import MAX_BYTES

SRC = Path(__file__).resolve().parents[2] / "src"


# ---- document depth scan --------------------------------------------------------------
def _depth_reference(text: str) -> int:
    depth = best = 0
    in_str = esc = False
    for ch in text:
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "[{":
            depth += 1
            best = max(best, depth)
        elif ch in "]}":
            depth -= 1
    return best


def test_depth_scan_matches_a_character_reference_on_nested_json():
    rng = np.random.default_rng(0)
    leaves = ['"a\\\\"', '"\\"["', '"x"', "1", '"\\\\\\"]"', '"{\\\\"']

    def gen(d):
        r = rng.random()
        if d > 7 or r < 0.3:
            return leaves[rng.integers(len(leaves))]
        if r < 0.65:
            return "[" + ",".join(gen(d + 1) for _ in range(rng.integers(0, 4))) + "]"
        return "{" + ",".join(f'"k{i}\\"[":' + gen(d + 1) for i in range(rng.integers(0, 3))) + "}"

    for _ in range(300):
        text = gen(0)
        json.loads(text)
        code = np.frombuffer(text.encode(), np.uint8)
        assert json_depth(code) == _depth_reference(text)


def test_adversarial_document_of_the_size_limit_is_scanned_linearly(tmp_path):
    # an unterminated string of escaped quotes after enough brackets to trigger the scan:
    # quadratic before (134 s for 200 KB); a subprocess timeout turns a hang into a failure
    path = tmp_path / "evil.curved.json"
    body = "[" * 40 + '"' + '\\"' * ((MAX_BYTES - 100) // 2)
    path.write_text(body)
    script = (
        "import sys\nfrom napari_curved_sections.io import DocumentError, load_document\n"
        "try:\n    load_document(sys.argv[1])\nexcept DocumentError as e:\n    print(e)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script, str(path)],
        env={**os.environ, "PYTHONPATH": str(SRC)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "nested deeper than 32 levels" in proc.stdout


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX FIFOs")
def test_a_fifo_document_is_refused_not_waited_on(tmp_path):
    fifo = tmp_path / "doc.curved.json"
    os.mkfifo(fifo)
    with pytest.raises(DocumentError, match="not a regular file \\(a FIFO\\)"):
        load_document(fifo)


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="POSIX devices")
def test_a_device_document_is_refused():
    with pytest.raises(DocumentError, match="not a regular file \\(a device\\)"):
        load_document("/dev/zero")


def test_a_directory_document_is_refused(tmp_path):
    with pytest.raises(DocumentError, match="cannot read"):
        load_document(tmp_path)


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


# ---- extract_texture on millions of chunks ------------------------------------------------
def test_extract_texture_cost_follows_the_touched_chunks(monkeypatch):
    from dask.highlevelgraph import HighLevelGraph

    materialized = []
    to_dict = HighLevelGraph.to_dict

    def counting_to_dict(self):
        out = to_dict(self)
        materialized.append(len(out))
        return out

    monkeypatch.setattr(HighLevelGraph, "to_dict", counting_to_dict)
    vol = da.zeros((4096,) * 3, chunks=64, dtype=np.float32) + 1  # 262,144 chunks, lazy
    xy = np.array([[0.0, 0.0], [20.0, 0.0], [0.0, 90.0], [20.0, 90.0]])
    xyz = np.c_[np.full(4, 30.0), xy[:, 0] + 20.0, xy[:, 1] + 10.0]  # x 10..100: 2 chunks
    flat = FlatMesh(xy, xyz, xy, [[0, 1, 2], [1, 3, 2]])
    sizes = []

    def recording_get(dsk, keys, **kwargs):
        sizes.append(len(dsk))
        return dask.get(dsk, keys, **kwargs)

    with dask.config.set(scheduler=recording_get):
        img = extract_texture(flat, vol, pixel_size=1.0)
    assert img.read_stats.chunks == 2
    assert sizes and max(sizes) <= 2 * 3  # the touched blocks' tasks only, not 262k
    assert max(materialized, default=0) <= 2 * 3  # the whole graph is never built
    assert img.mask.all() and np.all(img.data == 1.0)
