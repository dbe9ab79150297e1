"""One memory estimate, checked before allocating: refuse a request that cannot fit.

Flattening (grid and ray counts), rasterizing, texture extraction (output + slab) and the
CLI all call :func:`check_output_size` with their estimate in bytes *before* allocating.
A request larger than the budget raises a ``ValueError`` naming the parameter and a value
that fits, in well under a second, instead of a ``MemoryError`` (or the kernel's OOM
killer) after allocating gigabytes.

The budget is, in order: an explicit ``budget`` argument; the value set by
:func:`output_budget` (the CLI sets its ``--memory-budget`` / default there); otherwise
:data:`DEFAULT_FRACTION` of the physical memory.
"""

from __future__ import annotations

import contextlib
import math
import os

#: Fraction of physical memory one result may take when no budget is given.
DEFAULT_FRACTION = 0.5
#: Budget when physical memory cannot be read.
FALLBACK_BYTES = 8 << 30
#: Bytes a flattening pipeline holds per mesh vertex (positions, parameters, normals,
#: faces, flat coordinates and their copies): an order-of-magnitude estimate.
MESH_BYTES_PER_VERTEX = 256

_override: list[int] = []


def physical_memory() -> int | None:
    """Physical memory in bytes (None when unknown)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return None


def default_budget() -> int:
    """The budget in force: :func:`output_budget`'s value, else half the physical memory."""
    if _override:
        return _override[-1]
    ram = physical_memory()
    return int(ram * DEFAULT_FRACTION) if ram else FALLBACK_BYTES


@contextlib.contextmanager
def output_budget(nbytes: int):
    """Within the block, :func:`default_budget` is ``nbytes`` (used by the CLI)."""
    _override.append(int(nbytes))
    try:
        yield
    finally:
        _override.pop()


def format_bytes(n: float) -> str:
    """``1536`` -> ``"1.5 KiB"``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


def check_output_size(
    nbytes: float,
    param: str,
    value: float,
    what: str,
    *,
    exponent: float = -2.0,
    budget: int | None = None,
) -> None:
    """Raise ``ValueError`` if ``nbytes`` exceeds the budget, naming a ``param`` that fits.

    Parameters
    ----------
    nbytes : float
        Estimated bytes of the allocation (may be astronomically large: float).
    param : str
        The argument that sets the size (e.g. ``"pixel_size"``).
    value : float or tuple of float
        Its current value (a tuple, e.g. ``steps``, is scaled as a whole).
    what : str
        What is being allocated, for the message ("the flat image", "the grid" …).
    exponent : float
        How the size scales with ``param``: ``nbytes ∝ value ** exponent`` (-2 for a
        pixel size or grid step of a 2D grid, -1 for a ray step, +1 for a width or
        thickness). The suggested value is derived from it.
    budget : int, optional
        Bytes allowed; default :func:`default_budget`.
    """
    limit = default_budget() if budget is None else int(budget)
    if not math.isfinite(nbytes) or nbytes > limit:
        hint = ""
        values = value if isinstance(value, tuple) else (value,)
        shown = ", ".join(f"{v:g}" for v in values)
        shown = f"({shown})" if isinstance(value, tuple) else shown
        if math.isfinite(nbytes) and nbytes > 0 and exponent and all(values):
            factor = (0.95 * limit / nbytes) ** (1.0 / exponent)
            fit = ", ".join(_round(v * factor, exponent < 0) for v in values)
            fit = f"({fit})" if isinstance(value, tuple) else fit
            hint = f"use {param} {'>=' if exponent < 0 else '<='} {fit} or "
        size = format_bytes(nbytes) if math.isfinite(nbytes) else "an unbounded amount"
        raise ValueError(
            f"{what} at {param}={shown} needs {size}, more than the memory budget of "
            f"{format_bytes(limit)}; {hint}raise the memory budget (memory_budget= / "
            "--memory-budget)"
        )


def _round(x: float, up: bool) -> str:
    """``x`` to 3 significant digits, rounded away from the failing side."""
    if x <= 0 or not math.isfinite(x):
        return f"{x:g}"
    e = math.floor(math.log10(x)) - 2
    m = x / 10.0**e
    m = math.ceil(m) if up else math.floor(m)
    return f"{m * 10.0**e:.3g}"


def fitting_value(need, value: float, limit: float, *, larger: bool) -> float:
    """The value nearest ``value`` (3 significant digits) at which ``need(value) <= limit``.

    Parameters
    ----------
    need : callable
        Bytes needed at a value of the parameter: decreasing in it when ``larger`` (a pixel
        size), increasing otherwise (a thickness, a width).
    value : float
        The refused value.
    limit : float
        Bytes allowed.
    larger : bool
        Search upwards (the fitting value is larger) or downwards towards 0.

    Returns
    -------
    float
        A value that fits, rounded away from the failing side; ``0.0`` when searching
        downwards and only 0 fits.
    """

    def fits(x):
        n = need(x)
        return math.isfinite(n) and n <= limit

    if larger:
        bad, good = value, value * 2
        for _ in range(2000):  # x 2**2000 covers every float
            if fits(good) or not math.isfinite(good):
                break
            bad, good = good, good * 2
        for _ in range(60):
            mid = math.sqrt(bad * good)
            bad, good = (bad, mid) if fits(mid) else (mid, good)
    else:
        good, bad = 0.0, value
        for _ in range(60):
            mid = 0.5 * (good + bad)
            good, bad = (mid, bad) if fits(mid) else (good, mid)
    out = float(_round(good, larger))
    for _ in range(10):  # the rounding of the shown digits must still fit
        if fits(out) or out == 0:
            return out
        out = float(_round(out * (1.001 if larger else 0.999), larger))
    return out
