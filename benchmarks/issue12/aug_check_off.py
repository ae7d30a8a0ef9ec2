"""Check that the un-augmented AGA-TGNN training still gives the re-reference run's model (issue 12).

Usage: ``OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/issue12/aug_check_off.py RUN_DIR TRAIN TEST [REF_S]``
(e.g. ``runs/i12rr/cmp_p1 runs/i12rr/light_p1/ref_ws_s1_600s.npz runs/i12rr/light_p1/ref_ws_s2_120s.npz 24``):
fits AGA-TGNN with seed 0 and the default hyperparameters (``augment_gain`` = ``augment_angle_deg`` = 0)
on TRAIN and prints the largest difference of its re-referenced TEST predictions from
``RUN_DIR/predictions_aga-tgnn.npz`` (written by an older commit's ``force compare``) and of its weights
from ``RUN_DIR/models/aga-tgnn``.
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from myocollab.data.io import read_any
from myocollab.force import load_model, make_estimator


def main() -> None:
    run, train_p, test_p = sys.argv[1:4]
    ref_s = float(sys.argv[4]) if len(sys.argv) > 4 else 24.0
    torch.set_num_threads(1)
    train, test = read_any(train_p, "auto", None), read_any(test_p, "auto", None)
    est = make_estimator("aga-tgnn", seed=0)
    est.fit([train])
    est.fit_session_reference(train, ref_s)
    pred = est.predict(test, rereference_s=ref_s).force
    saved = np.load(f"{run}/predictions_aga-tgnn.npz")["force_pred"]
    old = load_model(f"{run}/models/aga-tgnn")
    new_sd, old_sd = est.net_.state_dict(), old.net_.state_dict()  # type: ignore[attr-defined]
    wdiff = max(float((new_sd[k] - old_sd[k]).abs().max()) for k in new_sd)
    print(f"best epoch {est.fit_info_['best_epoch']}; max |prediction diff| {float(np.max(np.abs(pred - saved))):.3g} N; "
          f"max |weight diff| {wdiff:.3g}")


if __name__ == "__main__":
    main()
