"""Task-trial error and small-force bias of saved force models (issue 12, Table 5 diagnosis).

Usage: ``.venv/bin/python benchmarks/issue12/task_bias.py MODEL TRIAL_DIR [MODEL TRIAL_DIR ...]``.
Per model: the pooled mean absolute error per axis on the recorded trials ``TRIAL_DIR/*trial_0*.npz``
after the 2 s warm-up (as ``force compare --task-trials --skip-s 2``), and the mean error
(estimate - true, N) over the samples where the true force is below 5 N.
"""

from __future__ import annotations

import glob
import sys

import numpy as np
import torch

from myocollab.data.io import read_recording
from myocollab.force import load_model
from myocollab.force.metrics import axis_metrics

WARMUP_S = 2.0
SMALL_N = 5.0


def main() -> None:
    torch.set_num_threads(1)
    for model, d in zip(sys.argv[1::2], sys.argv[2::2], strict=True):
        est = load_model(model)
        truth, pred = [], []
        for f in sorted(glob.glob(f"{d}/*trial_0*.npz")):
            rec = read_recording(f)
            mi = est.normalised_inputs(rec, need_force=True)[0]
            assert mi.force is not None
            keep = mi.t >= WARMUP_S
            truth.append(mi.force[keep])
            pred.append(est.predict(rec).force[keep])
        y, p = np.concatenate(truth), np.concatenate(pred)
        m = axis_metrics(y, p, ("x", "y", "z"))
        small = np.linalg.norm(y, axis=1) < SMALL_N
        print(f"{model}: {len(truth)} trials, MAE {[round(m[a]['mean_error'], 2) for a in 'xyz']} N, "
              f"bias where |F| < {SMALL_N:g} N {(p - y)[small].mean(0).round(2).tolist()} N (n={int(small.sum())})")


if __name__ == "__main__":
    main()
