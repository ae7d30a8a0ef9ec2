"""Calibration plus rehearsal trials: record task trials on the calibration session, fit AGA-TGNN seeds on both (issue 12).

Usage: ``.venv/bin/python benchmarks/issue12/rehearsal_fit.py CALIBRATION.npz PSEED N_TRIALS SEEDS OUT_DIR``.

``N_TRIALS`` assembly trials of the reference follower on the true-force path (the force sensor a
calibration needs anyway is on) are recorded with ``record_task_trials(PSEED, N_TRIALS,
seed_base=REHEARSAL_SEED_BASE)`` (seeds disjoint from the evaluation trials, 1 000 000 + i, and the
offline task-trial test set, 2 000 000 + i), in the calibration recording's session, concatenated
(``record_rehearsal``, the function ``calibrate_participant`` uses) and written to
``OUT_DIR/rehearsal.npz``; then AGA-TGNN (default hyperparameters) is trained with each of
``SEEDS`` (comma-separated) on ``[calibration, rehearsal]`` and saved to ``OUT_DIR/seed{s}``, as
``calibrate_participant(..., rehearsal_trials=N)`` does for seed 0. One JSON line per training.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import torch

from myocollab.data.io import read_recording, write_recording
from myocollab.experiments.calibration import CALIBRATION_SESSION, record_rehearsal
from myocollab.force import make_estimator
from myocollab.force.base import spec_rig


def main() -> None:
    torch.set_num_threads(1)
    calib, pseed, n, seeds, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], Path(sys.argv[5])
    rec = read_recording(Path(calib))  # before anything is written
    t = time.time()
    reh, trials = record_rehearsal(pseed, n, arm=str(rec.meta.get("arm", "light")),
                                   session=int(rec.meta.get("seeds", {}).get("session", CALIBRATION_SESSION)))
    write_recording(reh, out / "rehearsal.npz")
    ok = sum(bool(r.meta["trial"]["success"]) for r in trials)
    print(json.dumps({"participant": pseed, "rehearsal_trials": n, "assembled": ok, "rehearsal_s": reh.duration_s,
                      "record_wall_s": round(time.time() - t, 1)}), flush=True)
    for s in (int(x) for x in seeds.split(",")):
        est = make_estimator("aga-tgnn", seed=s)
        t = time.time()
        est.fit([rec, reh])
        h = est.fit_info_.get("history") or []
        path = est.save(out / f"seed{s}", rig=spec_rig(est, rec.rig))
        print(json.dumps({"participant": pseed, "seed": s, "fit_s": round(time.time() - t, 1), "epochs": len(h),
                          "best_epoch": est.fit_info_.get("best_epoch"), "model": str(path)}), flush=True)


if __name__ == "__main__":
    main()
