"""What every sub-command shares: exit statuses, the one-line errors, argparse types."""

from __future__ import annotations

import argparse
import re
import sys
import unicodedata

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_OUTSIDE = 0, 1, 2, 3
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143
_SIZE = re.compile(r"^\s*(\d+(?:\.\d*)?)\s*([kmgt]i?b?|b)?\s*$", re.IGNORECASE)
_FACTOR = {"": 1, "b": 1, "k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12}


class UsageError(ValueError):
    """Bad input: reported as one ``error:`` line with exit status 2."""


def byte_size(text: str) -> int:
    """Parse ``"1073741824"``, ``"512M"``, ``"2GiB"``, ``"1.5g"`` into bytes."""
    m = _SIZE.match(text)
    if not m:
        raise argparse.ArgumentTypeError(f"not a byte size: {text!r} (e.g. 512M, 2G)")
    unit = (m.group(2) or "").lower()
    factor = _FACTOR[unit[:1]] if unit else 1
    if "i" in unit:
        factor = 1024 ** ("kmgt".index(unit[0]) + 1)
    value = int(float(m.group(1)) * factor)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"byte size must be > 0, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite float > 0 (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


#: Longest ``--connect-timeout`` (a day): beyond it socket and thread timeouts overflow.
MAX_SECONDS = 86400.0


def seconds(text: str) -> float:
    """A timeout in seconds: finite, > 0, at most :data:`MAX_SECONDS` (argparse type)."""
    value = positive_float(text)
    if value > MAX_SECONDS:
        raise argparse.ArgumentTypeError(
            f"must be at most {MAX_SECONDS:g} seconds (a day), got {text!r}"
        )
    return value


def finite_float(text: str) -> float:
    """A finite float (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if value != value or abs(value) == float("inf"):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def fraction(text: str) -> float:
    """A number in [0, 1] (argparse type)."""
    value = finite_float(text)
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text!r}")
    return value


def one_line_error(self, message):
    """argparse error without the usage block: one line, exit status 2."""
    sys.stderr.write(f"error: {message} (see {self.prog} --help)\n")
    sys.exit(EXIT_USAGE)


def line(exc: BaseException) -> str:
    """An exception's message on one line (its type name when it has none)."""
    return " ".join(str(exc).split()) or type(exc).__name__


def shown(name: str) -> str:
    """``name`` printable on one line: control characters and line or paragraph
    separators (NEL, U+2028 …) escaped like ``repr`` does, the rest literal."""
    return "".join(
        c.encode("unicode_escape").decode("ascii")
        if unicodedata.category(c) in ("Cc", "Zl", "Zp", "Cf")
        else c
        for c in name
    )
