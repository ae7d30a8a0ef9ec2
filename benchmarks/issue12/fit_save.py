"""Fit one force model on a recording with given hyperparameters and save it (issue-12 probes).

Usage: ``.venv/bin/python benchmarks/issue12/fit_save.py TRAIN.npz MODEL '{"seed": 0}' OUT_DIR``.
The same as ``myocollab force train --data TRAIN.npz --model MODEL --out OUT_DIR`` with the
hyperparameters given as JSON (e.g. a patience the CLI has no flag for).
"""

from __future__ import annotations

import json
import sys
import time

import torch

from myocollab.data.io import read_recording
from myocollab.force import make_estimator


def main() -> None:
    torch.set_num_threads(1)
    train, name, hp, out = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), sys.argv[4]
    t = time.time()
    est = make_estimator(name, **hp).fit([read_recording(train)])
    h = est.fit_info_.get("history") or []
    print(name, hp, "fit", round(time.time() - t, 1), "s, epochs", len(h), "best", est.fit_info_.get("best_epoch"), flush=True)
    print(est.save(out))


if __name__ == "__main__":
    main()
