"""Speed of the simulated participant (light arm).

Writes ``docs/results/bench_participant.json`` and ``docs/results/bench_participant.md``.

Run: ``.venv/bin/python benchmarks/bench_participant.py [--session-s 300] [--trials 2] [--steps 2000]``

Measured (wall clock and process CPU time; the machine is shared, so the load average at the
start and end of each measurement is recorded too):

1. a free-guiding session at 1 kHz (``Participant(seed).simulate_session``), target <= 30 s
   for 5 minutes;
2. one closed-loop ``ParticipantStream.step`` of 50 samples (one 50 ms control cycle at
   1 kHz) on a slowly moving hand with a varying force, and one 10-sample step (the session's
   sub-step), median and 95th percentile;
3. the parts of a step: inverse kinematics, ``posture_terms``, the sharing solve.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from myocollab.sim.participant import Participant  # noqa: E402


def _load() -> float:
    return float(os.getloadavg()[0])


def bench_session(seconds: float, trials: int) -> list[dict[str, float]]:
    rows = []
    for trial in range(trials):
        person = Participant(trial)
        load0 = _load()
        w, c = time.perf_counter(), time.process_time()
        rec = person.simulate_session(seconds, session_seed=0)
        rows.append(
            {
                "participant": trial,
                "seconds_simulated": rec.duration_s,
                "wall_s": time.perf_counter() - w,
                "cpu_s": time.process_time() - c,
                "load_start": load0,
                "load_end": _load(),
            }
        )
    return rows


def _path(n: int, rng: np.random.Generator, center: np.ndarray, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A slow random walk of the hand (clipped to +-8 cm) and a smoothly varying force."""
    pos = center + np.clip(np.cumsum(rng.normal(0, step_m, (n, 3)), axis=0), -0.08, 0.08)
    force = np.cumsum(rng.normal(0, 0.8, (n, 3)), axis=0)
    force = 30.0 * np.tanh(force / 30.0)
    return pos, force


def bench_step(n_steps: int, n_samples: int) -> dict[str, float]:
    person = Participant(0)
    stream = person.stream(0)
    rng = np.random.default_rng(0)
    pos, force = _path(n_steps, rng, person.workspace_center_m, 0.0005 * n_samples / 50)
    for k in range(50):  # warm-up
        stream.step(pos[k], force[k], n_samples)
    stream.reset()
    wall = np.empty(n_steps)
    load0 = _load()
    c = time.process_time()
    for k in range(n_steps):
        t = time.perf_counter()
        stream.step(pos[k], force[k], n_samples)
        wall[k] = time.perf_counter() - t
    cpu = time.process_time() - c
    return {
        "n_samples": n_samples,
        "calls": n_steps,
        "wall_median_us": float(np.median(wall) * 1e6),
        "wall_p95_us": float(np.percentile(wall, 95) * 1e6),
        "cpu_mean_us": cpu / n_steps * 1e6,
        "load_start": load0,
        "load_end": _load(),
    }


def bench_parts(n: int) -> dict[str, float]:
    person = Participant(0)
    arm = person.arm
    stream = person.stream(0)
    rng = np.random.default_rng(1)
    pos, force = _path(n, rng, person.workspace_center_m, 0.0005)
    out: dict[str, float] = {}
    q = arm.inverse_kinematics(pos[0])
    c = time.process_time()
    for k in range(n):
        q = arm.inverse_kinematics(pos[k], q)
    out["inverse_kinematics_cpu_us"] = (time.process_time() - c) / n * 1e6
    qs = [arm.inverse_kinematics(p) for p in pos]
    c = time.process_time()
    terms = [arm.posture_terms(qk) for qk in qs]
    out["posture_terms_cpu_us"] = (time.process_time() - c) / n * 1e6
    sharing = stream._sharing
    sharing.reset()
    c = time.process_time()
    for k in range(n):
        sharing.solve(*terms[k], force[k], 0.1)
    out["sharing_solve_cpu_us"] = (time.process_time() - c) / n * 1e6
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--session-s", type=float, default=300.0)
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results")
    args = ap.parse_args()
    results: dict[str, Any] = {
        "command": "python benchmarks/bench_participant.py " + " ".join(sys.argv[1:]),
        "machine": {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count()},
        "numpy": np.__version__,
        "stream_step_50": bench_step(args.steps, 50),
        "stream_step_10": bench_step(args.steps, 10),
        "parts": bench_parts(min(args.steps, 2000)),
        "session": bench_session(args.session_s, args.trials),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench_participant.json").write_text(json.dumps(results, indent=1))
    s50, s10, parts = results["stream_step_50"], results["stream_step_10"], results["parts"]
    lines = [
        "# Simulated participant: speed (light arm)",
        "",
        f"Command: `{results['command']}`  ",
        f"Machine: {results['machine']['platform']}, {results['machine']['cpus']} CPUs (shared; load average "
        "recorded per measurement), Python " + results["machine"]["python"],
        "",
        "| measurement | wall | CPU | load (start -> end) |",
        "| --- | --- | --- | --- |",
    ]
    for row in results["session"]:
        lines.append(
            f"| {row['seconds_simulated']:.0f} s session at 1 kHz, participant {row['participant']} "
            f"| {row['wall_s']:.1f} s | {row['cpu_s']:.1f} s | {row['load_start']:.1f} -> {row['load_end']:.1f} |"
        )
    for s in (s50, s10):
        lines.append(
            f"| `stream.step` of {s['n_samples']} samples ({s['calls']} calls) | median {s['wall_median_us']:.0f} us, "
            f"p95 {s['wall_p95_us']:.0f} us | {s['cpu_mean_us']:.0f} us | {s['load_start']:.1f} -> {s['load_end']:.1f} |"
        )
    lines += [
        "",
        "Parts of one step (CPU, mean): inverse kinematics "
        f"{parts['inverse_kinematics_cpu_us']:.0f} us, posture terms (J, R, force-length, gravity) "
        f"{parts['posture_terms_cpu_us']:.0f} us, muscle-sharing solve {parts['sharing_solve_cpu_us']:.0f} us.",
        "",
    ]
    (args.out / "bench_participant.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
