"""Run every speed benchmark in this folder, one after the other (``make bench``).

Each benchmark writes its own ``docs/results/bench_*.json`` and ``.md``; this script only
runs them with their default arguments and reports which ones failed. The 10-minute runtime
soak (``soak_runtime.py``) is left out unless ``--soak`` is given.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BENCHES = ("bench_features.py", "bench_participant.py", "bench_myoarm.py", "bench_force.py", "bench_env.py",
           "bench_control.py", "bench_runtime.py")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--soak", action="store_true", help="also run the >= 10-minute runtime soak")
    parser.add_argument("--only", nargs="*", default=None, help="benchmark file names to run")
    args = parser.parse_args()
    names = list(args.only) if args.only else list(BENCHES) + (["soak_runtime.py"] if args.soak else [])
    failed = []
    for name in names:
        t0 = time.perf_counter()
        print(f"== {name}", flush=True)
        rc = subprocess.call([sys.executable, str(HERE / name)], cwd=HERE.parent)
        print(f"== {name}: exit {rc} after {time.perf_counter() - t0:.0f} s", flush=True)
        if rc != 0:
            failed.append(name)
    if failed:
        print("failed: " + ", ".join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
