"""Wall time of the controller comparison (4 controllers x 30 trials), and GPRIL against scikit-learn.

1. ``run_assembly_compare`` with GPRIL, ADC, proposed and ablation at the ``quick`` budget
   (training included, as ``myocollab assembly compare`` runs it): evaluation seconds per
   controller and in total (issue 14 target: <= 30 s on 2 cores), the trials evaluated by
   ``--workers`` processes (default 1; the results equal the serial ones; ``bench_compare_workers.py``
   measured no gain from 2 on this shared 2-core machine);
2. GPRIL once more on the same 30 trials with its per-cycle prediction through scikit-learn's
   ``GaussianProcessRegressor.predict`` (``predict_sklearn``, the reference the kernel-weight
   product replaced): its evaluation seconds in the same run, and the largest difference of
   every per-trial metric between the two (the comparison's results must not change beyond
   floating-point noise).

Run: ``nice -n 5 .venv/bin/python benchmarks/bench_compare.py [--trials 30] [--workers 2]``.
Writes ``docs/results/bench_compare.{json,md}``; the comparison's own tables go to
``runs/bench_compare/``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "docs" / "results"


class SklearnGPRIL:
    """A fitted GPRILController whose per-cycle mean goes through scikit-learn (the reference)."""

    def __init__(self, gp: Any) -> None:
        self.gp = gp
        self.name = "GPRIL (sklearn predict)"

    def reset(self) -> None:
        pass

    def act(self, force_n: np.ndarray, dforce_n: np.ndarray) -> np.ndarray:
        from myocollab.safety import sanitize_velocity

        f = np.asarray(force_n, dtype=np.float64).reshape(3)
        df = np.asarray(dforce_n, dtype=np.float64).reshape(3)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(df))):
            return np.zeros(3)
        return sanitize_velocity(self.gp.predict_sklearn(f, df), self.gp.v_max_m_s).velocity_m_s


def main() -> None:
    import torch

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--budget", default="quick")
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "bench_compare")
    ap.add_argument("--workers", type=int, default=1, help="processes per controller's evaluation (1 = serial)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    from myocollab.experiments.assembly_compare import (
        BUDGETS,
        build_controllers,
        evaluate_controller,
        prepare_participant,
        run_assembly_compare,
    )

    load0 = os.getloadavg()
    t0 = time.perf_counter()
    include = ["GPRIL", "ADC", "proposed", "ablation"]
    out = run_assembly_compare(args.out, trials=args.trials, budget=args.budget, include=include,
                               eval_workers=args.workers)
    wall = time.perf_counter() - t0
    p1 = out["participants"]["1"]
    load1 = os.getloadavg()

    setup = prepare_participant(1)
    ctrls, _ = build_controllers(setup, BUDGETS[args.budget], 0, None, ["GPRIL"])
    ref = SklearnGPRIL(ctrls["GPRIL"])
    t1 = time.perf_counter()
    ref_res, _ = evaluate_controller("GPRIL", ref, setup.env_factory, setup.criteria, args.trials, workers=args.workers)
    ref_s = time.perf_counter() - t1
    load2 = os.getloadavg()
    new_trials = p1["controllers"]["GPRIL"]["trials"]
    diffs: dict[str, float] = {}
    for key in ("comfort", "smoothness", "error_mm", "duration_s", "peak_contact_force_n"):
        a = np.array([t[key] for t in new_trials], dtype=float)
        b = np.array([asdict(r)[key] for r in ref_res], dtype=float)
        diffs[key] = float(np.max(np.abs(a - b)))
    same_success = [t["success"] for t in new_trials] == [r.success for r in ref_res]

    per = {k: v["eval_seconds"] for k, v in p1["controllers"].items()}
    res = {
        "command": "nice -n 5 .venv/bin/python benchmarks/bench_compare.py " + " ".join(sys.argv[1:]),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "loadavg_start": list(load0),
        "loadavg_after_compare": list(load1),
        "loadavg_end": list(load2),
        "trials": args.trials,
        "budget": args.budget,
        "eval_workers": args.workers,
        "eval_s_total": p1["eval_seconds"],
        "eval_s_per_controller": per,
        "wall_s_with_training": wall,
        "gpril_sklearn_eval_s": ref_s,
        "gpril_kernel_vs_sklearn_max_abs_diff": diffs,
        "gpril_same_success": same_success,
        "target_eval_s": 30.0,
    }
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "bench_compare.json").write_text(json.dumps(res, indent=2) + "\n")
    md = [
        "# Controller comparison wall time (issue 14)",
        "",
        f"Command: `{res['command']}` ({res['date_utc']}; 2 cores shared with other agents' jobs, load average "
        f"{load0[0]:.1f} at the start, {load1[0]:.1f} after the comparison, {load2[0]:.1f} at the end). "
        f"True-force path, participant 1, {args.budget} budget, evaluation in {args.workers} process(es) per controller "
        "(`evaluate_controller(workers=...)`; training in one).",
        "",
        "| quantity | seconds |",
        "| --- | ---: |",
        *[f"| evaluation, {k}, {args.trials} trials | {v:.1f} |" for k, v in per.items()],
        f"| **evaluation, {len(per)} x {args.trials} trials** (target <= 30 s) | **{p1['eval_seconds']:.1f}** |",
        f"| the whole comparison incl. fitting and training | {wall:.1f} |",
        f"| GPRIL evaluation with scikit-learn's predict per cycle (reference, same run) | {ref_s:.1f} |",
        "",
        f"GPRIL with the kernel-weight product vs with scikit-learn's predict, same {args.trials} trials: "
        f"{ref_s / per['GPRIL']:.1f}x faster; largest per-trial difference: "
        + ", ".join(f"{k} {v:.1e}" for k, v in diffs.items())
        + f"; success identical: {same_success}.",
        "",
    ]
    (OUT / "bench_compare.md").write_text("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
