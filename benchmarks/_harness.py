"""Timing helpers shared by the benchmark modules.

A benchmark module ``bench_<topic>.py`` defines ``run(quick: bool) -> list[Row]``.
Each row times *ours* and a *peer* doing the same job in the same process, so the ratio
is meaningful on any machine; absolute times are printed for context only.
"""

from __future__ import annotations

import time
from dataclasses import dataclass


@dataclass
class Row:
    """One line of the benchmark table."""

    name: str
    ours: float  # median seconds
    peer_name: str
    peer: float | None  # median seconds, None when the peer is unavailable
    note: str = ""

    @property
    def speedup(self) -> float | None:
        """How many times faster ours is than the peer (peer / ours)."""
        if self.peer is None or self.ours <= 0:
            return None
        return self.peer / self.ours


def median_time(fn, repeat: int = 7, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` in seconds after ``warmup`` untimed calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    times.sort()
    return times[len(times) // 2]


def format_table(rows: list[Row]) -> str:
    """Render rows as a fixed-width text table."""
    head = (
        f"{'benchmark':44s} {'ours':>10s} {'peer':>28s} {'peer time':>10s} {'speedup':>8s}  note"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        peer_t = "n/a" if r.peer is None else _fmt(r.peer)
        sp = "n/a" if r.speedup is None else f"{r.speedup:7.1f}x"
        lines.append(
            f"{r.name:44s} {_fmt(r.ours):>10s} {r.peer_name:>28s} {peer_t:>10s} {sp:>8s}  {r.note}"
        )
    return "\n".join(lines)


def _fmt(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.0f} us"
    if seconds < 1:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"


def with_display(module: str, function: str, quick: bool) -> dict:
    """``module.function(quick)`` — in an ``xvfb-run`` subprocess when there is no display
    (GUI benchmarks need an X server; the result comes back as JSON)."""
    import importlib
    import json
    import os
    import shutil
    import subprocess
    import sys

    if os.environ.get("DISPLAY") or not shutil.which("xvfb-run"):
        return getattr(importlib.import_module(module), function)(quick)
    code = f"import json, {module} as b; print(json.dumps(b.{function}({quick})))"
    out = subprocess.run(
        ["xvfb-run", "-a", sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
    ).stdout
    return json.loads(out.strip().splitlines()[-1])
