"""Six vs eight electrodes on the same myoArm recordings (issue 12: is the x force poorly observed?).

Usage::

    .venv/bin/python benchmarks/issue12/electrodes_offline.py CALIB.npz OUT.json TRIAL.npz [TRIAL.npz ...] \
        [--models ridge,fos,aga-tgnn] [--seeds 0] [--skip-s 2] [--save DIR]

``CALIB.npz`` and the ``TRIAL`` recordings come from a ``"myoarm+bra+trilat"`` participant (eight
electrodes: the paper's six, then ``brachialis`` and ``triceps_lateral``). For each model and seed the
script fits the estimator twice on the calibration session, once on all eight channels and once on
the paper's six (the same recording with the two extra channels dropped, ``Recording.drop_emg``: the
same signals, noise and session, so the only difference is the two electrodes), with the same
hyperparameters (each estimator's defaults; nothing is chosen here), and scores both on the task
trials (errors pooled over the trials, the first ``--skip-s`` seconds of each left out, as ``force
compare --task-trials`` does) and on the validation tail of the calibration session. Writes OUT.json and
prints a Markdown table; with ``--save DIR`` the fitted models go to ``DIR/<model>_s<seed>_<6|8>ch``
(``est.save``), e.g. for ``electrodes_loop.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from myocollab.atomic import write_json_atomic
from myocollab.data.io import read_recording
from myocollab.experiments.force_compare import _pooled_metrics
from myocollab.force import make_estimator

EXTRA = ("brachialis", "triceps_lateral")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("calib", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("trials", type=Path, nargs="+")
    ap.add_argument("--models", default="ridge,fos,aga-tgnn")
    ap.add_argument("--seeds", default="0", help="seeds of the neural models (comma-separated)")
    ap.add_argument("--skip-s", type=float, default=2.0)
    ap.add_argument("--save", type=Path, default=None, help="save the fitted models under this folder")
    a = ap.parse_args()
    torch.set_num_threads(1)
    calib8 = read_recording(a.calib)
    if tuple(calib8.emg_names[-2:]) != EXTRA:
        raise SystemExit(f"{a.calib}: expected the eight-electrode channels ending in {EXTRA}, got {calib8.emg_names}")
    trials8 = [read_recording(p) for p in a.trials]
    sets = {
        "paper's 6": (calib8.drop_emg(EXTRA), [t.drop_emg(EXTRA) for t in trials8]),
        "8 (+BRA, TRIlat)": (calib8, trials8),
    }
    ntr = int(0.85 * len(calib8.t))
    rows: list[dict[str, Any]] = []
    for model in a.models.split(","):
        seeds = [int(s) for s in a.seeds.split(",")] if model not in ("ridge", "fos") else [0]
        for seed in seeds:
            for set_name, (calib, trials) in sets.items():
                t0 = time.time()
                est = make_estimator(model, seed=seed).fit([calib])
                fit_s = time.time() - t0
                if a.save is not None:
                    est.save(a.save / f"{model}_s{seed}_{len(calib.emg_names)}ch")
                task = _pooled_metrics(est, trials, a.skip_s)
                # validation tail of the calibration session (the chronological last 15 %, as the fit's)
                mi = est.normalised_inputs(calib, need_force=True)[0]
                err = est.predict(calib).force - mi.force
                n_fit = int(0.85 * len(mi.t))
                row = {
                    "model": model, "seed": seed, "electrodes": set_name, "n_channels": len(calib.emg_names),
                    "fit_s": round(fit_s, 1),
                    "task_mae_n": [round(task[k]["mean_error"], 3) for k in task],
                    "task_r2": [round(task[k]["r2"], 3) for k in task],
                    "calib_val_mae_n": np.abs(err[n_fit:]).mean(axis=0).round(3).tolist(),
                }
                rows.append(row)
                print(json.dumps(row), flush=True)
    doc = {"command": " ".join(sys.argv), "calibration": str(a.calib), "calibration_samples": len(calib8.t),
           "calibration_fit_part": ntr, "trials": [str(p) for p in a.trials], "skip_s": a.skip_s, "rows": rows}
    write_json_atomic(a.out, doc, sort_keys=False, default=None)  # the same text as json.dumps(doc, indent=2)
    print("\n| model | seed | electrodes | task-trial MAE x, y, z (N) | task-trial R² x, y, z | calibration validation MAE x, y, z (N) | fit, s |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['model']} | {r['seed']} | {r['electrodes']} | {r['task_mae_n']} | {r['task_r2']} | "
              f"{r['calib_val_mae_n']} | {r['fit_s']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
