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
3. the parts of a step: inverse kinematics, ``posture_terms``, the sharing solve;
4. what a session looks like (not a speed): force sizes, posture ranges, EMG amplitudes and
   the EMG lead over force, for a few participants.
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


def bench_step(n_steps: int, n_samples: int, still: bool = False) -> dict[str, float]:
    person = Participant(0)
    stream = person.stream(0)
    rng = np.random.default_rng(0)
    pos, force = _path(n_steps, rng, person.workspace_center_m, 0.0005 * n_samples / 50)
    if still:  # the hand held still (e.g. pushing against a wall): IK and posture terms are reused
        pos[:] = person.workspace_center_m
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
        "still_hand": still,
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


def emg_force_lead_ms(rec: Any) -> tuple[int, float]:
    """Lag (ms) at which a linear map from zero-phase EMG envelopes best explains the force."""
    from scipy import signal

    b, a = signal.butter(2, 5.0, fs=rec.fs_hz)
    env = signal.filtfilt(b, a, np.abs(rec.emg - rec.emg.mean(axis=0)), axis=0)
    x = np.column_stack([env, np.ones(len(env))])
    best = (0, -np.inf)
    step = max(int(round(rec.fs_hz / 1000.0)), 1)
    for lag in range(-60 * step, 161 * step, 5 * step):
        xs, ys = (x[: len(x) - lag], rec.force[lag:]) if lag >= 0 else (x[-lag:], rec.force[:lag])
        w, *_ = np.linalg.lstsq(xs, ys, rcond=None)
        r2 = 1 - float(np.sum((ys - xs @ w) ** 2) / np.sum((ys - ys.mean(axis=0)) ** 2))
        if r2 > best[1]:
            best = (int(round(lag * 1000.0 / rec.fs_hz)), r2)
    return best


def characterise(seconds: float, participants: int) -> list[dict[str, Any]]:
    """What a session looks like: force sizes, posture ranges, EMG amplitudes, EMG lead."""
    rows = []
    for seed in range(participants):
        rec = Participant(seed).simulate_session(seconds, session_seed=0)
        fmag = np.linalg.norm(rec.force, axis=1)
        lead, r2 = emg_force_lead_ms(rec)
        rows.append(
            {
                "participant": seed,
                "force_norm_p50_n": float(np.percentile(fmag, 50)),
                "force_norm_p95_n": float(np.percentile(fmag, 95)),
                "force_norm_max_n": float(fmag.max()),
                "angle_range_deg": [float(v) for v in np.ptp(rec.angles, axis=0)],
                "emg_rms_mv": [float(v) for v in np.sqrt(np.mean(rec.emg**2, axis=0))],
                "emg_lead_ms": lead,
                "linear_r2_at_lead": r2,
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--session-s", type=float, default=300.0)
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--char-s", type=float, default=60.0, help="session length for the characterisation")
    ap.add_argument("--char-participants", type=int, default=3)
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results")
    args = ap.parse_args()
    results: dict[str, Any] = {
        "command": "python benchmarks/bench_participant.py " + " ".join(sys.argv[1:]),
        "machine": {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count()},
        "numpy": np.__version__,
        "stream_step_50": bench_step(args.steps, 50),
        "stream_step_10": bench_step(args.steps, 10),
        "stream_step_50_still": bench_step(args.steps, 50, still=True),
        "parts": bench_parts(min(args.steps, 2000)),
        "session": bench_session(args.session_s, args.trials),
        "characterisation": characterise(args.char_s, args.char_participants),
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
    for s in (s50, s10, results["stream_step_50_still"]):
        what = ", hand still" if s["still_hand"] else ", hand moving"
        lines.append(
            f"| `stream.step` of {s['n_samples']} samples{what} ({s['calls']} calls) | median {s['wall_median_us']:.0f} us, "
            f"p95 {s['wall_p95_us']:.0f} us | {s['cpu_mean_us']:.0f} us | {s['load_start']:.1f} -> {s['load_end']:.1f} |"
        )
    lines += [
        "",
        "Parts of one step (CPU, mean): inverse kinematics "
        f"{parts['inverse_kinematics_cpu_us']:.0f} us, posture terms (J, R, force-length, gravity) "
        f"{parts['posture_terms_cpu_us']:.0f} us, muscle-sharing solve {parts['sharing_solve_cpu_us']:.0f} us.",
        "",
        f"## What a {args.char_s:g} s free-guiding session looks like",
        "",
        "EMG lead: the lag at which a linear map from zero-phase (5 Hz) EMG envelopes best explains the "
        "measured force (R^2 at that lag beside it).",
        "",
        "| participant | force norm median / p95 / max (N) | angle ranges elbow, sx, sy, sz (deg) "
        "| EMG RMS per channel (mV) | EMG lead (ms) | R^2 |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for row in results["characterisation"]:
        lines.append(
            f"| {row['participant']} | {row['force_norm_p50_n']:.1f} / {row['force_norm_p95_n']:.1f} / "
            f"{row['force_norm_max_n']:.1f} | {', '.join(f'{v:.0f}' for v in row['angle_range_deg'])} | "
            f"{', '.join(f'{v:.3f}' for v in row['emg_rms_mv'])} | {row['emg_lead_ms']} | "
            f"{row['linear_r2_at_lead']:.3f} |"
        )
    lines.append("")
    (args.out / "bench_participant.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
