"""Issue 16, hangs: reading a document is bounded by its size (a linear depth scan),
and a FIFO, a device or a directory is refused, never waited on."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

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
