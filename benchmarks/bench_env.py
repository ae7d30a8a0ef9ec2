"""Speed of the CollabAssembly-v0 environment: control steps per second.

Writes ``docs/results/bench_env.json`` and ``docs/results/bench_env.md``.

Run: ``.venv/bin/python benchmarks/bench_env.py [--trials N]``

Cases (controller: the human follower; a step = one 50 ms control cycle = 25 physics steps):
1. ``true``: force_path="true", no reward model (physics + operator + sensor noise);
2. ``true+expert_reward``: force_path="true" with the default expert reward (skill.reward);
3. ``estimated``: force_path="estimated": participant arm model -> EMG/angles -> a ForceSource.
   The ForceSource is a trivial linear map of each chunk's EMG RMS (no trained model is needed
   for a speed measurement); a trained StreamingForceEstimator adds its own cost on top.

With ``--profile LABEL`` the script only profiles (pyinstrument, 0.2 ms sampling) the
``true+expert_reward`` case's timed loop (``--trials`` trials of the human follower, the same loop as
the throughput measurement) and writes ``docs/results/profile_env_<LABEL>.txt`` with the command and
the machine load on top.

With ``--estimator NAME`` (e.g. ``fos``, ``lstm``) a third, slow section trains that force model
(``myocollab.force``) on a simulated free-guiding session of participant 0 whose workspace box
is widened to cover the task (+-170 x +-120 x +-100 mm), checks it on a second session, and
runs the follower through the estimated-force path: open loop (the follower acts on the true
force, the estimate is only logged) and closed loop (the follower acts on the estimate).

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
from collections.abc import Callable
from pathlib import Path
from typing import Any

# single-threaded BLAS/OpenMP: idle BLAS threads spin and would be counted as this process's CPU time
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from _common import RmsForceSource, write_profile  # noqa: E402  (benchmarks/ is on sys.path when a script runs)

from myocollab.sim.assembly import AssemblyConfig, HumanFollower  # noqa: E402
from myocollab.sim.assembly.env import CollabAssemblyEnv, NullReward  # noqa: E402


def run_case(env: CollabAssemblyEnv, trials: int, after_trial: Callable[[list[np.ndarray]], None] | None = None,
             controller: Any = None, first_seed: int = 0) -> dict[str, Any]:
    """Run ``trials`` episodes (seeds ``first_seed``, ``first_seed + 1``, ...) with the human follower
    (or ``controller``, an object with ``reset()`` and ``act(force, dforce)``); ``after_trial`` (if
    given) is called after each trial, outside its timing, with the sanitised velocities the
    environment sent to the physics in each cycle (the physics-only reference replays them there,
    interleaved with the environment's trials so that both see the same load on the shared machine)."""
    ctrl = HumanFollower() if controller is None else controller
    steps, wall, cpu, trial_walls, sim_s = 0, 0.0, 0.0, [], []
    for i in range(trials):
        obs, _ = env.reset(seed=first_seed + i)
        ctrl.reset()
        sent: list[np.ndarray] = []
        t0 = time.perf_counter()
        c0 = time.process_time()
        n = 0
        for _ in range(env.config.max_cycles):
            obs, _, term, trunc, info = env.step(ctrl.act(obs[:3], obs[3:]))
            n += 1
            sent.append(info["velocity_cmd"])
            if term or trunc:
                break
        dt = time.perf_counter() - t0
        cpu += time.process_time() - c0
        if after_trial is not None:
            after_trial(sent)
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


class PhysicsOnly:
    """The reference of issue 14: the same MuJoCo model stepped by ``AssemblyPhysics.step_cycle``
    with the commands an environment trial sent (one call per control cycle, nothing else: no
    operator, sensor, observation, reward or safety rule). (A bare ``mujoco.mj_step`` loop of the
    model is no floor: ``step_cycle`` switches collision detection off in free space.)
    :meth:`replay` is ``run_case``'s ``after_trial``."""

    def __init__(self, cfg: AssemblyConfig) -> None:
        from myocollab.sim.assembly.physics import AssemblyPhysics

        self.phys = AssemblyPhysics(cfg)
        self.steps, self.cpu, self.trials = 0, 0.0, 0

    def replay(self, cmds: list[np.ndarray]) -> None:
        """One trial's commands from the start pose, timed (CPU)."""
        phys = self.phys
        phys.reset()
        c0 = time.process_time()
        for v in cmds:
            phys.step_cycle(v)
        self.cpu += time.process_time() - c0
        self.steps += len(cmds)
        self.trials += 1

    def result(self) -> dict[str, Any] | None:
        return {"control_steps": self.steps, "steps_per_s": self.steps / self.cpu} if self.steps else None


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


def estimated_path_check(name: str, epochs: int | None, seconds: float, episodes: int) -> dict[str, Any]:
    """Train force model ``name`` on simulated sessions and run the follower through it."""
    import torch

    from myocollab.force.registry import make_estimator
    from myocollab.force.streaming import StreamingForceEstimator
    from myocollab.sim.participant import Participant
    from myocollab.sim.participant.config import ParticipantConfig

    torch.set_num_threads(1)
    pcfg = ParticipantConfig(workspace_half_extent_m=(0.17, 0.12, 0.10))
    recs = [Participant(0, arm="light", config=pcfg).simulate_session(seconds, session_seed=s) for s in (0, 1)]
    kw: dict[str, Any] = {} if epochs is None else {"epochs": epochs}
    model = make_estimator(name, **kw).fit(recs[0])
    pred = model.predict(recs[1])
    f_ref = np.stack([np.interp(pred.t, recs[1].t, recs[1].force[:, i]) for i in range(3)], axis=1)
    out: dict[str, Any] = {
        "model": name,
        "epochs": epochs,
        "session_s": seconds,
        "holdout_rmse_n": np.sqrt(((pred.force - f_ref) ** 2).mean(0)).tolist(),
        "holdout_force_std_n": f_ref.std(0).tolist(),
    }

    def trial(seed: int, closed: bool) -> tuple[dict[str, Any], np.ndarray]:
        env = CollabAssemblyEnv(
            force_source=StreamingForceEstimator(model), participant_seed=0, reward=NullReward()
        )
        ctrl = HumanFollower()
        obs, info = env.reset(seed=seed)
        ctrl.reset()
        f_true = info["true_force_n"]
        for _ in range(env.config.max_cycles):
            f = obs[:3] if closed else f_true
            df = obs[3:] if closed else np.zeros(3)
            obs, _, term, trunc, info = env.step(ctrl.act(f, df))
            f_true = info["true_force_n"]
            if term or trunc:
                break
        rec = env.trial_record()
        rmse = np.sqrt(((rec.force_obs_n - rec.force_true_n) ** 2).mean(0))
        return env.trial_summary(), rmse

    summary, rmse = trial(0, closed=False)
    out["open_loop"] = {"success": summary["success"], "estimate_rmse_n": rmse.tolist()}
    closed = [trial(s, closed=True) for s in range(episodes)]
    out["closed_loop"] = [
        {**s, "estimate_rmse_n": r.tolist()} for s, r in closed
    ]
    return out


def profile(label: str, trials: int, out: Path) -> None:
    """Profile the ``true+expert_reward`` case's loop (pyinstrument) into ``out/profile_env_<label>.txt``."""
    env = CollabAssemblyEnv(force_path="true", config=AssemblyConfig())
    run_case(env, 1)  # compile / load the kernels outside the profile

    def work() -> str:
        r = run_case(env, trials)
        return f"{r['control_steps']} steps in {trials} trials; {r['steps_per_s']:.0f} steps/s (CPU) under the profiler"

    write_profile("env", label, "CollabAssemblyEnv(force_path='true') with the default expert reward, HumanFollower",
                  work, out, "bench_env.py", head_chars=None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--participants", type=int, default=10, help="participants per controller in the outcome table")
    ap.add_argument("--estimator", default=None, help="also train this force model and run the estimated path (slow)")
    ap.add_argument("--epochs", type=int, default=None, help="epochs for a neural --estimator")
    ap.add_argument("--session-s", type=float, default=100.0, help="length of each simulated training/test session")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results")
    ap.add_argument("--profile", metavar="LABEL", default=None,
                    help="only profile the true+expert_reward loop into OUT/profile_env_LABEL.txt")
    args = ap.parse_args()
    if args.profile:
        profile(args.profile, args.trials, args.out)
        return
    cfg = AssemblyConfig()
    load0 = os.getloadavg()[0]
    results: dict[str, Any] = {}
    notes: list[str] = []
    results["true"] = run_case(CollabAssemblyEnv(force_path="true", config=cfg, reward=NullReward()), args.trials)
    ref = PhysicsOnly(cfg)
    try:
        env = CollabAssemblyEnv(force_path="true", config=cfg)
        results["true+expert_reward"] = run_case(env, args.trials, ref.replay)
    except ImportError as exc:
        notes.append(f"expert reward unavailable ({exc}); case skipped")
    reference = ref.result()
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
    check = None
    if args.estimator:
        check = estimated_path_check(args.estimator, args.epochs, args.session_s, episodes=3)
    doc = {
        "benchmark": "bench_env",
        "command": " ".join([".venv/bin/python", "benchmarks/bench_env.py", *sys.argv[1:]]),
        "machine": {"python": platform.python_version(), "cpu_count": os.cpu_count(), "platform": platform.platform()},
        "targets": {"true_steps_per_s": 2000, "true_20s_trial_s": 0.2, "estimated_steps_per_s": 500},
        "load_average_1min_start": load0,
        "load_average_1min": os.getloadavg()[0],
        "results": results,
        "physics_only_reference": reference,
        "env_with_reward_vs_physics_only": (
            results["true+expert_reward"]["steps_per_s"] / reference["steps_per_s"] if reference else None
        ),
        "controller_outcomes": table,
        "estimated_path_check": check,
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
    if reference is not None:
        ratio = doc["env_with_reward_vs_physics_only"]
        lines.append(
            f"| physics only (reference): `AssemblyPhysics.step_cycle` with the commands of the `true+expert_reward` "
            f"trials, each replayed right after its trial | {reference['steps_per_s']:.0f} | | | {args.trials} | |"
        )
        us_env, us_phys = 1e6 / results["true+expert_reward"]["steps_per_s"], 1e6 / reference["steps_per_s"]
        lines += [
            "",
            f"Env with the expert reward / physics-only loop, same run (issue 14 target >= 0.8): **{ratio:.3f}**"
            + (" (met)." if ratio >= 0.8 else " (not met)."),
            f"Per control step (CPU): env with the expert reward and the follower {us_env:.0f} us, physics only "
            f"{us_phys:.0f} us, everything else {us_env - us_phys:.0f} us (the target allows {us_phys / 0.8 - us_phys:.0f} us).",
        ]
    lines += ["", "Targets: true path >= 2000 steps/s and a 20 s trial <= 0.2 s; estimated path >= 500 steps/s.", ""]
    lines += [f"- {n}" for n in notes]
    lines += [
        f"- 1-minute load average at the start {load0:.1f}, at the end {doc['load_average_1min']:.1f} "
        "(other jobs share the 2 cores)",
        "",
    ]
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
    if check is not None:
        fmt = lambda xs: ", ".join(f"{x:.1f}" for x in xs)  # noqa: E731
        lines += [
            "",
            f"## Estimated-force path with a trained `{check['model']}` (epochs {check['epochs']})",
            "",
            f"Trained on a {check['session_s']:.0f} s free-guiding session of participant 0 (workspace box widened to the task),",
            f"tested on a second session: RMSE (x, y, z) {fmt(check['holdout_rmse_n'])} N "
            f"(force std {fmt(check['holdout_force_std_n'])} N).",
            "",
            f"- open loop (follower on the true force): estimate RMSE along the trial {fmt(check['open_loop']['estimate_rmse_n'])} N",
        ]
        for i, c in enumerate(check["closed_loop"]):
            lines.append(
                f"- closed loop, episode {i}: success {c['success']}, safety stop {c['safety_stop']}, "
                f"error {c['assembly_error_mm']:.1f} mm, estimate RMSE {fmt(c['estimate_rmse_n'])} N"
            )
    (args.out / "bench_env.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
