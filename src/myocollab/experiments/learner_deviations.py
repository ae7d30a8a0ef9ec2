"""Each documented deviation of the proposed learner, undone one at a time (``docs/control.md``).

For every variant: train the ``proposed`` actor-critic of participant ``P`` with the quick budget
and seed 0 with exactly one :class:`~myocollab.control.actor_critic.ACConfig` field (or the
environment's reward reading) changed, then run ``trials`` seeded evaluation trials. No algorithm
logic here; it wires :mod:`myocollab.control.registry` and :mod:`myocollab.control.evaluation`.

Run::

    python -m myocollab.experiments.learner_deviations --out docs/results/control_deviations \\
        [--participant 1] [--trials 10] [--base-bc-coef 100] [--variants "name;name"]
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from myocollab.skill.reward import PAPER_READING, SLIDING20_READING

#: One change each, against the base learner.
VARIANTS: dict[str, dict[str, Any]] = {
    "proposed": {},
    "reward window20-per-axis": {"reward": SLIDING20_READING},
    "terminal_success=zero": {"terminal_success": "zero"},
    "old exploration (sigma_min 0.3, init 0.6)": {"sigma_min": 0.3, "init_sigma": 0.6},
    "normalize_advantage=True": {"normalize_advantage": True},
    "actor_lr=1e-3": {"actor_lr": 1e-3},
    "gaussian entropy": {"entropy_of_squashed": False},
    "squash=clip": {"squash": "clip"},
    "bc_coef=0 (warm start only)": {"bc_coef": 0.0},
    "mirror_augment=False": {"mirror_augment": False},
    "ratio_max=0": {"ratio_max": 0.0},
}


def run_variant(name: str, participant: int, trials: int, base_bc_coef: float | None) -> dict[str, Any]:
    """Train and evaluate one variant; returns the Table-4 metrics, safety stops and training time."""
    from myocollab.control.evaluation import evaluate_controller, summarise
    from myocollab.control.registry import BUDGETS, BuildContext, actor_critic_config
    from myocollab.control.train import TrainConfig, train_imitation_ac
    from myocollab.experiments.assembly_compare import prepare_participant

    change = dict(VARIANTS[name])
    reading = change.pop("reward", PAPER_READING)
    setup = prepare_participant(participant, reward=reading)
    b = BUDGETS["quick"]
    cfg = actor_critic_config("proposed", BuildContext(setup.samples, setup.env_factory, b, 0, reward=reading))
    if base_bc_coef is not None:
        cfg = replace(cfg, bc_coef=base_bc_coef)
    cfg = replace(cfg, **change)
    t0 = time.perf_counter()
    res = train_imitation_ac(setup.env_factory, cfg, TrainConfig(pretrain_iters=b.pretrain_iters, task_episodes=b.task_episodes,
                                                                 seed=0), demos=setup.samples)
    trials_res, _ = evaluate_controller(name, res.controller(), setup.env_factory, setup.criteria, trials)
    s = summarise(trials_res)
    return {**{k: s[k]["mean"] for k in ("comfort", "smoothness", "time_s", "error_mm", "success_rate")},
            "safety_stops": s["n_safety_stop"], "train_s": time.perf_counter() - t0,
            "task_success_in_training": int(sum(res.curves.task_success))}


def markdown(rows: dict[str, dict[str, Any]], command: str, trials: int) -> str:
    """The variants as a Markdown table."""
    def f(x: Any, d: int = 2) -> str:
        return "n/a" if x is None else f"{x:.{d}f}"

    lines = [f"Command: `{command}`", "",
             f"| variant | success ({trials} trials) | comfort | smoothness | time (s) | error (mm) | safety stops | "
             "training episodes assembled |", "|---|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        lines.append(f"| {name} | {100 * r['success_rate']:.0f} % | {f(r['comfort'])} | {f(r['smoothness'])} | "
                     f"{f(r['time_s'], 1)} | {f(r['error_mm'])} | {r['safety_stops']} | {r['task_success_in_training']}/6 |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    """Command-line entry (see the module docstring)."""
    import torch

    from myocollab.atomic import write_json_atomic, write_text_atomic

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="OUT.md and OUT.json are written")
    ap.add_argument("--participant", type=int, default=1)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--base-bc-coef", type=float, default=None, help="bc_coef of the base learner (default: ACConfig's)")
    ap.add_argument("--variants", default=";".join(VARIANTS), help="';'-separated names of VARIANTS")
    args = ap.parse_args(argv)
    names = [n for n in args.variants.split(";") if n]
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        ap.error(f"unknown variant(s) {unknown}; choose from {list(VARIANTS)}")
    torch.set_num_threads(1)
    rows = {}
    for name in names:
        rows[name] = run_variant(name, args.participant, args.trials, args.base_bc_coef)
        print(name, json.dumps(rows[name]), flush=True)
    command = "python -m myocollab.experiments.learner_deviations " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    write_json_atomic(args.out.with_suffix(".json"), {"command": command, "rows": rows})
    write_text_atomic(args.out.with_suffix(".md"), markdown(rows, command, args.trials))


if __name__ == "__main__":
    main()
