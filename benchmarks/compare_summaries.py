"""Compare two demo ``summary.json`` files leaf by leaf (issue 14: results must not change).

    .venv/bin/python benchmarks/compare_summaries.py A/summary.json B/summary.json [--ignore-key seconds]

Prints every leaf that differs (path, both values, absolute difference for numbers) and a count;
leaves whose key contains one of the ``--ignore-key`` substrings (default: wall-clock and load
fields) are listed separately, not counted. Exit status 0 when no counted leaf differs by more
than ``--tol`` (default 1e-9, absolute), 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

DEFAULT_IGNORE = ("seconds", "wall", "load", "time_s", "elapsed", "date", "started", "finished", "host", "cache")


def leaves(x: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    """``(path, value)`` of every leaf of nested dicts/lists."""
    if isinstance(x, dict):
        for k in sorted(x):
            yield from leaves(x[k], f"{path}.{k}" if path else str(k))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from leaves(v, f"{path}[{i}]")
    else:
        yield path, x


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    ap.add_argument("--tol", type=float, default=1e-9)
    ap.add_argument("--ignore-key", action="append", default=None,
                    help=f"Substring of a path to report but not count (repeatable; default {DEFAULT_IGNORE}).")
    args = ap.parse_args()
    ignore = tuple(args.ignore_key) if args.ignore_key else DEFAULT_IGNORE
    la = dict(leaves(json.loads(args.a.read_text())))
    lb = dict(leaves(json.loads(args.b.read_text())))
    counted = ignored = 0
    worst = 0.0
    for key in sorted(set(la) | set(lb)):
        va, vb = la.get(key, "<missing>"), lb.get(key, "<missing>")
        if va == vb:
            continue
        skip = any(s in key.lower() for s in ignore)
        num = isinstance(va, (int, float)) and isinstance(vb, (int, float)) and not isinstance(va, bool)
        diff = abs(float(va) - float(vb)) if num and math.isfinite(float(va)) and math.isfinite(float(vb)) else math.inf
        if skip:
            ignored += 1
            print(f"  (ignored) {key}: {va!r} vs {vb!r}")
            continue
        if diff > args.tol:
            counted += 1
        worst = max(worst, diff)
        print(f"{'DIFF' if diff > args.tol else 'noise'} {key}: {va!r} vs {vb!r}" + (f" (|d| = {diff:.3g})" if num else ""))
    print(f"{len(la)} / {len(lb)} leaves; {counted} differ by more than {args.tol:g}; largest difference "
          f"{worst:.3g}; {ignored} timing/load leaves ignored")
    return 1 if counted else 0


if __name__ == "__main__":
    sys.exit(main())
