"""Run every ``benchmarks/bench_*.py`` and print one table.

Usage: ``python -m benchmarks [--quick] [topic ...]`` (topics: the part after ``bench_``).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil

from benchmarks._harness import format_table


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks")
    parser.add_argument("topics", nargs="*", help="run only these topics")
    parser.add_argument("--quick", action="store_true", help="smaller sizes, fewer repeats")
    args = parser.parse_args()
    import benchmarks

    names = sorted(
        m.name[len("bench_") :]
        for m in pkgutil.iter_modules(benchmarks.__path__)
        if m.name.startswith("bench_")
    )
    rows = []
    for name in names:
        if args.topics and name not in args.topics:
            continue
        module = importlib.import_module(f"benchmarks.bench_{name}")
        rows.extend(module.run(quick=args.quick))
    print(format_table(rows))


if __name__ == "__main__":
    main()
