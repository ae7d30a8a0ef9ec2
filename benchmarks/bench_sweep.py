"""Scaling of a sweep with the local executor: 1 worker vs 2 workers, same cells, empty caches.

The sweep: 4 simulated participants x 3 training seeds of FOS, LSTM and AGA-TGNN calibration
and evaluation (FOS is deterministic: once per participant), i.e. 4 recordings cells + 4 FOS +
12 LSTM + 12 AGA-TGNN cells. Each run starts from an empty cache, so every cell runs; the
wall time is that of the whole ``myocollab sweep`` process (a fresh one per run). Target (issue 15): 2-worker wall time
<= 0.6 x the 1-worker wall time. The two runs' ``summary.json`` are compared byte for byte.

Writes ``docs/results/bench_sweep.json`` and ``docs/results/bench_sweep.md`` with the command,
``uptime`` before and after each run (the machine is shared: the load is part of the number).

Run: ``.venv/bin/python benchmarks/bench_sweep.py [--calibration-s 90] [--test-s 45] [--epochs 10]``
(``--quick``: 2 participants x 1 seed of 20-s sessions, to check the script).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from myocollab.atomic import write_json_atomic, write_text_atomic  # noqa: E402
from myocollab.sweep.config import parse_sweep_config  # noqa: E402
from myocollab.sweep.executors import available_cores  # noqa: E402


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "load " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def _toml(doc: dict[str, Any]) -> str:
    """The benchmark's sweep as TOML (flat tables of numbers, strings and lists only)."""
    lines = []
    for table, body in doc.items():
        header = f"[[{table}]]" if isinstance(body, list) else f"[{table}]"
        for entry in body if isinstance(body, list) else [body]:
            lines.append(header)
            lines += [f"{k} = {json.dumps(v)}" for k, v in entry.items()]
            lines.append("")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--participants", type=int, default=4)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--calibration-s", type=float, default=90.0)
    parser.add_argument("--test-s", type=float, default=45.0)
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--quick", action="store_true", help="2 participants x 1 seed, 20-s sessions, 2 epochs")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "results")
    args = parser.parse_args()
    if args.quick:
        args.participants, args.seeds, args.calibration_s, args.test_s, args.epochs = 2, 1, 20.0, 10.0, 2
    doc = {
        "sweep": {"name": "bench_sweep", "seeds": list(range(args.seeds))},
        "participants": [{"seeds": list(range(1, args.participants + 1))}],
        "sessions": {"calibration_s": args.calibration_s, "test_s": args.test_s},
        "force": {"models": ["fos", "lstm", "aga-tgnn"], "epochs": args.epochs},
    }
    spec = parse_sweep_config(doc, "benchmarks/bench_sweep.py")  # refuse a bad size before running anything
    command = "benchmarks/bench_sweep.py " + " ".join(sys.argv[1:])
    runs: list[dict[str, Any]] = []
    summaries: list[bytes] = []
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        config = Path(tmp) / "bench_sweep.toml"
        write_text_atomic(config, _toml(doc))
        for workers in (1, 2):
            # Each run is a fresh `myocollab sweep` process (imports, worker start-up and all), so
            # neither run inherits the other's warm worker processes.
            out = Path(tmp) / f"w{workers}"
            cmd = [sys.executable, "-m", "myocollab", "sweep", str(config), "--out", str(out), "--workers", str(workers)]
            before = _uptime()
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=3600,
                                  env={**os.environ, "COLUMNS": "120"})
            wall = time.perf_counter() - t0
            after = _uptime()
            if proc.returncode != 0:
                print(f"the {workers}-worker sweep failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}", file=sys.stderr)
                return 1
            run = json.loads((out / "run.json").read_text())
            cell_sum = sum(float(t.get("cell_seconds", 0.0)) for t in run["cell_timing"].values())
            by_kind: dict[str, float] = {}
            for cid, t in run["cell_timing"].items():
                kind = cid.split("/")[0] + ("/" + cid.split("/")[2] if cid.startswith("force/") else "")
                by_kind[kind] = by_kind.get(kind, 0.0) + float(t.get("cell_seconds", 0.0))
            runs.append({"workers": workers, "wall_s": wall, "driver_wall_s": float(run["wall_seconds"]),
                         "cells": sum(run["counts"].values()), "sum_cell_s": cell_sum, "cell_s_by_kind": by_kind,
                         "occupancy": cell_sum / (workers * float(run["wall_seconds"])),
                         "uptime_before": before, "uptime_after": after})
            summaries.append((out / "summary.json").read_bytes())
            print(f"{workers} worker(s): {wall:.1f} s wall, {cell_sum:.1f} s in cells; {after}", flush=True)
    ratio = runs[1]["wall_s"] / runs[0]["wall_s"]
    identical = summaries[0] == summaries[1]
    result = {
        "command": command, "machine": platform.platform(), "cores_available": available_cores(),
        "sweep": spec.to_dict(), "runs": runs, "ratio_2_over_1": ratio, "target_ratio": 0.6,
        "met": ratio <= 0.6, "summaries_identical": identical,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out / "bench_sweep.json", result, sort_keys=False)
    lines = [
        "# Sweep scaling: local executor, 1 vs 2 workers",
        "",
        f"Command: `.venv/bin/python {command.strip()}` ({result['date']}, {result['machine']}, "
        f"{result['cores_available']} cores available).",
        "",
        f"Sweep: {args.participants} participants x {args.seeds} seeds of FOS, LSTM and AGA-TGNN "
        f"(calibration {args.calibration_s:g} s, test {args.test_s:g} s, epoch cap {args.epochs}); "
        f"{runs[0]['cells']} cells, each run from an empty cache.",
        "",
        "Wall: the whole `myocollab sweep` process (imports and worker start-up included); driver: "
        "from the first cell submitted to the last result committed.",
        "",
        "Occupancy: sum of cell times / (workers x driver time), how busy the workers were kept.",
        "",
        "| workers | wall (s) | driver (s) | sum of cell times (s) | occupancy | cell time by kind (s) | uptime before "
        "| uptime after |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        kinds = ", ".join(f"{k} {v:.0f}" for k, v in sorted(r["cell_s_by_kind"].items()))
        lines.append(f"| {r['workers']} | {r['wall_s']:.1f} | {r['driver_wall_s']:.1f} | {r['sum_cell_s']:.1f} | "
                     f"{100 * r['occupancy']:.0f} % | {kinds} | {r['uptime_before']} | {r['uptime_after']} |")
    lines += [
        "",
        f"Ratio 2 workers / 1 worker: **{ratio:.2f}** (target <= 0.6: {'met' if ratio <= 0.6 else 'NOT met'}). "
        f"summary.json of the two runs byte-identical: {'yes' if identical else 'NO'}.",
        "",
    ]
    write_text_atomic(args.out / "bench_sweep.md", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
