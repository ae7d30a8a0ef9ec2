"""Whether to use ``aga-tgnn-residual`` on the held-out session: chosen on participant 4 (issue 12).

Usage: ``OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/issue12/residual_choose.py [DIR] [REF_S] [OUT]``
(default ``runs/i12rr/light_p4``, 24 s, ``runs/i12r/residual_choose_p4.json``): trains
``aga-tgnn-residual`` (seeds 0, 1, 2, every setting its default: the shared budget, ridge's
penalty grid) on ``DIR/ref_ws_s1_600s.npz`` and scores it on ``DIR/ref_ws_s2_120s.npz`` and
``ref_ws_s3_120s.npz``, re-referenced on their first REF_S s and scored after them, exactly as
``aug_choose.py`` scored AGA-TGNN and ridge there (its ``score``); ridge once beside it.

Criterion, fixed before the run: the mean absolute error over the 3 axes and both sessions
(re-referenced), mean over the 3 seeds, against AGA-TGNN's 2.75 N of ``DIR/aug_choose.json``
(setting "off", 3 seeds). Nothing else is chosen here (no setting of the model is tuned).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from aug_choose import score  # benchmarks/issue12 is on sys.path when a script runs

from myocollab.atomic import write_json_atomic
from myocollab.data.io import read_any
from myocollab.force import make_estimator


def main() -> None:
    d = sys.argv[1] if len(sys.argv) > 1 else "runs/i12rr/light_p4"
    ref_s = float(sys.argv[2]) if len(sys.argv) > 2 else 24.0
    out = Path(sys.argv[3] if len(sys.argv) > 3 else "runs/i12r/residual_choose_p4.json")
    torch.set_num_threads(1)
    train = read_any(f"{d}/ref_ws_s1_600s.npz", "auto", None)
    tests = {s: read_any(f"{d}/ref_ws_{s}_120s.npz", "auto", None) for s in ("s2", "s3")}
    rows: list[dict[str, Any]] = []
    for name, seeds in (("ridge", (0,)), ("aga-tgnn-residual", (0, 1, 2))):
        for seed in seeds:
            t0 = time.perf_counter()
            est = make_estimator(name, seed=seed).fit([train])
            est.fit_session_reference(train, ref_s)
            row = {"model": name, "seed": seed, **score(est, tests, ref_s), "seconds": round(time.perf_counter() - t0, 1),
                   "best_epoch": est.fit_info_.get("best_epoch"), "ridge_alpha": est.fit_info_.get("ridge_alpha",
                                                                                                  est.fit_info_.get("alpha"))}
            print(json.dumps(row), flush=True)
            rows.append(row)
    res = [r["criterion"] for r in rows if r["model"] == "aga-tgnn-residual"]
    doc = {"data": d, "reference_s": ref_s, "rows": rows,
           "residual_criterion": {"per_seed": res, "mean": float(np.mean(res)), "std": float(np.std(res))}}
    write_json_atomic(out, doc, sort_keys=False, default=None)  # the same text as json.dumps(doc, indent=2)
    print("aga-tgnn-residual criterion", doc["residual_criterion"])


if __name__ == "__main__":
    main()
