"""Choose the insertion-push probability of the calibration on participants OTHER than the test ones.

Usage: ``.venv/bin/python benchmarks/issue12/select_protocol.py OUT_DIR P_VALUES PARTICIPANTS [TRIALS]``,
e.g. ``runs/i12c/select 0,0.5 4,5,6 30``. For each participant and each insertion-push probability
P (0 = the issue-12 ``workstation`` protocol): a 600 s calibration (session 1, AGA-TGNN seed 0,
``calibrate_participant``), the insertion-push coverage and biases of ``hole_push.py``, then ADC
(smoke budget, as ``assembly compare``) on ``TRIALS`` seeded evaluation trials of the estimated
path. Results appended to ``OUT_DIR/select.jsonl`` (one line per participant and P).
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hole_push import insertion_stats  # noqa: E402

from myocollab.control.evaluation import evaluate_controller, summarise  # noqa: E402
from myocollab.control.registry import BUDGETS, BuildContext, build_controller  # noqa: E402
from myocollab.experiments import calibration  # noqa: E402
from myocollab.experiments.assembly_compare import prepare_participant  # noqa: E402
from myocollab.force.streaming import streaming_factory  # noqa: E402


def main() -> None:
    torch.set_num_threads(1)
    out = Path(sys.argv[1])
    ps = [float(v) for v in sys.argv[2].split(",")]
    seeds = [int(v) for v in sys.argv[3].split(",")]
    trials = int(sys.argv[4]) if len(sys.argv) > 4 else 30
    out.mkdir(parents=True, exist_ok=True)
    for pseed in seeds:
        for p in ps:
            t0 = time.perf_counter()
            calibration.INSERTION_PUSH_P = p
            proto = "workstation" if p == 0 else "workstation-insertion"
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cal = calibration.calibrate_participant(pseed, out / f"p{pseed}_ins{p:g}", protocol=proto)
            stats = insertion_stats(pseed, str(out / f"p{pseed}_ins{p:g}" / "calibration.npz"), str(cal.model_dir))
            setup = prepare_participant(pseed, force_source_factory=streaming_factory(cal.model_dir, fs_hz=1000.0))
            ctx = BuildContext(setup.samples, setup.env_factory, BUDGETS["smoke"], 0, None, None, setup.reward)
            ctl, _ = build_controller("ADC", ctx)
            res, _ = evaluate_controller("ADC", ctl, setup.env_factory, setup.criteria, trials)
            s = summarise(res)
            row = {"participant": pseed, "insertion_push_p": p, "adc_success": s["n_success"], "trials": s["n_trials"],
                   "stops": s["n_safety_stop"], "estimate_stops": s["n_stop_estimated_force"],
                   "reasons": [r.safety_reason for r in res if r.safety_reason],
                   "coverage_outside": cal.coverage["angles"]["outside_any"],
                   "epochs": cal.fit_info.get("epochs_run"), "best_epoch": cal.fit_info.get("best_epoch"),
                   "hole": stats, "wall_s": round(time.perf_counter() - t0, 1)}
            print(json.dumps(row), flush=True)
            with open(out / "select.jsonl", "a") as fh:
                fh.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
