"""Memory budget: a 2048² extraction from a lazily generated 64 GiB volume, RSS bounded.

Stated bound: peak RSS <= baseline + memory_budget + output + 64 MiB, where *baseline* is
the probe process's peak RSS after importing everything and one warm-up extraction
(interpreter, numpy/scipy/numba/dask, compiled kernels: about 300 MB here) and *output* is
the FlatImage arrays. Measured in a subprocess (resource.getrusage maxrss) so nothing else
in the test session counts.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import dask.array as da
import numpy as np
import pytest
from _memory_probe import N, flat_plane

from napari_curved_sections.sampling import extract_texture

FIXED_OVERHEAD = 64 * 2**20
BUDGET = 256 * 2**20


@pytest.mark.slow
def test_peak_rss_within_budget_plus_output():
    probe = Path(__file__).with_name("_memory_probe.py")
    res = subprocess.run(
        [sys.executable, str(probe), str(BUDGET), "2048"],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    m = json.loads(res.stdout.strip().splitlines()[-1])
    assert m["virtual_bytes"] == 64 * 2**30
    assert m["shape"] == [2048, 2048] and m["masked"] == 2048 * 2048
    assert m["max_err"] < 1e-9
    assert m["max_reads"] == 1 and m["distinct"] == m["chunks_read"]
    assert m["batches"] >= 2  # the budget really split the reads
    assert m["peak"] <= m["baseline"] + BUDGET + m["output"] + FIXED_OVERHEAD, m


def test_too_big_output_is_refused_with_a_pixel_size():
    vol = da.zeros((N, N, N), chunks=128, dtype=np.uint8)
    flat = flat_plane(2048, 1.0)
    with pytest.raises(ValueError, match=r"use pixel_size >= ([0-9.]+)") as exc:
        extract_texture(flat, vol, pixel_size=0.5, memory_budget=BUDGET)
    assert "memory_budget" in str(exc.value)
    hint = float(re.search(r"use pixel_size >= ([0-9.]+)", str(exc.value)).group(1))
    # the FlatImage arrays take 53 bytes per pixel (data 8, coords 24, uv 16, face 4, mask 1)
    assert 0.5 < hint and np.ceil(2048 / hint) ** 2 * 53 <= BUDGET
    assert np.ceil(2048 / (hint * 0.9)) ** 2 * 53 > BUDGET * 0.95
