"""Speed of the CollabAssembly-v0 environment: control steps per second.

Writes ``docs/results/bench_env.json`` and ``docs/results/bench_env.md``.

Run: ``.venv/bin/python benchmarks/bench_env.py [--trials N]``

Cases (controller: the human follower; a step = one 50 ms control cycle = 25 physics steps):
1. ``true``: force_path="true", no reward model (physics + operator + sensor noise);
2. ``true+expert_reward``: force_path="true" with the default expert reward (skill.reward);
3. ``estimated``: force_path="estimated": participant arm model -> EMG/angles -> a ForceSource.
   The ForceSource is a trivial linear map of each chunk's EMG RMS (no trained model is needed
   for a speed measurement); a trained StreamingForceEstimator adds its own cost on top.

A second table checks that the task discriminates between controllers (true-force path,
participants 0..P-1, episode seed = participant): the human follower, proportional admittances
``v = (F - dead zone) / D`` of several D, a bang-bang controller and an integrating controller
(``v += k F``, which winds up and rams the fixture).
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

from myocollab.sim.assembly import AssemblyConfig, HumanFollower  # noqa: E402
from myocollab.sim.assembly.env import CollabAssemblyEnv, NullReward  # noqa: E402


class RmsForceSource:
    """Trivial ForceSource: force = W @ RMS(emg chunk). For timing only."""

    def __init__(self, n_channels: int = 6) -> None:
        self.w = np.random.default_rng(0).normal(0.0, 5.0, size=(3, n_channels))

    def reset(self) -> None:
        pass

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        if emg.shape[0] == 0:
            return np.zeros(3)
        return self.w @ np.sqrt(np.mean(emg * emg, axis=0))


def run_case(env: CollabAssemblyEnv, trials: int) -> dict[str, Any]:
    ctrl = HumanFollower()
    steps, wall, cpu, trial_walls, sim_s = 0, 0.0, 0.0, [], []
    for i in range(trials):
        obs, _ = env.reset(seed=i)
        ctrl.reset()
        t0 = time.perf_counter()
        c0 = time.process_time()
        n = 0
        for _ in range(env.config.max_cycles):
            obs, _, term, trunc, info = env.step(ctrl.act(obs[:3], obs[3:]))
            n += 1
            if term or trunc:
                break
        dt = time.perf_counter() - t0
        cpu += time.process_time() - c0
        steps += n
        wall += dt
        trial_walls.append(dt)
        sim_s.append(n * env.config.control_cycle_s)
    per_step = cpu / steps
    return {
        "trials": trials,
        "control_steps": steps,
        "steps_per_s": steps / cpu,
        "steps_per_s_wall": steps / wall,
        "cpu_per_20s_trial_s": per_step * (20.0 / env.config.control_cycle_s),
        "mean_trial_sim_s": float(np.mean(sim_s)),
        "mean_trial_wall_s": float(np.mean(trial_walls)),
    }


class Admittance:
    """v = (|F| - 0.3 N)_+ sign(F) / D, clipped to 0.02 m/s."""

    def __init__(self, damping_n_s_m: float) -> None:
        self.d = damping_n_s_m

    def reset(self) -> None:
        pass

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        return np.clip(np.sign(f) * np.maximum(np.abs(f) - 0.3, 0.0) / self.d, -0.02, 0.02)


class BangBang:
    """Full speed along the force direction when |F| > 1 N."""

    def reset(self) -> None:
        pass

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        return np.where(np.abs(f) > 1.0, 0.02 * np.sign(f), 0.0)


class Integrating:
    """v[t] = clip(v[t-1] + k F[t]): no damping, winds up."""

    def __init__(self, k: float) -> None:
        self.k = k
        self.v = np.zeros(3)

    def reset(self) -> None:
        self.v = np.zeros(3)

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        self.v = np.clip(self.v + self.k * f, -0.02, 0.02)
        return self.v


def outcomes(make: Any, participants: int, cfg: AssemblyConfig) -> dict[str, Any]:
    rows = []
    for p in range(participants):
        env = CollabAssemblyEnv(participant_seed=p, force_path="true", config=cfg, reward=NullReward())
        ctrl = make()
        obs, _ = env.reset(seed=p)
        ctrl.reset()
        for _ in range(env.config.max_cycles):
            obs, _, term, trunc, _ = env.step(ctrl.act(obs[:3], obs[3:]))
            if term or trunc:
                break
        rows.append(env.trial_summary())
    times = [r["assembly_time_s"] for r in rows if r["success"]]
    return {
        "n": participants,
        "success_rate": float(np.mean([r["success"] for r in rows])),
        "safety_stop_rate": float(np.mean([r["safety_stop"] for r in rows])),
        "mean_assembly_time_s": float(np.mean(times)) if times else None,
        "mean_error_mm": float(np.mean([r["assembly_error_mm"] for r in rows])),
        "mean_peak_contact_n": float(np.mean([r["peak_contact_force_n"] for r in rows])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--participants", type=int, default=10, help="participants per controller in the outcome table")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results")
    args = ap.parse_args()
    cfg = AssemblyConfig()
    results: dict[str, Any] = {}
    notes: list[str] = []
    results["true"] = run_case(CollabAssemblyEnv(force_path="true", config=cfg, reward=NullReward()), args.trials)
    try:
        env = CollabAssemblyEnv(force_path="true", config=cfg)
        results["true+expert_reward"] = run_case(env, args.trials)
    except ImportError as exc:
        notes.append(f"expert reward unavailable ({exc}); case skipped")
    try:
        env = CollabAssemblyEnv(force_source=RmsForceSource(), force_path="estimated", config=cfg, reward=NullReward())
        results["estimated"] = run_case(env, max(1, args.trials // 2))
        notes.append("estimated path uses a trivial RMS-linear ForceSource, not a trained StreamingForceEstimator")
    except ImportError as exc:
        notes.append(f"estimated path unavailable: the participant model could not be imported ({exc})")
    controllers: dict[str, Any] = {
        "HumanFollower (default)": lambda: HumanFollower(),
        "admittance D=150 N s/m": lambda: Admittance(150.0),
        "admittance D=550 N s/m": lambda: Admittance(550.0),
        "admittance D=2000 N s/m": lambda: Admittance(2000.0),
        "bang-bang (1 N threshold)": lambda: BangBang(),
        "integrating k=2e-5": lambda: Integrating(2e-5),
    }
    table = {name: outcomes(mk, args.participants, cfg) for name, mk in controllers.items()}
    doc = {
        "benchmark": "bench_env",
        "command": f".venv/bin/python benchmarks/bench_env.py --trials {args.trials} --participants {args.participants}",
        "machine": {"python": platform.python_version(), "cpu_count": os.cpu_count(), "platform": platform.platform()},
        "targets": {"true_steps_per_s": 2000, "true_20s_trial_s": 0.2, "estimated_steps_per_s": 500},
        "load_average_1min": os.getloadavg()[0],
        "results": results,
        "controller_outcomes": table,
        "notes": notes,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench_env.json").write_text(json.dumps(doc, indent=2) + "\n")
    lines = [
        "# bench_env: CollabAssembly-v0 speed",
        "",
        f"Command: `{doc['command']}` (2-core shared machine, controller = HumanFollower).",
        "",
        "Throughput is control steps per CPU second of this process (robust to other jobs on the",
        "shared cores); wall-clock steps/s under the load at the time are given beside it.",
        "",
        "| case | control steps/s (CPU) | steps/s (wall) | CPU per 20 s trial (s) | trials | mean trial length (sim s) |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for k, r in results.items():
        lines.append(
            f"| {k} | {r['steps_per_s']:.0f} | {r['steps_per_s_wall']:.0f} | {r['cpu_per_20s_trial_s']:.3f} | "
            f"{r['trials']} | {r['mean_trial_sim_s']:.1f} |"
        )
    lines += ["", "Targets: true path >= 2000 steps/s and a 20 s trial <= 0.2 s; estimated path >= 500 steps/s.", ""]
    lines += [f"- {n}" for n in notes]
    lines += [f"- 1-minute load average at the end: {doc['load_average_1min']:.1f} (other jobs share the 2 cores)", ""]
    lines += [
        "## Task outcomes with reference controllers",
        "",
        f"True-force path, participants 0..{args.participants - 1} (episode seed = participant).",
        "",
        "| controller | success | safety stops | mean time (s, successes) | mean error (mm) | mean peak contact (N) |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, r in table.items():
        t = "-" if r["mean_assembly_time_s"] is None else f"{r['mean_assembly_time_s']:.1f}"
        lines.append(
            f"| {name} | {r['success_rate']:.0%} | {r['safety_stop_rate']:.0%} | {t} | "
            f"{r['mean_error_mm']:.2f} | {r['mean_peak_contact_n']:.1f} |"
        )
    (args.out / "bench_env.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
