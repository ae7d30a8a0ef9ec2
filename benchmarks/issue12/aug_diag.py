"""Where AGA-TGNN's held-out-session error exceeds ridge's, per axis (issue 12, diagnosis).

Usage: ``.venv/bin/python benchmarks/issue12/aug_diag.py RUN_DIR TRAIN TEST [REF_S] [PARTICIPANT]``, e.g.
``aug_diag.py runs/i12rr/cmp_p1 runs/i12rr/light_p1/ref_ws_s1_600s.npz runs/i12rr/light_p1/ref_ws_s2_120s.npz 24 1``.

Reads the seed-0 models a ``force compare --rereference-s S`` run saved (``RUN_DIR/models/{aga-tgnn,ridge}``)
and prints, per axis, for (a) the held-out session re-referenced and scored after its first S s,
(b) the same without re-reference, (c) the calibration's validation tail (the chronological last
15 %, used for early stopping), (d) the calibration's training part, and (e) the held-out session
re-referenced with the simulator's *true* electrode gains and angle-sensor offsets (oracle, read
only to see what is left when the session shift is removed):

* MAE, bias (mean of pred - true), gain (OLS slope of pred on true) and the MAE left after the
  best affine correction of the prediction (noise-like part);
* MAE by |true force| quartile, by time (S s .. end in 4 blocks) and by each angle's tertile.

Nothing is fitted here. Output as JSON to stdout's last line as well (``--json PATH`` not needed).
"""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np

from myocollab.data.io import read_any
from myocollab.force import load_model
from myocollab.signals.rereference import SessionReference


def stats(true: np.ndarray, pred: np.ndarray) -> dict[str, Any]:
    e = pred - true
    out: dict[str, Any] = {"mae": np.abs(e).mean(0), "bias": e.mean(0)}
    slope, resid = [], []
    for k in range(true.shape[1]):
        a = np.column_stack([np.ones(true.shape[0]), true[:, k]])
        c = np.linalg.lstsq(a, pred[:, k], rcond=None)[0]
        slope.append(c[1])
        # best affine correction of the prediction onto the truth: true ~ u + v pred
        b = np.column_stack([np.ones(true.shape[0]), pred[:, k]])
        d = np.linalg.lstsq(b, true[:, k], rcond=None)[0]
        resid.append(np.abs(b @ d - true[:, k]).mean())
    out["slope"] = np.array(slope)
    out["mae_after_affine"] = np.array(resid)
    out["mae_after_bias"] = np.abs(e - e.mean(0)).mean(0)
    out["corr"] = np.array([np.corrcoef(true[:, k], pred[:, k])[0, 1] for k in range(true.shape[1])])
    return out


def binned(err: np.ndarray, key: np.ndarray, edges: np.ndarray) -> list[float]:
    idx = np.clip(np.searchsorted(edges, key, side="right") - 1, 0, len(edges) - 2)
    return [float(err[idx == i].mean()) if np.any(idx == i) else float("nan") for i in range(len(edges) - 1)]


def report(name: str, t: np.ndarray, ang: np.ndarray, true: np.ndarray, preds: dict[str, np.ndarray],
           angle_names: tuple[str, ...], doc: dict[str, Any]) -> None:
    print(f"\n=== {name}: {true.shape[0]} steps ===")
    d: dict[str, Any] = {}
    for m, p in preds.items():
        s = stats(true, p)
        d[m] = {k: [round(float(v), 3) for v in vals] for k, vals in s.items()}
        print(f"{m:9s} " + "  ".join(f"{k} {np.round(v, 2).tolist()}" for k, v in s.items()))
    for k, ax in enumerate("xyz"):
        ft = np.abs(true[:, k])
        q = np.quantile(ft, [0, 0.25, 0.5, 0.75, 1.0])
        tq = np.linspace(t[0], t[-1] + 1e-9, 5)
        rows = {}
        for m, p in preds.items():
            err = np.abs(p[:, k] - true[:, k])
            sgn = p[:, k] - true[:, k]
            rows[m] = {"by_|F|_quartile": binned(err, ft, q), "bias_by_|F|_quartile": binned(sgn, ft, q),
                       "by_time_block": binned(err, t, tq), "bias_by_time_block": binned(sgn, t, tq)}
            for j, an in enumerate(angle_names):
                e3 = np.quantile(ang[:, j], [0, 1 / 3, 2 / 3, 1.0])
                rows[m][f"by_{an}_tertile"] = binned(err, ang[:, j], e3)
        print(f" axis {ax}: |F| quartile edges {np.round(q, 1).tolist()}")
        for key in rows[next(iter(rows))]:
            print(f"   {key:24s} " + " | ".join(f"{m} {np.round(rows[m][key], 2).tolist()}" for m in rows))
        d[f"axis_{ax}"] = rows
    doc[name] = d


def main() -> None:
    run, train_p, test_p = sys.argv[1:4]
    ref_s = float(sys.argv[4]) if len(sys.argv) > 4 else 24.0
    pseed = int(sys.argv[5]) if len(sys.argv) > 5 else 1
    models = {m: load_model(f"{run}/models/{m}") for m in ("aga-tgnn", "ridge")}
    train, test = read_any(train_p, "auto", None), read_any(test_p, "auto", None)
    doc: dict[str, Any] = {}
    any_est = models["aga-tgnn"]
    mi = any_est.normalised_inputs(test, need_force=True)[0]
    scored = mi.t >= mi.t[0] + ref_s
    for est in models.values():
        if est.session_reference_ is None:
            est.fit_session_reference(train, ref_s)
    saved = np.load(f"{run}/predictions_aga-tgnn.npz")
    rr = {m: est.predict(test, rereference_s=ref_s).force for m, est in models.items()}
    print("reproduces saved predictions: max |diff| N =", float(np.max(np.abs(rr["aga-tgnn"] - saved["force_pred"]))))
    raw = {m: est.predict(test).force for m, est in models.items()}
    assert mi.force is not None
    report("session2_reref", mi.t[scored], mi.angles[scored], mi.force[scored],
           {m: p[scored] for m, p in rr.items()}, any_est.spec_.angle_names, doc)
    report("session2_noreref", mi.t[scored], mi.angles[scored], mi.force[scored],
           {m: p[scored] for m, p in raw.items()}, any_est.spec_.angle_names, doc)
    # calibration: validation tail and training part (same chronological split as training)
    mt = any_est.normalised_inputs(train, need_force=True)[0]
    assert mt.force is not None
    from myocollab.data.splits import chronological_split

    tr, va, _ = chronological_split(mt.t.shape[0], (0.85, 0.15, 0.0), 0)
    preds_val, preds_tr = {}, {}
    for m, est in models.items():  # each part from a zero state over the full recording's features, as in training
        _, e, a = est.normalised_inputs(train)
        preds_val[m] = est.scalers_["force"].inverse(est._predict_normalised(e[va], a[va]))
        preds_tr[m] = est.scalers_["force"].inverse(est._predict_normalised(e[tr], a[tr]))
    # training windows are 2 s from a zero state; prediction runs the whole stretch: same error?
    est = models["aga-tgnn"]
    _, e, a = est.normalised_inputs(train)
    ev, av, w = e[va], a[va], 200
    chunked = np.concatenate([est.scalers_["force"].inverse(est._predict_normalised(ev[s:s + w], av[s:s + w]))
                              for s in range(0, ev.shape[0], w)])
    doc["val_tail_aga_full_vs_2s_chunks"] = [np.abs(preds_val["aga-tgnn"] - mt.force[va]).mean(0).round(3).tolist(),
                                             np.abs(chunked - mt.force[va]).mean(0).round(3).tolist()]
    print("AGA-TGNN validation tail MAE: whole stretch / 2 s chunks from a zero state",
          doc["val_tail_aga_full_vs_2s_chunks"])
    print("force scaler scale (N)", np.round(est.scalers_["force"].affine()[1], 2).tolist())
    # posture coverage: share of unseen samples outside the training part's 1-99 % angle range
    lo, hi = np.percentile(mt.angles[tr], [1, 99], axis=0)
    cov = {}
    for name, angs in (("session1_val_tail", mt.angles[va]), ("session2", mi.angles[scored])):
        out = (angs < lo) | (angs > hi)
        cov[name] = {"per_angle": out.mean(0).round(3).tolist(), "any": float(out.any(1).mean().round(3))}
    doc["outside_training_1_99"] = cov
    # AGA-TGNN and ridge MAE on the samples inside / outside that range
    masks = {"session1_val_tail": ((mt.angles[va] < lo) | (mt.angles[va] > hi)).any(1),
             "session2_reref": ((mi.angles[scored] < lo) | (mi.angles[scored] > hi)).any(1)}
    truths = {"session1_val_tail": mt.force[va], "session2_reref": mi.force[scored]}
    preds_by = {"session1_val_tail": preds_val, "session2_reref": {m: p[scored] for m, p in rr.items()}}
    inout: dict[str, Any] = {}
    for name, outm in masks.items():
        inout[name] = {m: {"inside": np.abs(p[~outm] - truths[name][~outm]).mean(0).round(3).tolist(),
                           "outside": np.abs(p[outm] - truths[name][outm]).mean(0).round(3).tolist(),
                           "slope_inside": stats(truths[name][~outm], p[~outm])["slope"].round(3).tolist(),
                           "slope_outside": stats(truths[name][outm], p[outm])["slope"].round(3).tolist(),
                           "bias_outside": stats(truths[name][outm], p[outm])["bias"].round(3).tolist()}
                       for m, p in preds_by[name].items()}
    doc["mae_inside_outside_training_1_99"] = inout
    print("MAE x/y/z inside / outside the training part's 1-99 % angle range", json.dumps(inout))
    print("share outside the training part's 1-99 % angle range", json.dumps(cov))
    report("session1_val_tail", mt.t[va], mt.angles[va], mt.force[va], preds_val, any_est.spec_.angle_names, doc)
    report("session1_train", mt.t[tr], mt.angles[tr], mt.force[tr], preds_tr, any_est.spec_.angle_names, doc)
    # oracle: true electrode gains and angle offsets of the simulator (read only for the diagnosis)
    try:
        from myocollab.sim.participant import Participant

        p = Participant(pseed, arm=str(train.meta.get("arm", "light")))
        s1, s2 = p.stream(1), p.stream(2)
        ct = np.asarray(s1.arm.crosstalk(), dtype=np.float64)
        g1 = np.linalg.norm(s1.mixing, axis=1) / np.linalg.norm(ct, axis=1)
        g2 = np.linalg.norm(s2.mixing, axis=1) / np.linalg.norm(ct, axis=1)
        dbias = s2.angle_bias_deg - s1.angle_bias_deg
        print("true gain ratio s2/s1", np.round(g2 / g1, 3).tolist(), "angle bias s2-s1 deg", np.round(dbias, 2).tolist(),
              "force bias s2-s1 N", np.round(s2.force_bias_n - s1.force_bias_n, 2).tolist())
        orc: dict[str, np.ndarray] = {}
        orc_a: dict[str, np.ndarray] = {}
        for m, est in models.items():
            mi2 = est.normalised_inputs(test)[0]
            e = est.scalers_["features"].transform(SessionReference.apply(mi2.features, g2 / g1))
            a = est.scalers_["angles"].transform(mi2.angles)
            orc[m] = est.scalers_["force"].inverse(est._predict_normalised(e, a))[scored]
            a2 = est.scalers_["angles"].transform(mi2.angles - dbias[None, : mi2.angles.shape[1]])
            orc_a[m] = est.scalers_["force"].inverse(est._predict_normalised(e, a2))[scored]
        report("session2_oracle_gains", mi.t[scored], mi.angles[scored], mi.force[scored], orc,
               any_est.spec_.angle_names, doc)
        report("session2_oracle_gains_and_angle_offsets", mi.t[scored], mi.angles[scored], mi.force[scored], orc_a,
               any_est.spec_.angle_names, doc)
    except Exception as exc:  # noqa: BLE001 - diagnosis only
        print("oracle skipped:", exc)

    # every saved model of the run: training part / validation tail / session 2 (re-referenced) MAE
    import os

    print("\n=== MAE x/y/z, N: session-1 training part | session-1 validation tail | session 2 re-referenced ===")
    overview = {}
    for m in sorted(os.listdir(f"{run}/models")):
        est = load_model(f"{run}/models/{m}")
        if est.session_reference_ is None:
            est.fit_session_reference(train, ref_s)
        _, e, a = est.normalised_inputs(train)
        row = []
        for part in (tr, va):
            p_ = est.scalers_["force"].inverse(est._predict_normalised(e[part], a[part]))
            row.append(np.abs(p_ - mt.force[part]).mean(0))
        p2 = est.predict(test, rereference_s=ref_s).force[scored]
        row.append(np.abs(p2 - mi.force[scored]).mean(0))
        overview[m] = [np.round(r, 3).tolist() for r in row]
        print(f"{m:10s} " + " | ".join(str(np.round(r, 2).tolist()) for r in row))
    doc["overview_train_val_s2"] = overview

    def clean(o: Any) -> Any:
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, list | tuple):
            return [clean(v) for v in o]
        if isinstance(o, float):
            return round(o, 4) if np.isfinite(o) else None
        return o

    print(json.dumps(clean(doc)))


if __name__ == "__main__":
    main()
