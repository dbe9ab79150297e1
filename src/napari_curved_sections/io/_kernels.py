"""Numba kernels of the io package (private)."""

from __future__ import annotations

from numba import njit


@njit(cache=True, nogil=True)
def json_depth(code):
    """Largest ``[``/``{`` nesting outside JSON strings of UTF-8 bytes ``code`` (uint8).

    One linear pass (a string ends at the first quote not escaped by a backslash), so an
    adversarial text — e.g. an unterminated string of escaped quotes — costs the same as
    any other of its size.
    """
    depth = 0
    best = 0
    in_str = False
    escaped = False
    for i in range(code.shape[0]):
        ch = code[i]
        if in_str:
            if escaped:
                escaped = False
            elif ch == 92:  # backslash
                escaped = True
            elif ch == 34:  # quote
                in_str = False
        elif ch == 34:
            in_str = True
        elif ch == 91 or ch == 123:  # [ {
            depth += 1
            if depth > best:
                best = depth
        elif ch == 93 or ch == 125:  # ] }
            depth -= 1
    return best
