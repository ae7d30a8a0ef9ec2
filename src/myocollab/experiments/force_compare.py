"""The force-estimation comparison of sections 4.2-4.3 (Tables 2-3, Figures 9-11).

Protocol: every model is trained on the ``train`` recording (its last ``val_fraction`` held out
chronologically for early stopping, normalisers fitted on the rest) once per seed, then
evaluated on the separate ``test`` recording at the model rate. Errors are absolute
per-axis errors in N (median, mean, max as in the paper) plus RMSE and R^2, reported as mean and
standard deviation over the seeds. FOS is deterministic and is fitted once.

No algorithm logic lives here: models come from :func:`myocollab.force.make_estimator`,
metrics from :func:`myocollab.force.metrics.axis_metrics`, figures from
:mod:`myocollab.report.force`.
"""

from __future__ import annotations

import csv
import io
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from myocollab.atomic import atomic_path, write_json_atomic, write_text_atomic
from myocollab.config import FeatureConfig
from myocollab.data.recording import Recording
from myocollab.force import MODEL_NAMES, make_estimator
from myocollab.force.base import spec_rig
from myocollab.force.metrics import axis_labels, axis_metrics
from myocollab.force.registry import ALL_MODEL_NAMES

#: Models of the ablation table (Table 2) and the baseline table (Table 3), paper order.
#: (``aga-tgnn-residual`` is not in the paper: a row of its own beside the paper's readings.)
TABLE2_MODELS: tuple[str, ...] = ("aga-tgnn", "aga-tgnn-literal", "aga-tgnn-residual", "fixed-tgnn", "lstm-only")
TABLE3_MODELS: tuple[str, ...] = ("aga-tgnn", "aga-tgnn-residual", "fos", "lstm", "deep-lstm", "ridge")

#: Published values (N): model -> axis -> (median, mean, max error). Copied once from the paper.
PAPER_TABLE2: dict[str, dict[str, tuple[float, float, float]]] = {
    "aga-tgnn": {"x": (1.832, 2.693, 11.228), "y": (1.889, 2.579, 10.482), "z": (1.586, 1.806, 9.896)},
    "fixed-tgnn": {"x": (3.248, 3.784, 17.469), "y": (2.776, 3.437, 17.545), "z": (2.361, 2.948, 16.166)},
    "lstm-only": {"x": (4.664, 5.136, 17.583), "y": (3.702, 4.327, 16.898), "z": (2.908, 3.471, 15.392)},
}
PAPER_TABLE3: dict[str, dict[str, tuple[float, float, float]]] = {
    "aga-tgnn": {"x": (1.825, 2.616, 11.388), "y": (1.725, 2.561, 10.805), "z": (1.626, 2.090, 10.237)},
    "fos": {"x": (2.730, 3.264, 11.726), "y": (3.201, 3.631, 11.302), "z": (2.003, 2.308, 13.034)},
    "lstm": {"x": (4.012, 5.443, 11.346), "y": (4.346, 5.028, 12.143), "z": (2.692, 2.997, 12.068)},
    "deep-lstm": {"x": (2.082, 2.854, 12.191), "y": (2.181, 2.884, 11.974), "z": (1.699, 2.332, 11.473)},
}
DISPLAY_NAMES: dict[str, str] = {
    "aga-tgnn": "AGA-TGNN",
    "aga-tgnn-literal": "AGA-TGNN (literal Eq. 8)",
    "fixed-tgnn": "Fixed-Adjacency TGNN",
    "lstm-only": "LSTM-only",
    "fos": "FOS",
    "lstm": "LSTM",
    "deep-lstm": "Deep-LSTM",
    "ridge": "Ridge (posture terms)",
    "aga-tgnn-residual": "AGA-TGNN on the ridge residual",
}
#: Models without a seed (fitted once).
DETERMINISTIC: tuple[str, ...] = ("fos", "ridge")
_TABLE_METRICS: tuple[str, ...] = ("median_error", "mean_error", "max_error", "rmse", "r2")


def _summarise(per_seed: list[dict[str, dict[str, float]]]) -> dict[str, dict[str, dict[str, float]]]:
    """axis -> metric -> {"mean", "std", "n"} over seeds (population std)."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for axis in per_seed[0]:
        out[axis] = {}
        for key in per_seed[0][axis]:
            vals = np.array([m[axis][key] for m in per_seed], dtype=float)
            out[axis][key] = {"mean": float(np.mean(vals)), "std": float(np.std(vals)), "n": int(vals.size)}
    return out


def run_force_compare(
    train: Recording,
    test: Recording,
    out_dir: str | os.PathLike[str],
    seeds: Sequence[int] = (0, 1, 2),
    models: Sequence[str] | None = None,
    epochs: int | None = None,
    *,
    max_train_s: float | None = None,
    hyperparameters: dict[str, dict[str, Any]] | None = None,
    feature_config: FeatureConfig | None = None,
    figures: bool = True,
    progress: bool = False,
    label: str = "",
    extra_tests: dict[str, Sequence[Recording]] | None = None,
    skip_s: float = 0.0,
    hp_grid: Sequence[dict[str, Any]] | None = None,
    rereference_s: float = 0.0,
    augment_gain: float = 0.0,
    augment_angle_deg: float = 0.0,
) -> dict[str, Any]:
    """Train and evaluate ``models`` over ``seeds``; write tables, predictions and figures.

    Parameters
    ----------
    train, test : Recording
        Same channels/angles/force axes and rate; ``test`` must have force.
    out_dir : path
        Receives ``force_compare.json``, ``table2.{md,csv,json}``, ``table3.{md,csv,json}``,
        ``predictions_<model>.npz`` (seed ``seeds[0]``), ``fig_*.png`` and ``models/<model>``.
    seeds : sequence of int
        One training run per seed (FOS: once).
    models : sequence of str, optional
        Subset of :data:`~myocollab.force.registry.ALL_MODEL_NAMES` (None: :data:`~myocollab.force.MODEL_NAMES`,
        the paper's six and ridge; the optional ``aga-tgnn-residual`` only when named).
    epochs : int, optional
        Override the epoch budget of the neural models (a quick demo uses a few).
    max_train_s : float, optional
        Wall-clock budget per neural training run, s.
    hyperparameters : dict, optional
        Per-model extra hyperparameters, ``{"aga-tgnn": {"hidden_size": 32}}``.
    feature_config : FeatureConfig, optional
        EMG feature settings for all models.
    figures : bool
        Draw the figures (matplotlib Agg).
    progress : bool
        Rich progress bars while training.
    label : str
        Free text stored in the JSON (e.g. which data).
    extra_tests : dict, optional
        More test sets, ``{"task": [trial recordings]}``: every trained model is also evaluated
        on each (each recording predicted from a zero state on its own, errors pooled over the
        set); tables ``table2_<set>.*``, ``table3_<set>.*`` and ``summary["sets"][<set>]``.
    skip_s : float
        Seconds at the start of each extra-test recording left out of its metrics (e.g. the
        2 s warm-up of an assembly trial).
    hp_grid : sequence of dict, optional
        Hyperparameter settings tried for **every** neural model, the same way: each setting is
        trained with the first seed, the one with the lowest validation MSE (the chronological
        tail of ``train``; test data never seen) is kept for all seeds. FOS and ridge choose
        their own term count / penalty on the same validation tail.
    rereference_s : float
        0 (default): the test recording is used as it is (the literal protocol). > 0: ``train``
        and ``test`` both start with the same standard reference movement of ``rereference_s``
        s; ``test`` is a later session with new electrodes. Every model's features are
        re-referenced onto the calibration session by comparing the two movements (EMG only,
        :mod:`myocollab.signals.rereference`, the same gains for every model), and the first
        ``rereference_s`` s of ``test`` are left out of the scores. The same models are also scored without re-referencing on the
        same samples (set ``"noreref"``: tables ``table2_noreref.*``, ``table3_noreref.*``).
        The extra test sets (task trials: the calibration session's electrodes) are not
        re-referenced.
    augment_gain, augment_angle_deg : float
        Session-shift augmentation of every **neural** model's training windows, the same for
        all (:class:`~myocollab.force.training.Augmentation`: random per-channel log gain of
        this standard deviation and per-angle offset of this many degrees per training
        sequence; 0 = off, the default). FOS and ridge are fitted as without it. A per-model
        value in ``hyperparameters`` takes precedence.

    Returns
    -------
    dict
        ``{"models": {name: {"per_seed": [...], "summary": {...}, "train_seconds": [...]}},
        "table2": {...}, "table3": {...}, "winner": {...}, "files": [...], "figures": [...]}``.
    """
    models = tuple(MODEL_NAMES if models is None else models)
    unknown = [m for m in models if m not in ALL_MODEL_NAMES]  # the optional ones when named
    if unknown:
        raise ValueError(f"unknown models {unknown}; choose from {', '.join(ALL_MODEL_NAMES)}")
    if not seeds:
        raise ValueError("seeds must not be empty")
    if test.force is None:
        raise ValueError("the test recording has no force column")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    hyper = hyperparameters or {}
    results: dict[str, Any] = {}
    preds: dict[str, Any] = {}
    fitted: dict[str, Any] = {}
    extra = {k: list(v) for k, v in (extra_tests or {}).items()}
    if not (np.isfinite(rereference_s) and rereference_s >= 0):
        raise ValueError(f"rereference_s must be >= 0 s, got {rereference_s}")
    if rereference_s and "noreref" in extra:
        raise ValueError("the extra test set name 'noreref' is reserved for rereference_s > 0")
    set_names = list(extra) + (["noreref"] if rereference_s else [])
    set_metrics: dict[str, dict[str, list[dict[str, dict[str, float]]]]] = {k: {} for k in set_names}
    rereference: dict[str, Any] = {"reference_s": float(rereference_s), "gains": {}}
    selection: dict[str, Any] = {}
    from myocollab.force.training import check_augment

    check_augment(augment_gain, augment_angle_deg)
    augment = {k: float(v) for k, v in (("augment_gain", augment_gain), ("augment_angle_deg", augment_angle_deg)) if v}
    for name in models:
        hp: dict[str, Any] = dict(hyper.get(name, {}))
        if name not in DETERMINISTIC:
            hp = {**augment, **hp}
        reuse: dict[int, tuple[Any, float]] = {}
        if hp_grid and name not in DETERMINISTIC:
            chosen, tried, best_est, best_s = _select_on_validation(name, train, hp, hp_grid, int(list(seeds)[0]),
                                                                    epochs, max_train_s, feature_config)
            hp.update(chosen)
            selection[name] = {"chosen": chosen, "tried": tried}
            reuse[int(list(seeds)[0])] = (best_est, best_s)  # the first seed's fit of the chosen setting
        if feature_config is not None:
            hp["feature_config"] = feature_config
        if name not in DETERMINISTIC:
            if epochs is not None:
                hp["epochs"] = int(epochs)
            if max_train_s is not None:
                hp["max_train_s"] = float(max_train_s)
        run_seeds = list(seeds)[:1] if name in DETERMINISTIC else list(seeds)
        per_seed, seconds, infos = [], [], []
        for seed in run_seeds:
            if int(seed) in reuse:
                est, fit_s = reuse[int(seed)]
                seconds.append(fit_s)
            else:
                est = make_estimator(name, seed=int(seed), **hp)
                t0 = time.perf_counter()
                est.fit([train], progress=progress)
                seconds.append(time.perf_counter() - t0)
            if rereference_s:  # the calibration's reference movement: its first rereference_s s (EMG only)
                est.fit_session_reference(train, rereference_s)
            pred = est.predict(test, rereference_s=rereference_s)
            mi_test = est.normalised_inputs(test, need_force=True)[0]
            truth = mi_test.force
            assert truth is not None
            labels = axis_labels(est.spec_.force_names)
            # the re-reference window is never scored (both with and without re-referencing)
            scored = pred.t >= pred.t[0] + rereference_s if rereference_s else np.ones(pred.t.shape[0], dtype=bool)
            per_seed.append(axis_metrics(truth[scored], pred.force[scored], labels))
            if rereference_s:
                raw = est.predict(test)
                set_metrics["noreref"].setdefault(name, []).append(
                    axis_metrics(truth[scored], raw.force[scored], labels))
                rereference["gains"].setdefault(name, []).append(
                    [float(g) for g in est.session_gains(mi_test, rereference_s)])
            for set_name, recs in extra.items():
                set_metrics[set_name].setdefault(name, []).append(_pooled_metrics(est, recs, skip_s))
            infos.append({k: v for k, v in est.fit_info_.items() if k not in ("history", "val_mse_path")})
            if seed == run_seeds[0]:
                preds[name] = {"t": pred.t, "pred": pred.force, "true": truth, "labels": labels}
                fitted[name] = est
                est.save(out / "models" / name, rig=spec_rig(est, train.rig))  # the calibration session's rig
                with atomic_path(out / f"predictions_{name}.npz") as tmp_npz:
                    np.savez(tmp_npz, t=pred.t, force_pred=pred.force, force_true=truth, scored=scored)
        results[name] = {
            "display_name": DISPLAY_NAMES[name],
            "seeds": run_seeds,
            "per_seed": per_seed,
            "summary": _summarise(per_seed),
            "train_seconds": seconds,
            "fit_info": infos,
            "hyperparameters": {k: v for k, v in fitted[name].get_params().items()},
            "sets": {k: {"per_seed": v[name], "summary": _summarise(v[name])} for k, v in set_metrics.items()},
        }
    files: list[str] = []
    tables: dict[str, Any] = {}
    for tname, tmodels, paper in (
        ("table2", TABLE2_MODELS, PAPER_TABLE2),
        ("table3", TABLE3_MODELS, PAPER_TABLE3),
    ):
        present = [m for m in tmodels if m in results]
        if not present:
            continue
        rows = _table_rows(present, results, paper)
        tables[tname] = rows
        md = _markdown(rows, tname, results,
                       on=f"test, re-referenced on its first {rereference_s:g} s, scored after them" if rereference_s else "")
        write_text_atomic(out / f"{tname}.md", md)
        write_text_atomic(out / f"{tname}.csv", _csv(rows))
        write_json_atomic(out / f"{tname}.json", rows, sort_keys=False, default=None)
        files += [f"{tname}.md", f"{tname}.csv", f"{tname}.json"]
        for set_name in set_names:
            view = {m: {**results[m], "summary": results[m]["sets"][set_name]["summary"]} for m in present}
            srows = _table_rows(present, view, paper)
            tables[f"{tname}_{set_name}"] = srows
            stem = f"{tname}_{set_name}"
            on = (f"test without re-reference, scored after its first {rereference_s:g} s" if set_name == "noreref"
                  else set_name)
            write_text_atomic(out / f"{stem}.md", _markdown(srows, tname, results, on=on))
            write_text_atomic(out / f"{stem}.csv", _csv(srows))
            write_json_atomic(out / f"{stem}.json", srows, sort_keys=False, default=None)
            files += [f"{stem}.md", f"{stem}.csv", f"{stem}.json"]
    winner = _winner(results)
    set_winners = {k: _winner({m: {"summary": r["sets"][k]["summary"]} for m, r in results.items()})
                   for k in set_names}
    fig_files: list[str] = []
    if figures:
        from myocollab.report.force import adjacency_heatmaps, error_boxplots, prediction_curves

        groups = [("fig9_ablation_curves.png", [m for m in TABLE2_MODELS if m in preds]),
                  ("fig10_baseline_curves.png", [m for m in TABLE3_MODELS if m in preds])]
        for fname, names in groups:
            if names:
                prediction_curves({n: preds[n] for n in names}, out / fname, display=DISPLAY_NAMES)
                fig_files.append(fname)
        error_boxplots(preds, out / "fig11_error_boxplots.png", display=DISPLAY_NAMES)
        fig_files.append("fig11_error_boxplots.png")
        for name in ("aga-tgnn", "aga-tgnn-literal", "fixed-tgnn"):
            if name in fitted and fitted[name].spec_.n_angles:
                fname = f"adjacency_{name}.png"
                adjacency_heatmaps(fitted[name], test, out / fname, title=DISPLAY_NAMES[name])
                fig_files.append(fname)
    summary = {
        "label": label,
        "train": {"source": str(train.meta.get("source", "")), "session": str(train.meta.get("session", "")),
                  "duration_s": train.duration_s, "fs_hz": train.fs_hz},
        "test": {"source": str(test.meta.get("source", "")), "session": str(test.meta.get("session", "")),
                 "duration_s": test.duration_s, "fs_hz": test.fs_hz},
        "seeds": list(seeds),
        "epochs": epochs,
        "max_train_s": max_train_s,
        "models": results,
        "winner": winner,
        "sets": {k: {"n_recordings": len(v), "seconds": float(sum(r.duration_s for r in v)), "skip_s": skip_s,
                     "winner": set_winners[k]} for k, v in extra.items()},
        "augment": {"augment_gain": float(augment_gain), "augment_angle_deg": float(augment_angle_deg),
                    "models": [m for m in models if m not in DETERMINISTIC]},
        "rereference": {**rereference, "scored_from_s": float(rereference_s),
                        "noreref_winner": set_winners.get("noreref")},
        "hp_selection": selection,
        "tables": tables,
        "files": files,
        "figures": fig_files,
    }
    write_json_atomic(out / "force_compare.json", _clean(summary), sort_keys=False, default=None)
    return summary


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    if isinstance(obj, np.generic):
        return _clean(obj.item())
    if isinstance(obj, FeatureConfig):
        return str(obj)
    return obj


def _table_rows(models: Sequence[str], results: dict[str, Any], paper: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for m in models:
        summ = results[m]["summary"]
        for axis in summ:
            row: dict[str, Any] = {"model": DISPLAY_NAMES[m], "axis": axis}
            for key in _TABLE_METRICS:
                row[f"{key}_mean"] = summ[axis][key]["mean"]
                row[f"{key}_std"] = summ[axis][key]["std"]
            pv = paper.get(m, {}).get(axis)
            row["paper_median_error"], row["paper_mean_error"], row["paper_max_error"] = pv if pv else (None, None, None)
            rows.append(row)
    return rows


def _fmt(mean: float, std: float) -> str:
    return f"{mean:.3f} ± {std:.3f}"


def _markdown(rows: list[dict[str, Any]], tname: str, results: dict[str, Any], on: str = "") -> str:
    title = "Ablations (Table 2)" if tname == "table2" else "Baselines (Table 3)"
    where = f" on '{on}'" if on else ""
    buf = io.StringIO()
    buf.write(f"### {title}{where}: absolute error per axis, N (mean ± std over seeds); paper values in brackets\n\n")
    buf.write("| Model | Axis | Median | Mean | Max | RMSE | R² | Paper median / mean / max |\n")
    buf.write("|---|---|---|---|---|---|---|---|\n")
    for r in rows:
        paper = (
            f"{r['paper_median_error']:.3f} / {r['paper_mean_error']:.3f} / {r['paper_max_error']:.3f}"
            if r["paper_median_error"] is not None
            else "—"
        )
        buf.write(
            f"| {r['model']} | {r['axis']} | {_fmt(r['median_error_mean'], r['median_error_std'])} | "
            f"{_fmt(r['mean_error_mean'], r['mean_error_std'])} | {_fmt(r['max_error_mean'], r['max_error_std'])} | "
            f"{_fmt(r['rmse_mean'], r['rmse_std'])} | {_fmt(r['r2_mean'], r['r2_std'])} | {paper} |\n"
        )
    buf.write("\nTraining time per run, s (mean): ")
    names = list(dict.fromkeys(r["model"] for r in rows))
    inv = {v: k for k, v in DISPLAY_NAMES.items()}
    buf.write(", ".join(f"{n} {np.mean(results[inv[n]]['train_seconds']):.1f}" for n in names))
    buf.write("\n")
    return buf.getvalue()


def _csv(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return buf.getvalue()


def _pooled_metrics(est: Any, recs: Sequence[Recording], skip_s: float) -> dict[str, dict[str, float]]:
    """Metrics of ``est`` over several recordings, each predicted on its own, errors pooled."""
    truths, predictions = [], []
    for rec in recs:
        mi = est.normalised_inputs(rec, need_force=True)[0]
        pred = est.predict(rec).force
        keep = mi.t >= mi.t[0] + skip_s
        truths.append(mi.force[keep])
        predictions.append(pred[keep])
    return axis_metrics(np.concatenate(truths), np.concatenate(predictions), axis_labels(est.spec_.force_names))


def _select_on_validation(
    name: str,
    train: Recording,
    base: dict[str, Any],
    grid: Sequence[dict[str, Any]],
    seed: int,
    epochs: int | None,
    max_train_s: float | None,
    feature_config: FeatureConfig | None,
) -> tuple[dict[str, Any], list[dict[str, Any]], Any, float]:
    """The grid setting with the lowest best validation MSE for ``name`` (seed ``seed``).

    Returns the setting, every tried setting's score, and the chosen setting's fitted estimator
    with its fit time (reused as the first seed's run).
    """
    tried: list[dict[str, Any]] = []
    fits: list[tuple[Any, float]] = []
    for params in grid:
        hp = {**base, **params}
        if feature_config is not None:
            hp["feature_config"] = feature_config
        if epochs is not None:
            hp["epochs"] = int(epochs)
        if max_train_s is not None:
            hp["max_train_s"] = float(max_train_s)
        est = make_estimator(name, seed=seed, **hp)
        t0 = time.perf_counter()
        est.fit([train])
        hist = est.fit_info_.get("history", [])
        fit_s = time.perf_counter() - t0
        tried.append({"params": dict(params), "best_val_mse": float(min(h["val_mse"] for h in hist)),
                      "best_epoch": est.fit_info_.get("best_epoch"), "seconds": fit_s})
        fits.append((est, fit_s))
    k = min(range(len(tried)), key=lambda i: float(tried[i]["best_val_mse"]))
    return dict(tried[k]["params"]), tried, fits[k][0], fits[k][1]


def _winner(results: dict[str, Any]) -> dict[str, Any]:
    """Model with the lowest mean absolute error averaged over axes (and its margin)."""
    score = {
        m: float(np.mean([r["summary"][a]["mean_error"]["mean"] for a in r["summary"]])) for m, r in results.items()
    }
    order = sorted(score, key=score.__getitem__)
    return {"by_mean_abs_error": order[0], "ranking": order, "mean_abs_error_n": score}


def run_force_sweep(
    train: Recording,
    models: Sequence[str],
    grid: Sequence[dict[str, Any]],
    *,
    seed: int = 0,
    feature_config: FeatureConfig | None = None,
) -> list[dict[str, Any]]:
    """Small hyperparameter sweep scored on the *validation* split of ``train`` only.

    Every combination in ``grid`` is trained for every model; the score is the best validation
    MSE (normalised force units) reached by early stopping. The test recording is never seen,
    so choosing defaults from this sweep does not leak test data.

    Returns
    -------
    list of dict
        ``{"model", "params", "best_val_mse", "best_epoch", "epochs_run", "train_seconds"}`` per run.
    """
    rows = []
    for name in models:
        for params in grid:
            hp = dict(params)
            if feature_config is not None:
                hp["feature_config"] = feature_config
            est = make_estimator(name, seed=seed, **hp)
            t0 = time.perf_counter()
            est.fit([train])
            hist = est.fit_info_.get("history", [])
            rows.append(
                {
                    "model": name,
                    "params": dict(params),
                    "best_val_mse": float(min(h["val_mse"] for h in hist)) if hist else float("nan"),
                    "best_epoch": est.fit_info_.get("best_epoch"),
                    "epochs_run": est.fit_info_.get("epochs_run"),
                    "train_seconds": time.perf_counter() - t0,
                }
            )
    return rows


def run_force_compare_per_file(
    recordings: Sequence[Recording],
    out_dir: str | os.PathLike[str],
    *,
    test_fraction: float = 0.3,
    seeds: Sequence[int] = (0, 1, 2),
    models: Sequence[str] | None = None,
    epochs: int | None = None,
    feature_config: FeatureConfig | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Within-recording protocol for sets of short sessions (e.g. the Dutra grip-force files).

    Each recording is cut chronologically: the first ``1 - test_fraction`` trains (its own tail
    again held out for early stopping), the last ``test_fraction`` tests. :func:`run_force_compare`
    runs per recording into ``out_dir/<name>/``; the summary gives, per model and axis, the mean
    and standard deviation *over recordings* of the seed-averaged metrics, and the per-recording
    winner counts.
    """
    from myocollab.data.splits import chronological_split

    models = tuple(MODEL_NAMES if models is None else models)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    per_file: dict[str, Any] = {}
    for rec in recordings:
        name = Path(str(rec.meta.get("source", rec.meta.get("session", f"rec{len(per_file)}")))).stem
        tr, _, te = chronological_split(rec.n_samples, (1.0 - test_fraction, 0.0, test_fraction), 0)
        res = run_force_compare(
            rec.slice(tr.start, tr.stop), rec.slice(te.start, te.stop), out / name, seeds=seeds, models=models,
            epochs=epochs, feature_config=feature_config, figures=True, progress=progress, label=name,
        )
        per_file[name] = {
            m: {a: {k: v["mean"] for k, v in s.items()} for a, s in r["summary"].items()}
            for m, r in res["models"].items()
        }
        per_file[name]["_winner"] = res["winner"]["by_mean_abs_error"]
    files = list(per_file)
    summary: dict[str, Any] = {}
    for m in models:
        axes = per_file[files[0]][m]
        summary[m] = {
            a: {
                k: {
                    "mean": float(np.mean([per_file[f][m][a][k] for f in files])),
                    "std": float(np.std([per_file[f][m][a][k] for f in files])),
                    "median": float(np.median([per_file[f][m][a][k] for f in files])),
                }
                for k in axes[a]
            }
            for a in axes
        }
    wins = {m: sum(1 for f in files if per_file[f]["_winner"] == m) for m in models}
    doc = {"files": files, "test_fraction": test_fraction, "seeds": list(seeds), "epochs": epochs,
           "per_file": per_file, "summary": summary, "wins": wins}
    write_json_atomic(out / "force_compare_per_file.json", _clean(doc), sort_keys=False, default=None)
    lines = [
        f"### Per-recording protocol ({len(files)} recordings, first {1 - test_fraction:.0%} train / last "
        f"{test_fraction:.0%} test, seeds {list(seeds)}): metrics averaged over seeds, then mean ± std over recordings",
        "",
        "| Model | Axis | Median err | Mean err | Max err | RMSE | R² (mean) | R² (median) | recordings won |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for m in models:
        for a, s in summary[m].items():
            lines.append(
                f"| {DISPLAY_NAMES[m]} | {a} | {_fmt(s['median_error']['mean'], s['median_error']['std'])} | "
                f"{_fmt(s['mean_error']['mean'], s['mean_error']['std'])} | {_fmt(s['max_error']['mean'], s['max_error']['std'])} | "
                f"{_fmt(s['rmse']['mean'], s['rmse']['std'])} | {s['r2']['mean']:.3f} | {s['r2']['median']:.3f} | {wins[m]} |"
            )
    write_text_atomic(out / "force_compare_per_file.md", "\n".join(lines) + "\n")
    doc["markdown"] = "\n".join(lines)
    return doc
