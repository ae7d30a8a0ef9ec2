"""Choose the session re-reference statistic on participant 4 (never on the test participant 1).

Usage: ``.venv/bin/python benchmarks/issue12/choose_reref.py [DIR]`` (default ``runs/i12rr/light_p4``,
written by ``make_reref_data.py`` and ``reference_block.py``). Writes ``DIR/choose_reref.json`` and
prints:

1. gain recovery on the random protocol alone (no reference movement): for each candidate
   (percentile p, calibration statistic over the training split or over the first S s of session
   1, reference length S, plain ratio or floor-subtracted), the error of the estimated per-channel
   gain against the simulator's true gain ratio (session k / session 1), as the mean over channels
   and sessions 2, 3 of |log(g_est / g_true)| (0.01 = 1 %), beside no correction;
2. the same on the 24 s standard reference movement (``ref_ws_*.npz``) for each percentile;
3. a downstream check with ridge (deterministic, seconds to fit) on the reference-block
   recordings: trained on session 1, scored on sessions 2 and 3 after their first 24 s, without
   and with re-referencing, for each percentile.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from myocollab.config import FeatureConfig
from myocollab.data.io import read_recording
from myocollab.data.splits import chronological_split
from myocollab.force import make_estimator
from myocollab.force.metrics import axis_labels, axis_metrics
from myocollab.force.pipeline import InputSpec, model_rate_inputs

PERCENTILES = (50.0, 75.0, 90.0, 95.0, 99.0)
REFERENCE_S = (10.0, 20.0, 30.0, 60.0)
#: Length of the standard reference movement (benchmarks/issue12/reference_block.py).
REF_S = 24.0


def main() -> None:
    d = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/i12rr/light_p4")
    recs = {k: read_recording(d / f"ws_s{k}_{s}s.npz") for k, s in ((1, 600), (2, 120), (3, 120))}
    true = json.loads((d / "true_gains.json").read_text())
    spec = InputSpec.from_recording(recs[1], FeatureConfig(), True)
    mi = {k: model_rate_inputs(r, spec) for k, r in recs.items()}
    m1 = mi[1].t.shape[0]
    tr, _, _ = chronological_split(m1, (0.85, 0.15, 0.0), 0)
    cal_train = mi[1].features[tr]
    rows = []
    for p in PERCENTILES:
        for s in REFERENCE_S:
            for source in ("train", "matched"):
                for kind in ("ratio", "floor"):
                    cal = cal_train if source == "train" else mi[1].features[mi[1].t < mi[1].t[0] + s]
                    errs = []
                    for k in (2, 3):
                        new = mi[k].features[mi[k].t < mi[k].t[0] + s]
                        if kind == "ratio":
                            g = np.percentile(new, p, axis=0) / np.percentile(cal, p, axis=0)
                        else:  # floor-subtracted: (P_p - P_5) ratio
                            g = (np.percentile(new, p, axis=0) - np.percentile(new, 5, axis=0)) / (
                                np.percentile(cal, p, axis=0) - np.percentile(cal, 5, axis=0))
                        gt = np.asarray(true[f"s{k}"]) / np.asarray(true["s1"])
                        errs.append(np.abs(np.log(g / gt)))
                    e = np.concatenate(errs)
                    rows.append({"percentile": p, "reference_s": s, "calibration": source, "kind": kind,
                                 "mean_abs_log_err": float(e.mean()), "max_abs_log_err": float(e.max())})
    rows.sort(key=lambda r: r["mean_abs_log_err"])
    print("gain recovery (mean |log(g_est/g_true)| over 6 channels x sessions 2, 3), best first")
    for r in rows[:20]:
        print(f"  p={r['percentile']:5.1f} S={r['reference_s']:4.0f} cal={r['calibration']:7s} {r['kind']:5s} "
              f"mean {r['mean_abs_log_err']:.4f} max {r['max_abs_log_err']:.4f}")
    ratio_train = [r for r in rows if r["kind"] == "ratio" and r["calibration"] == "train"]
    print("ratio / training-split statistic, all (p, S):")
    for r in sorted(ratio_train, key=lambda r: (r["percentile"], r["reference_s"])):
        print(f"  p={r['percentile']:5.1f} S={r['reference_s']:4.0f} mean {r['mean_abs_log_err']:.4f} "
              f"max {r['max_abs_log_err']:.4f}")
    gt_all = {k: (np.asarray(true[f"s{k}"]) / np.asarray(true["s1"])).round(3).tolist() for k in (2, 3)}
    none = float(np.mean([np.abs(np.log(gt_all[k])) for k in (2, 3)]))
    print("true gain ratios:", gt_all, f"; no correction: mean |log g| {none:.4f}")
    # the standard reference movement (the first REF_S s of ref_ws_*.npz)
    refs = {k: read_recording(d / f"ref_ws_s{k}_{s}s.npz") for k, s in ((1, 600), (2, 120), (3, 120))}
    rmi = {k: model_rate_inputs(r, spec) for k, r in refs.items()}
    block = []
    print(f"gain recovery on the {REF_S:g} s reference movement:")
    for p in PERCENTILES + (100.0,):
        cal = np.percentile(rmi[1].features[rmi[1].t < rmi[1].t[0] + REF_S], p, axis=0)
        errs = []
        for k in (2, 3):
            g = np.percentile(rmi[k].features[rmi[k].t < rmi[k].t[0] + REF_S], p, axis=0) / cal
            errs.append(np.abs(np.log(g / (np.asarray(true[f"s{k}"]) / np.asarray(true["s1"])))))
        e = np.concatenate(errs)
        block.append({"percentile": p, "mean_abs_log_err": float(e.mean()), "max_abs_log_err": float(e.max())})
        print(f"  p={p:5.1f} mean {e.mean():.4f} max {e.max():.4f}")
    # downstream check with ridge on the reference-block recordings
    down = []
    est = make_estimator("ridge", seed=0)
    est.fit([refs[1]])
    for p in (None, *PERCENTILES):
        if p is not None:
            est.fit_session_reference(refs[1], REF_S, percentile=p)
        for k in (2, 3):
            rr = 0.0 if p is None else REF_S
            pred = est.predict(refs[k], rereference_s=rr)
            truth = est.normalised_inputs(refs[k], need_force=True)[0].force
            keep = pred.t >= pred.t[0] + REF_S
            met = axis_metrics(truth[keep], pred.force[keep], axis_labels(est.spec_.force_names))
            down.append({"percentile": p, "session": k, "rereference_s": rr,
                         "mean_error": {a: v["mean_error"] for a, v in met.items()}})
            print(f"  ridge p={p} session {k} rereference {rr:g}: "
                  + " ".join(f"{a} {v['mean_error']:.2f}" for a, v in met.items()))
    (d / "choose_reref.json").write_text(json.dumps({"gain_recovery_random_protocol": rows,
                                                     "no_correction_mean_abs_log": none,
                                                     "gain_recovery_reference_block": block,
                                                     "true_gain_ratio": gt_all, "ridge": down}, indent=2))


if __name__ == "__main__":
    main()
