"""Force-model benchmarks -> docs/results/bench_force.json and .md.

Measures, on one thread:
* the streaming model step (``step_normalised``, batch 1) per model: p50/p99 latency;
* the full online update for one model step (10 raw EMG samples at 1 kHz through
  StreamingFeatures, decimation, normalisers and the step): p50/p99;
* the ONNX-runtime step of AGA-TGNN;
* training wall time per model on a simulated 5-minute recording (default hyperparameters);
* the FOS fit time on the same recording.

The machine's load average is recorded beside the numbers: the CPU is shared, so timings on
a busy machine are upper bounds.

Usage::

    .venv/bin/python benchmarks/bench_force.py [--train-seconds 300] [--skip-train] [--steps 3000]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from myocollab.data.recording import Recording
from myocollab.force import MODEL_NAMES, make_estimator
from myocollab.force.base import ForceEstimator
from myocollab.force.streaming import StreamingForceEstimator

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results"


def _percentiles(samples_s: list[float]) -> dict[str, float]:
    us = np.asarray(samples_s) * 1e6
    return {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)), "n": int(us.size)}


def _session(seconds: float, session_seed: int) -> Recording:
    from myocollab.sim.participant.participant import Participant

    return Participant(0).simulate_session(seconds, session_seed)


def bench_step(est: ForceEstimator, steps: int, rng: np.random.Generator) -> dict[str, float]:
    d, c, a = est.history_len, est.spec_.n_channels, est.spec_.n_angles
    e_hist, a_hist = rng.standard_normal((d, c)), rng.standard_normal((d, a))
    state = est.init_state()
    times = []
    for i in range(steps + 200):
        t0 = time.perf_counter()
        _, state = est.step_normalised(e_hist, a_hist, state)
        dt = time.perf_counter() - t0
        if i >= 200:
            times.append(dt)
    return _percentiles(times)


def bench_update(est: Any, rec: Recording, steps: int) -> dict[str, float]:
    s = StreamingForceEstimator(est)
    q = s.spec.decimation
    times = []
    n = min(steps, rec.n_samples // q - 1)
    for i in range(n):
        a, b = i * q, (i + 1) * q
        ang = None if rec.angles is None or not s.spec.n_angles else rec.angles[a:b]
        t0 = time.perf_counter()
        s.update(rec.emg[a:b], ang)
        dt = time.perf_counter() - t0
        if i >= 100:
            times.append(dt)
    return _percentiles(times)


def bench_calibration(train: Recording, threads: list[int], out: Path, command: str) -> dict[str, Any]:
    """Calibration cost: fitting AGA-TGNN (default budget) on ``train``, wall and CPU time per thread count.

    CPU time (``time.process_time``) is what the fit costs; wall time on a shared machine also
    counts the time other jobs held the CPU, so both are written with the load average.
    """
    rows = []
    for n in threads:
        torch.set_num_threads(n)
        load0 = os.getloadavg()
        est = make_estimator("aga-tgnn", seed=0)
        w0, c0 = time.perf_counter(), time.process_time()
        est.fit([train])
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        rows.append({"threads": n, "wall_s": wall, "cpu_s": cpu, "epochs_run": est.fit_info_.get("epochs_run"),
                     "best_epoch": est.fit_info_.get("best_epoch"), "loadavg_before": load0,
                     "loadavg_after": os.getloadavg()})
        print(json.dumps(rows[-1]), flush=True)
    doc = {"train_recording_s": train.duration_s, "protocol": train.meta.get("protocol"), "rows": rows,
           "cpus": os.cpu_count(), "target_s": 60.0}
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_force_calibration.json").write_text(json.dumps(doc, indent=2))
    lines = ["# Calibration cost: AGA-TGNN on one calibration session", "",
             f"Command: `{command}`", "",
             f"Training recording: {train.duration_s:.0f} s at {train.fs_hz:g} Hz, protocol "
             f"{train.meta.get('protocol')!r}; default budget (batch 64, <= 60 epochs, patience 8); "
             f"{os.cpu_count()} CPUs shared with other jobs. Target: <= 60 s on 2 cores.", "",
             "| torch threads | wall, s | CPU, s | epochs (best) | load average before / after (1 min) |",
             "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['threads']} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | {r['epochs_run']} ({r['best_epoch']}) | "
                     f"{r['loadavg_before'][0]:.1f} / {r['loadavg_after'][0]:.1f} |")
    lines += ["", "CPU time is summed over threads; with 2 threads on a free machine the wall time is at most "
              "the CPU time. On a machine loaded by other jobs the wall time is an upper bound."]
    (out / "bench_force_calibration.md").write_text("\n".join(lines) + "\n")
    return doc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--calibration", action="store_true",
                    help="Only time the calibration (AGA-TGNN fit on --train-file or a 600 s workstation session "
                         "of participant 1) with 1 and 2 threads -> bench_force_calibration.{json,md}.")
    ap.add_argument("--train-seconds", type=float, default=300.0)
    ap.add_argument("--skip-train", action="store_true", help="Fit each model for 1 epoch only (latency only).")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--train-file", type=Path, default=None, help="Use this recording instead of simulating.")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    if args.calibration:
        from myocollab.data.io import read_recording
        from myocollab.sim.participant.participant import Participant

        rec = read_recording(args.train_file) if args.train_file is not None else Participant(1).simulate_session(600.0, 1)
        bench_calibration(rec, [1, 2], args.out, ".venv/bin/python benchmarks/bench_force.py " + " ".join(sys.argv[1:]))
        return
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    load_before = os.getloadavg()
    if args.train_file is not None:
        from myocollab.data.io import read_recording

        train = read_recording(args.train_file)
    else:
        train = _session(args.train_seconds, 1)
    probe = train.slice(0, min(train.n_samples, 60_000))
    results: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "torch": torch.__version__,
                    "threads": 1, "loadavg_before": load_before},
        "train_recording_s": train.duration_s,
        "models": {},
    }
    models: dict[str, ForceEstimator] = {}
    for name in MODEL_NAMES:
        hp: dict[str, Any] = {} if (name == "fos" or not args.skip_train) else {"epochs": 1}
        est = make_estimator(name, **hp)
        t0 = time.perf_counter()
        est.fit([train])
        fit_s = time.perf_counter() - t0
        models[name] = est
        entry: dict[str, Any] = {
            "fit_seconds": fit_s,
            "epochs_run": est.fit_info_.get("epochs_run"),
            "best_epoch": est.fit_info_.get("best_epoch"),
            "full_training": bool(name == "fos" or not args.skip_train),
        }
        entry["step"] = bench_step(est, args.steps, rng)
        entry["update_one_step"] = bench_update(est, probe, args.steps)
        results["models"][name] = entry
        print(name, json.dumps(entry), flush=True)
    from myocollab.force.export import OnnxForceModel, export_onnx

    with tempfile.TemporaryDirectory() as tmp:
        export_onnx(models["aga-tgnn"], Path(tmp) / "m")
        om = OnnxForceModel.load(Path(tmp) / "m")
        results["onnx_aga_tgnn_step"] = bench_step(om, args.steps, rng)  # type: ignore[arg-type]
    results["machine"]["loadavg_after"] = os.getloadavg()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench_force.json").write_text(json.dumps(results, indent=2))
    lines = [
        "# Force-model benchmarks",
        "",
        "Command: `.venv/bin/python benchmarks/bench_force.py " + " ".join(sys.argv[1:]) + "`",
        "",
        f"One torch/NumPy thread; {os.cpu_count()} CPUs shared with other jobs: load average "
        f"{load_before[0]:.1f} before, {results['machine']['loadavg_after'][0]:.1f} after (timings are upper bounds).",
        f"Training recording: {args.train_file or 'simulated participant 0, session 1'}, "
        f"{train.duration_s:.0f} s at {train.fs_hz:g} Hz (participant 0, session 1 of the simulator).",
        "p99 on a machine this loaded is dominated by the scheduler taking the CPU away (~10-20 ms slices);",
        "p50 is the cost of the computation itself.",
        "",
        "| model | fit time, s | epochs (best) | step p50, µs | step p99, µs | update (10 EMG samples) p50 / p99, µs |",
        "|---|---|---|---|---|---|",
    ]
    for name, e in results["models"].items():
        ep = "—" if e["epochs_run"] is None else f"{e['epochs_run']} ({e['best_epoch']})"
        fit = f"{e['fit_seconds']:.1f}" + ("" if e["full_training"] else " (1 epoch)")
        lines.append(
            f"| {name} | {fit} | {ep} | {e['step']['p50_us']:.1f} | {e['step']['p99_us']:.1f} | "
            f"{e['update_one_step']['p50_us']:.1f} / {e['update_one_step']['p99_us']:.1f} |"
        )
    o = results["onnx_aga_tgnn_step"]
    lines += ["", f"ONNX Runtime step of AGA-TGNN: p50 {o['p50_us']:.1f} µs, p99 {o['p99_us']:.1f} µs.", ""]
    (args.out / "bench_force.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
