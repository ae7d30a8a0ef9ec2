"""Benchmark of the collaborative controllers -> docs/results/bench_control.{json,md}.

Measures (true-force path: the EMG-estimated path adds the participant simulation and the
force network to every cycle and is not what is being timed here):

1. per-cycle costs: one environment step, one learner update (4T = 128 samples), one
   controller ``act`` per controller;
2. training wall time of the proposed imitation actor-critic for each budget (default
   ``quick`` and ``full``), per phase (warm start, pre-training, task training), the time to
   reach the reward plateau (first point where the trailing mean is within 10 % of the final
   level's distance from the start), and Figure 12 of each run
   (``docs/results/assembly_figure12_<budget>.png``, both phases, demonstration level 2);
3. with ``--compare``, the 4 x 30-trial comparison (GPRIL, ADC, proposed, ablation):
   evaluation time only.

Run: ``.venv/bin/python benchmarks/bench_control.py [--budgets quick,full] [--compare --trials 30]``.
Targets (issue 11): both phases <= 2 min (quick) and <= 10 min (full) on 2 cores.
The machine is shared; the load average is recorded beside the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "docs" / "results"


def plateau_index(x: np.ndarray, window: int) -> int | None:
    """First index where the trailing mean is within 10 % of (final - start) of the final level."""
    if x.size < 2 * window:
        return None
    c = np.cumsum(np.insert(x, 0, 0.0))
    trailing = (c[window:] - c[:-window]) / window  # trailing[i] = mean(x[i : i + window])
    final = trailing[-1]
    start = trailing[0]
    tol = 0.1 * abs(final - start) + 1e-9
    ok = np.abs(trailing - final) <= tol
    # the first index after which it stays within tolerance
    bad = np.flatnonzero(~ok)
    first = 0 if bad.size == 0 else int(bad[-1] + 1)
    return first + window


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--budgets", default="quick,full", help="comma-separated training budgets to time")
    ap.add_argument("--compare", action="store_true", help="also time the 4 x TRIALS comparison")
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "bench_control")
    args = ap.parse_args()
    torch.set_num_threads(1)

    from myocollab.control.actor_critic import ImitationActorCritic
    from myocollab.control.train import TrainConfig, ac_config_from_demos, curves_to_json, train_imitation_ac
    from myocollab.experiments.assembly_compare import BUDGETS, prepare_participant, run_assembly_compare

    res: dict = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "torch": torch.__version__}}
    res["machine"]["load_avg_start"] = os.getloadavg()

    setup = prepare_participant(1)
    env = setup.env_factory("assembly")
    obs, _ = env.reset(seed=0)
    t0 = time.perf_counter()
    n = 0
    done = False
    while not done and n < 200:
        obs, _, te, tr, _ = env.step(np.clip(0.002 * obs[:3], -0.02, 0.02))
        n += 1
        done = te or tr
    res["env_step_ms"] = 1e3 * (time.perf_counter() - t0) / n

    cfg = ac_config_from_demos(setup.samples)
    ag = ImitationActorCritic(cfg, 0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        f = rng.normal(0, 8, 3)
        z, _ = ag.sample_action(ag.normalise(f, np.zeros(3)))
        ag.store(f, np.zeros(3), z, rng.normal(size=3), f, np.zeros(3), False)
    t0 = time.perf_counter()
    for _ in range(100):
        ag.update()
    res["update_ms"] = 1e3 * (time.perf_counter() - t0) / 100

    from myocollab.report.control import plot_reward_curves

    targets = {"quick": 120.0, "full": 600.0}
    res["training"] = {}
    for budget in [b.strip() for b in args.budgets.split(",") if b.strip()]:
        b = BUDGETS[budget]
        tc = TrainConfig(pretrain_iters=b.pretrain_iters, task_episodes=b.task_episodes, seed=0)
        t0 = time.perf_counter()
        tr_res = train_imitation_ac(setup.env_factory, cfg, tc, demos=setup.samples)
        total = time.perf_counter() - t0
        c = tr_res.curves
        pre = np.asarray(c.pretrain_reward)
        task = np.asarray(c.task_mean_reward)
        p_idx = plateau_index(pre, 100)
        t_idx = plateau_index(task, 2 if task.size < 20 else 5)
        fig = plot_reward_curves(curves_to_json(c, tc), OUT / f"assembly_figure12_{budget}.png",
                                 title=f"proposed, participant 1, budget {budget} (true force + sensor noise)")
        res["training"][budget] = {
            "pretrain_iters": b.pretrain_iters,
            "task_episodes": b.task_episodes,
            "task_steps": int(np.sum(c.task_steps)),
            "wall_s": {**c.wall_s, "total": total},
            "target_s": targets.get(budget),
            "pretrain_plateau_iter": p_idx,
            "pretrain_plateau_s": None if p_idx is None else c.wall_s["pretrain"] * p_idx / max(pre.size, 1),
            "pretrain_final_reward": float(pre[-200:].mean()) if pre.size else None,
            "task_plateau_episode": t_idx,
            "task_mean_reward": task.round(3).tolist(),
            "task_success": c.task_success,
            "figure12": str(Path(fig).relative_to(REPO)),
        }

    if args.compare:
        out = run_assembly_compare(args.out, trials=args.trials, budget="quick", include=["GPRIL", "ADC", "proposed", "ablation"])
        p1 = out["participants"]["1"]
        res["compare"] = {
            "trials": args.trials,
            "controllers": list(p1["controllers"]),
            "eval_s_total": p1["eval_seconds"],
            "eval_s_per_controller": {k: v["eval_seconds"] for k, v in p1["controllers"].items()},
            "fit_s_per_controller": {k: v["training"]["fit_seconds"] for k, v in p1["controllers"].items()},
            "wall_s_with_training": out["wall_seconds"],
        }
    res["machine"]["load_avg_end"] = os.getloadavg()
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "bench_control.json").write_text(json.dumps(res, indent=2))
    md = [
        "# bench_control",
        "",
        f"Command: `.venv/bin/python benchmarks/bench_control.py --budgets {args.budgets}"
        + (f" --compare --trials {args.trials}" if args.compare else "") + "`",
        f"Machine: {res['machine']['platform']}, {res['machine']['cpus']} CPUs (shared), load average at start "
        f"{res['machine']['load_avg_start'][0]:.1f}, at end {res['machine']['load_avg_end'][0]:.1f}. True-force path, "
        "torch with 1 thread.",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| environment step (true-force path) | {res['env_step_ms']:.2f} ms |",
        f"| learner update (4T = {cfg.batch_size} samples) | {res['update_ms']:.2f} ms |",
    ]
    for budget, tr in res["training"].items():
        w = tr["wall_s"]
        md += [
            f"| **{budget}**: warm start ({cfg.bc_epochs} epochs) | {w['warm_start']:.1f} s |",
            f"| {budget}: pre-training, {tr['pretrain_iters']} iterations | {w['pretrain']:.1f} s "
            f"(plateau at iteration {tr['pretrain_plateau_iter']}) |",
            f"| {budget}: task training, {tr['task_episodes']} episodes ({tr['task_steps']} cycles) | {w['task']:.1f} s "
            f"(plateau at episode {tr['task_plateau_episode']}; {sum(tr['task_success'])}/{len(tr['task_success'])} assembled) |",
            f"| {budget}: both phases | **{w['total']:.1f} s** (target <= {tr['target_s']:.0f} s) |",
        ]
    md.append("")
    for budget, tr in res["training"].items():
        md.append(f"Figure 12 ({budget}): `{tr['figure12']}`")
    if "compare" in res:
        cp = res["compare"]
        md += ["", f"Comparison, {len(cp['controllers'])} x {cp['trials']} trials, evaluation only: {cp['eval_s_total']:.1f} s "
               f"(incl. fitting/training {cp['wall_s_with_training']:.1f} s). Per controller: "
               + ", ".join(f"{k} {v:.1f}" for k, v in cp["eval_s_per_controller"].items())]
    md.append("")
    (OUT / "bench_control.md").write_text("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
