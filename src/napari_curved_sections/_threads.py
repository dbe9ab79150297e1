"""Run a serial ``nogil`` kernel over pieces of its index range on several threads.

The package's kernels used numba's ``parallel=True`` (``prange``); a parfor compiles 3–4
times slower than the same loop serial (measured, issue 23: 2.0 s against 0.55 s for
the point sampler), and every dtype or layout compiles again. Instead each such kernel
takes the range ``[lo, hi)`` of its outer loop and releases the GIL; :func:`split` calls
it on a few pieces at once from a small shared thread pool. Results do not depend on the
number of threads (each piece writes only its own rows).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

__all__ = ["readonly", "split", "threads"]

_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None


def threads() -> int:
    """Threads used: ``NUMBA_NUM_THREADS`` when set, else the CPUs this process may use."""
    env = os.environ.get("NUMBA_NUM_THREADS", "")
    if env.isdigit() and int(env) > 0:
        return int(env)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return max(1, os.cpu_count() or 1)


def readonly(*arrays) -> list:
    """Read-only views of ``arrays`` (no copy).

    numba compiles a separate specialization for a read-only array: a kernel wrapper
    passes its inputs through this so that frozen and writable callers' arrays share one
    (issue 23).
    """
    out = []
    for a in arrays:
        v = a.view()
        v.flags.writeable = False
        out.append(v)
    return out


def split(kernel, n: int, *args, grain: int = 2048) -> None:
    """``kernel(*args, lo, hi)`` for pieces ``[lo, hi)`` covering ``range(n)``.

    Pieces hold at least ``grain`` items; fewer items than two pieces run on the calling
    thread. The calling thread runs the last piece itself and waits for the others; an
    exception in any piece is raised here.
    """
    n = int(n)
    count = min(threads(), max(1, n // max(1, grain)))
    if count <= 1:
        kernel(*args, 0, n)
        return
    bounds = [n * i // count for i in range(count + 1)]
    pool = _get_pool()
    futures = [pool.submit(kernel, *args, bounds[i], bounds[i + 1]) for i in range(count - 1)]
    try:
        kernel(*args, bounds[-2], bounds[-1])
    finally:
        for f in futures:
            f.result()


def _get_pool() -> ThreadPoolExecutor:
    global _pool
    with _lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(
                max_workers=max(1, threads() - 1) * 2, thread_name_prefix="ncs-kernel"
            )
        return _pool
