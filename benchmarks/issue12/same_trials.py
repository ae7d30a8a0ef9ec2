"""Trial-for-trial equality of two ``assembly_compare.json`` files (issue 12 reproduction checks).

Usage: ``.venv/bin/python benchmarks/issue12/same_trials.py RUN_A RUN_B`` (folders or JSON files).

Every trial of every (participant, controller) pair both runs have is compared in all its fields
(success, time, error, comfort, smoothness, stop reason, ...); differing trials are printed, then
the count. Exit status 1 when any trial differs or no trial is shared.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def load(path: str) -> dict[str, Any]:
    """The JSON of a run folder or file."""
    p = Path(path)
    return json.loads((p / "assembly_compare.json" if p.is_dir() else p).read_text())


def main() -> int:
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    a, b = load(sys.argv[1]), load(sys.argv[2])
    n = diff = 0
    for p, pa in a["participants"].items():
        for c, ca in pa["controllers"].items():
            cb = b["participants"].get(p, {}).get("controllers", {}).get(c)
            if cb is None:
                continue
            for ta, tb in zip(ca["trials"], cb["trials"], strict=True):
                n += 1
                if ta != tb:
                    diff += 1
                    print("differs:", p, c, ta["trial"], {k: (ta[k], tb.get(k)) for k in ta if ta[k] != tb.get(k)})
    print(f"{sys.argv[1]} vs {sys.argv[2]}: {n} trials compared, {diff} differ (all fields)")
    return int(diff > 0 or n == 0)


if __name__ == "__main__":
    sys.exit(main())
