"""ADC with and without the descent deadband on one participant (issue 12, choosing/measuring the deviation).

Usage: ``.venv/bin/python benchmarks/issue12/deadband_eval.py MODEL PSEED LATERAL_VALUES TRIALS OUT.jsonl``.
MODEL: a calibrated force-model folder (estimated path) or ``true`` (true force + sensor noise).
LATERAL_VALUES: comma-separated ``DescentDeadband.lateral_n`` values, N (0 = no deadband, the
paper's controller). ADC is built as ``assembly compare`` builds it (smoke budget; ADC does not
train) and evaluated on ``TRIALS`` seeded trials (``EVAL_SEED_BASE + i``) with
``evaluate_controller``; one JSON line per value appended to OUT.jsonl.
"""

from __future__ import annotations

import json
import sys
import time

import torch

from myocollab.control.deadband import DeadbandController, DescentDeadband
from myocollab.control.evaluation import evaluate_controller, summarise
from myocollab.control.registry import BUDGETS, BuildContext, build_controller
from myocollab.experiments.assembly_compare import prepare_participant
from myocollab.force.streaming import streaming_factory


def outcome_row(res: list, trials: int, t0: float) -> dict:  # type: ignore[type-arg]
    """ADC's outcome over ``trials`` evaluation results (``evaluate_controller``): successes,
    stops (all / by the estimate), timeouts, mean time, error, comfort, smoothness, wall time
    since ``t0`` (``time.perf_counter``). Shared by ``filter_eval.py``."""
    s = summarise(res)
    return {"adc_success": s["n_success"], "trials": trials,
            "stops": s["n_safety_stop"], "estimate_stops": s["n_stop_estimated_force"],
            "timeouts": sum((not r.success) and not r.safety_stop for r in res),
            "time_s": s["time_s"]["mean"], "error_mm": s["error_mm"]["mean"], "comfort": s["comfort"]["mean"],
            "smoothness": s["smoothness"]["mean"], "wall_s": round(time.perf_counter() - t0, 1)}


def main() -> None:
    torch.set_num_threads(1)
    model, pseed, values, trials, out = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), sys.argv[5]
    fsf = None if model == "true" else streaming_factory(model, fs_hz=1000.0)
    setup = prepare_participant(pseed, force_source_factory=fsf)
    ctx = BuildContext(setup.samples, setup.env_factory, BUDGETS["smoke"], 0, None, None, setup.reward)
    adc, _ = build_controller("ADC", ctx)
    for v in (float(x) for x in values.split(",")):
        t0 = time.perf_counter()
        ctl = adc if v == 0 else DeadbandController(adc, DescentDeadband(v))
        res, _ = evaluate_controller("ADC", ctl, setup.env_factory, setup.criteria, trials)
        row = {"model": model, "participant": pseed, "lateral_n": v, **outcome_row(res, trials, t0)}
        print(json.dumps(row), flush=True)
        with open(out, "a") as fh:
            fh.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
