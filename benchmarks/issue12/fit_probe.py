"""One-seed probe: fit one force model with given hyperparameters, report fit cost and errors.

Usage: ``.venv/bin/python benchmarks/issue12/fit_probe.py DATA_DIR 'aga-tgnn:{"batch_size": 64}' ...``
(DATA_DIR from ``make_data.py``). Prints fit time, epochs, best validation MSE, mean absolute error
per axis on the held-out session and on the task trials (warm-up excluded).
"""

from __future__ import annotations

import glob
import json
import sys
import time

import numpy as np
import torch

from myocollab.data.io import read_recording
from myocollab.data.recording import Recording
from myocollab.force import make_estimator
from myocollab.force.base import ForceEstimator
from myocollab.force.metrics import axis_metrics


def mae(est: ForceEstimator, recs: list[Recording], skip_s: float = 0.0) -> list[float]:
    truth, pred = [], []
    for r in recs:
        mi = est.normalised_inputs(r, need_force=True)[0]
        assert mi.force is not None
        keep = mi.t >= skip_s
        truth.append(mi.force[keep])
        pred.append(est.predict(r).force[keep])
    m = axis_metrics(np.concatenate(truth), np.concatenate(pred), ("x", "y", "z"))
    return [round(m[a]["mean_error"], 2) for a in "xyz"]


def main() -> None:
    torch.set_num_threads(1)
    d = sys.argv[1]
    train, held = read_recording(f"{d}/ws_s1_600s.npz"), read_recording(f"{d}/ws_s2_120s.npz")
    trials = [read_recording(f) for f in sorted(glob.glob(f"{d}/task_trial_*.npz"))]
    for spec in sys.argv[2:]:
        name, hp = spec.split(":", 1)
        t = time.time()
        est = make_estimator(name, seed=0, **json.loads(hp)).fit([train])
        h = est.fit_info_.get("history") or []  # FOS / ridge: no epochs
        best = round(min(x["val_mse"] for x in h), 4) if h else None
        print(name, hp, "fit", round(time.time() - t, 1), "epochs", len(h), "best val MSE",
              best, "held-out", mae(est, [held]), "task", mae(est, trials, 2.0),
              flush=True)


if __name__ == "__main__":
    main()
