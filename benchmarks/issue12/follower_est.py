"""The reference follower on the estimated and the true-force path (the 30 trials of assembly compare).

Usage: ``.venv/bin/python benchmarks/issue12/follower_est.py MODEL ARM TRIALS OUT.json``. Uses
``prepare_participant``, ``evaluate_controller`` and ``summarise`` as ``assembly compare`` does,
with ``HumanFollower()`` as controller (participant 1).
"""

from __future__ import annotations

import json
import sys

import torch

from myocollab.control.evaluation import evaluate_controller, summarise
from myocollab.experiments.assembly_compare import prepare_participant
from myocollab.force.streaming import streaming_factory
from myocollab.sim.assembly.follower import HumanFollower


def main() -> None:
    torch.set_num_threads(1)
    model, arm, trials, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    rows = {}
    for path in ("estimated", "true"):
        fsf = streaming_factory(model, fs_hz=1000.0) if path == "estimated" else None
        setup = prepare_participant(1, force_source_factory=fsf, arm=arm)
        res, _ = evaluate_controller("follower", HumanFollower(), setup.env_factory, setup.criteria, trials)
        s = summarise(res)
        rows[path] = {"summary": s, "reasons": [r.safety_reason for r in res]}
        print(path, s["n_success"], "/", s["n_trials"], "stops", s["n_safety_stop"], "estimate stops",
              s["n_stop_estimated_force"], "time", s["time_s"]["mean"], "error", s["error_mm"]["mean"],
              "comfort", s["comfort"]["mean"], flush=True)
    with open(out, "w") as fh:
        json.dump(rows, fh, indent=1, default=str)


if __name__ == "__main__":
    main()
