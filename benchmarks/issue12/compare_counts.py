"""Successes, failures and the Table 4 metrics per participant and controller of ``assembly_compare.json`` files.

Usage: ``.venv/bin/python benchmarks/issue12/compare_counts.py RUN_DIR_OR_JSON [...]``.

For each file: one line per controller with the successes per participant and their sum, then one
Markdown row per (participant, controller): successes of the trials, the failures by stop reason
(``timeout`` when no safety stop ended the trial), mean comfort and smoothness over all trials, time and
error (mean ± s.d.) over the successful ones, and the non-finite command count.
"""

from __future__ import annotations

import json
import statistics as st
import sys
from collections import Counter
from pathlib import Path
from typing import Any


def failures(trials: list[dict[str, Any]]) -> dict[str, int]:
    """Stop reasons of the failed trials."""
    return dict(Counter("timeout" if not t["safety_stop"] else str(t["safety_reason"]) for t in trials if not t["success"]))


def mean_sd(xs: list[float]) -> str:
    """``mean ± s.d.`` (2 decimals), ``-`` for fewer than two values."""
    return f"{st.mean(xs):.2f} ± {st.stdev(xs):.2f}" if len(xs) > 1 else "-"


def main() -> None:
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    for arg in sys.argv[1:]:
        path = Path(arg) / "assembly_compare.json" if Path(arg).is_dir() else Path(arg)
        d = json.loads(path.read_text())
        parts = sorted(d["participants"].items(), key=lambda kv: int(kv[0]))
        names = list(dict.fromkeys(c for _, pd in parts for c in pd["controllers"]))
        print(path)
        for c in names:
            per = [sum(bool(t["success"]) for t in pd["controllers"][c]["trials"]) for _, pd in parts if c in pd["controllers"]]
            print(f"  {c}: {' / '.join(map(str, per))} = {sum(per)}")
        for p, pd in parts:
            for c, cd in pd["controllers"].items():
                tr = cd["trials"]
                ok = [t for t in tr if t["success"]]
                print(f"| {p} | {c} | {len(ok)}/{len(tr)} | {failures(tr) or '—'} | {st.mean(t['comfort'] for t in tr):.2f} | "
                      f"{st.mean(t['smoothness'] for t in tr):.2f} | {mean_sd([t['time_s'] for t in ok])} | "
                      f"{mean_sd([t['error_mm'] for t in ok])} | {sum(t['nonfinite_commands'] for t in tr)} |")


if __name__ == "__main__":
    main()
