"""Choose the session-shift augmentation strength on a participant other than the test one (issue 12).

Usage: ``OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/issue12/aug_choose.py [DIR] [REF_S]``
(default ``runs/i12rr/light_p4``, 24 s): trains AGA-TGNN (seed 0, the shared default budget) on
``DIR/ref_ws_s1_600s.npz`` (session 1 with the reference block in front) once per setting and
scores it on ``DIR/ref_ws_s2_120s.npz`` and ``ref_ws_s3_120s.npz`` (two later sessions),
re-referenced on their first REF_S s and scored after them, as ``force compare --rereference-s``
does; ridge (deterministic, not augmented) once beside it. Recordings: ``make_reref_data.py 4``
then ``reference_block.py`` per session.

Phase 1: ``augment_gain`` in (0, 0.1, 0.2, 0.3) without angle offsets; phase 2: the best gain with
``augment_angle_deg`` in (2, 4). Criterion, fixed before the run: the lowest AGA-TGNN mean
absolute error averaged over the 3 axes and both sessions (re-referenced). Writes
``DIR/aug_choose.json``.

``aug_choose.py DIR REF_S confirm``: seeds 1 and 2 of the three settings with the lowest
criterion in ``DIR/aug_choose.json`` (seed 0 already there), so the choice does not rest on one
seed; adds ``confirm`` (per setting: criterion per seed, mean and std) to the file and prints the
setting with the lowest mean.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

import numpy as np
import torch

from myocollab.data.io import read_any
from myocollab.force import make_estimator
from myocollab.force.metrics import axis_labels, axis_metrics


def score(est: Any, tests: dict[str, Any], ref_s: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, rec in tests.items():
        mi = est.normalised_inputs(rec, need_force=True)[0]
        keep = mi.t >= mi.t[0] + ref_s
        labels = axis_labels(est.spec_.force_names)
        for how, pred in (("reref", est.predict(rec, rereference_s=ref_s)), ("noreref", est.predict(rec))):
            m = axis_metrics(mi.force[keep], pred.force[keep], labels)
            out[f"{name}_{how}"] = [round(float(m[a]["mean_error"]), 4) for a in labels]
    out["criterion"] = round(float(np.mean([out[f"{n}_reref"] for n in tests])), 4)
    return out


def main() -> None:
    d = sys.argv[1] if len(sys.argv) > 1 else "runs/i12rr/light_p4"
    ref_s = float(sys.argv[2]) if len(sys.argv) > 2 else 24.0
    torch.set_num_threads(1)
    train = read_any(f"{d}/ref_ws_s1_600s.npz", "auto", None)
    tests = {s: read_any(f"{d}/ref_ws_{s}_120s.npz", "auto", None) for s in ("s2", "s3")}
    rows: list[dict[str, Any]] = []

    def run(name: str, seed: int = 0, **hp: Any) -> dict[str, Any]:
        t0 = time.perf_counter()
        est = make_estimator(name, seed=seed, **hp)
        est.fit([train])
        est.fit_session_reference(train, ref_s)
        row = {"model": name, "seed": seed, "params": hp, **score(est, tests, ref_s), "seconds": round(time.perf_counter() - t0, 1),
               "best_epoch": est.fit_info_.get("best_epoch")}
        print(json.dumps(row), flush=True)
        rows.append(row)
        return row

    if len(sys.argv) > 3 and sys.argv[3] == "confirm":
        with open(f"{d}/aug_choose.json") as fh:
            doc = json.load(fh)
        aga = sorted((r for r in doc["rows"] if r["model"] == "aga-tgnn"), key=lambda r: r["criterion"])[:3]
        confirm = []
        for r0 in aga:
            crit = [r0["criterion"]] + [run("aga-tgnn", seed=s, **r0["params"])["criterion"] for s in (1, 2)]
            confirm.append({"params": r0["params"], "criterion_per_seed": crit, "mean": float(np.mean(crit)),
                            "std": float(np.std(crit))})
            print(json.dumps(confirm[-1]), flush=True)
        doc["confirm"] = {"rows": confirm, "seed_rows": rows,
                          "chosen": min(confirm, key=lambda c: c["mean"])["params"]}
        with open(f"{d}/aug_choose.json", "w") as fh:
            json.dump(doc, fh, indent=2)
        print("chosen over 3 seeds", doc["confirm"]["chosen"])
        return
    run("ridge")
    phase1 = [run("aga-tgnn", augment_gain=g) for g in (0.0, 0.1, 0.2, 0.3)]
    best = min(phase1, key=lambda r: r["criterion"])
    g = float(best["params"]["augment_gain"])
    phase2 = [run("aga-tgnn", augment_gain=g, augment_angle_deg=a) for a in (2.0, 4.0)]
    chosen = min([best, *phase2], key=lambda r: r["criterion"])
    doc = {"data": d, "reference_s": ref_s, "rows": rows, "chosen": chosen["params"]}
    with open(f"{d}/aug_choose.json", "w") as fh:
        json.dump(doc, fh, indent=2)
    print("chosen", chosen["params"], chosen["criterion"])


if __name__ == "__main__":
    main()
