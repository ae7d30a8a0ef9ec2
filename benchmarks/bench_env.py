"""Speed of the CollabAssembly-v0 environment: control steps per second.

Writes ``docs/results/bench_env.json`` and ``docs/results/bench_env.md``.

Run: ``.venv/bin/python benchmarks/bench_env.py [--trials N]``

Cases (controller: the human follower; a step = one 50 ms control cycle = 25 physics steps):
1. ``true``: force_path="true", no reward model (physics + operator + sensor noise);
2. ``true+expert_reward``: force_path="true" with the default expert reward (skill.reward);
3. ``estimated``: force_path="estimated": participant arm model -> EMG/angles -> a ForceSource.
   The ForceSource is a trivial linear map of each chunk's EMG RMS (no trained model is needed
   for a speed measurement); a trained StreamingForceEstimator adds its own cost on top.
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
from myocollab.sim.assembly.demos import _NoReward  # noqa: E402
from myocollab.sim.assembly.env import CollabAssemblyEnv  # noqa: E402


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
    steps, wall, trial_walls, sim_s = 0, 0.0, [], []
    for i in range(trials):
        obs, _ = env.reset(seed=i)
        ctrl.reset()
        t0 = time.perf_counter()
        n = 0
        for _ in range(env.config.max_cycles):
            obs, _, term, trunc, info = env.step(ctrl.act(obs[:3], obs[3:]))
            n += 1
            if term or trunc:
                break
        dt = time.perf_counter() - t0
        steps += n
        wall += dt
        trial_walls.append(dt)
        sim_s.append(n * env.config.control_cycle_s)
    per_step = wall / steps
    return {
        "trials": trials,
        "control_steps": steps,
        "steps_per_s": steps / wall,
        "wall_per_20s_trial_s": per_step * (20.0 / env.config.control_cycle_s),
        "mean_trial_sim_s": float(np.mean(sim_s)),
        "mean_trial_wall_s": float(np.mean(trial_walls)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results")
    args = ap.parse_args()
    cfg = AssemblyConfig()
    results: dict[str, Any] = {}
    notes: list[str] = []
    results["true"] = run_case(CollabAssemblyEnv(force_path="true", config=cfg, reward=_NoReward()), args.trials)
    try:
        env = CollabAssemblyEnv(force_path="true", config=cfg)
        results["true+expert_reward"] = run_case(env, args.trials)
    except ImportError as exc:
        notes.append(f"expert reward unavailable ({exc}); case skipped")
    try:
        env = CollabAssemblyEnv(force_source=RmsForceSource(), force_path="estimated", config=cfg, reward=_NoReward())
        results["estimated"] = run_case(env, max(1, args.trials // 2))
        notes.append("estimated path uses a trivial RMS-linear ForceSource, not a trained StreamingForceEstimator")
    except ImportError as exc:
        notes.append(f"estimated path unavailable: the participant model could not be imported ({exc})")
    doc = {
        "benchmark": "bench_env",
        "command": ".venv/bin/python benchmarks/bench_env.py --trials " + str(args.trials),
        "machine": {"python": platform.python_version(), "cpu_count": os.cpu_count(), "platform": platform.platform()},
        "targets": {"true_steps_per_s": 2000, "true_20s_trial_s": 0.2, "estimated_steps_per_s": 500},
        "results": results,
        "notes": notes,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench_env.json").write_text(json.dumps(doc, indent=2) + "\n")
    lines = [
        "# bench_env: CollabAssembly-v0 speed",
        "",
        f"Command: `{doc['command']}` (2-core shared machine, controller = HumanFollower).",
        "",
        "| case | control steps/s | wall per 20 s trial (s) | trials | mean trial length (sim s) |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for k, r in results.items():
        lines.append(
            f"| {k} | {r['steps_per_s']:.0f} | {r['wall_per_20s_trial_s']:.3f} | {r['trials']} | {r['mean_trial_sim_s']:.1f} |"
        )
    lines += ["", "Targets: true path >= 2000 steps/s and a 20 s trial <= 0.2 s; estimated path >= 500 steps/s.", ""]
    lines += [f"- {n}" for n in notes]
    (args.out / "bench_env.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
