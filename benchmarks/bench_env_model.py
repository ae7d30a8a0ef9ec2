"""Assembly-environment speed with a trained force model in the loop (the real EMG path).

``bench_env.py`` measures the estimated-force path with a trivial stand-in estimator; this
script measures it with a saved model (``myocollab force train`` or the demo's
``runs/demo/force/participant1/models/aga-tgnn``), the expert reward on, and the reference
human-like follower as the controller. Writes ``docs/results/bench_env_model.{json,md}``.

Usage::

    .venv/bin/python benchmarks/bench_env_model.py --model runs/demo/force/participant1/models/aga-tgnn

BLAS and OpenMP run single-threaded (``OPENBLAS_NUM_THREADS=1`` etc. unless set): idle BLAS
threads spin and would be counted as CPU time of the tiny products. ``--profile LABEL`` also
writes a pyinstrument call tree of the same loop to ``docs/results/profile_env_model_LABEL.txt``
(a second, profiled run; the timings above come from the unprofiled one).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import torch  # noqa: E402

from myocollab.atomic import write_json_atomic, write_text_atomic  # noqa: E402
from myocollab.force.io import load_model  # noqa: E402
from myocollab.force.streaming import StreamingForceEstimator  # noqa: E402
from myocollab.sim.assembly.env import CollabAssemblyEnv  # noqa: E402
from myocollab.sim.assembly.follower import HumanFollower  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _run_trials(env, follower, n_trials: int) -> int:  # type: ignore[no-untyped-def]
    """Run ``n_trials`` seeded trials (seeds 0..n-1) of ``follower`` in ``env``; returns the control steps."""
    steps = 0
    for trial in range(n_trials):
        obs, _ = env.reset(seed=trial)
        follower.reset()
        done = False
        while not done:
            obs, _, term, trunc, _ = env.step(follower.act(obs[:3], obs[3:6]))
            steps += 1
            done = bool(term or trunc)
    return steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, required=True, help="saved force-model folder")
    parser.add_argument("--participant", type=int, default=1, help="simulated participant seed")
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "bench_env_model")
    parser.add_argument("--profile", default=None, metavar="LABEL", help="also write a pyinstrument profile of the loop")
    args = parser.parse_args()
    torch.set_num_threads(1)
    est = load_model(args.model)
    env = CollabAssemblyEnv(force_source=StreamingForceEstimator(est), participant_seed=args.participant)
    follower = HumanFollower()
    steps = 0
    # CPU seconds spent in the two parts of the EMG path (the rest is physics, operator, reward)
    spent = {"force estimator (StreamingForceEstimator.update)": 0.0, "EMG/angle synthesis (ParticipantStream.step)": 0.0}

    def timed(fn, key):  # type: ignore[no-untyped-def]
        def wrapper(*a, **k):  # type: ignore[no-untyped-def]
            c = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent[key] += time.process_time() - c
        return wrapper

    keys = list(spent)
    env.force_source.update = timed(env.force_source.update, keys[0])  # type: ignore[method-assign,union-attr]
    obs, _ = env.reset(seed=0)  # builds the participant stream (and compiles/loads the kernels)
    env._stream.step = timed(env._stream.step, keys[1])  # type: ignore[method-assign,union-attr]
    for k in keys:
        spent[k] = 0.0
    load0 = os.getloadavg()[0]
    cpu0, wall0 = time.process_time(), time.perf_counter()
    steps += _run_trials(env, follower, args.trials)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    per_step_us = {k: v / steps * 1e6 for k, v in spent.items()}
    per_step_us["rest (physics, operator, observation, reward, safety)"] = cpu / steps * 1e6 - sum(per_step_us.values())
    result = {"model": str(args.model), "model_name": est.__class__.__name__, "participant": args.participant,
              "trials": args.trials, "steps": steps, "steps_per_s_cpu": steps / cpu, "steps_per_s_wall": steps / wall,
              "cpu_us_per_step": per_step_us,
              "load_average_start": load0, "load_average_end": os.getloadavg()[0]}
    write_json_atomic(args.out.with_suffix(".json"), result)
    cmd = f"`nice -n 5 .venv/bin/python benchmarks/bench_env_model.py --model {args.model}`"
    md = (f"# Assembly environment with a trained force model in the loop\n\nCommand: {cmd}\n\n"
          f"Model `{args.model}`; participant {args.participant}; {args.trials} trials with the human-like follower; "
          "expert reward on; each reset includes the 2 s estimator warm-up.\n\n"
          "| steps | control steps/s (CPU) | control steps/s (wall) | load average start / end |\n|---:|---:|---:|---|\n"
          f"| {steps} | {steps / cpu:.0f} | {steps / wall:.0f} | {load0:.1f} / {os.getloadavg()[0]:.1f} |\n\n"
          "CPU per control step (50 ms of EMG = 50 samples, 5 model steps), microseconds:\n\n"
          "| part | us per control step |\n|---|---:|\n"
          + "".join(f"| {k} | {v:.0f} |\n" for k, v in per_step_us.items())
          + "\nTargets: issue #4 >= 500 control steps/s; issue 14 >= 2000 control steps/s "
          f"({'met' if steps / cpu >= 2000 else 'not met'}).\n")
    write_text_atomic(args.out.with_suffix(".md"), md)
    print(json.dumps(result, indent=2))
    if args.profile:
        _profile(env, follower, args)


def _profile(env: CollabAssemblyEnv, follower: HumanFollower, args: argparse.Namespace) -> None:
    """pyinstrument call tree of the same trials, to ``docs/results/profile_env_model_<label>.txt``."""
    from pyinstrument import Profiler

    load0 = os.getloadavg()[0]
    prof = Profiler(interval=0.0002)
    prof.start()
    steps = _run_trials(env, follower, args.trials)
    prof.stop()
    cmd = f"nice -n 5 .venv/bin/python benchmarks/bench_env_model.py --model {args.model} --profile {args.profile}"
    head = (f"# profile: env_model_{args.profile}\n# command: {cmd}\n"
            f"# date: {time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}\n"
            f"# load average before {load0:.2f}, after {os.getloadavg()[0]:.2f} (2 cores shared with other agents)\n"
            f"# EMG path: participant {args.participant}, {args.model}, human-like follower, expert reward; "
            f"{steps} env steps (+ the resets' warm-ups)\n\n")
    text = prof.output_text(unicode=False, color=False, show_all=False)
    write_text_atomic(ROOT / "docs" / "results" / f"profile_env_model_{args.profile}.txt", head + text)


if __name__ == "__main__":
    main()
