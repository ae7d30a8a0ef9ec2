"""CLI commands: ``myocollab force train | evaluate | compare | export``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import typer
from rich.markup import escape
from rich.table import Table

from myocollab.atomic import atomic_path, write_json_atomic
from myocollab.cli._common import (
    ARM_NAMES_HELP,
    RIG_HELP,
    console,
    drop_or_refuse_flat,
    err_console,
    fail,
    load_rig,
    seed_everything,
    show_recording_warnings,
)

app = typer.Typer(no_args_is_help=True)

_FORMAT_HELP = "Input format: auto, csv, npz, h5, xdf, dutra, atusa, jiruifu (see `myocollab data check --help`)."
_COLUMNS_HELP = "Column map for a generic CSV, e.g. 't=time,emg=ch1..ch8,angles=,force=Fz' (see docs/data.md)."


_DROP_HELP = ("EMG channel to leave out (repeatable). A channel flat for the whole recording is refused "
              "unless dropped this way.")
_REREFERENCE_HELP = ("Session re-reference, s (default 0 = off): the recording is a later session with new electrodes "
                     "that starts with the same S s standard reference movement as the calibration; rescale each "
                     "EMG channel so that the median of its amplitude over those S s matches the calibration's "
                     "(stored with the model; EMG only, no force). Those S s are not scored. See docs/force.md.")
_AUGMENT_GAIN_HELP = ("Session-shift augmentation of neural models' training (default 0 = off): each training sequence "
                      "gets a random gain exp(SIGMA * N(0,1)) per EMG channel (electrode placement). See docs/force.md.")
_AUGMENT_ANGLE_HELP = ("Session-shift augmentation: a random offset of SD degrees per joint angle and training sequence "
                       "(sensor bias; default 0 = off). See docs/force.md.")
_THREADS_HELP = "torch CPU threads (1 is fastest for these small recurrent nets on a shared CPU)."


def _threads(n: int) -> None:
    import torch

    if n < 1:
        fail("--threads must be >= 1")
    torch.set_num_threads(n)


def _read(path: Path, fmt: str, columns: str | None) -> Any:
    from myocollab.data.columns import ColumnMap
    from myocollab.data.io import read_any

    try:
        cmap = ColumnMap.from_option(columns) if columns else None
        rec = read_any(path, fmt, cmap)
    except (ValueError, OSError) as exc:
        fail(escape(str(exc)))
    show_recording_warnings(rec, f"in {path}")
    return rec


def _feature_config(fs_hz: float, rms_window: int | None, lpf_zeta: float | None, model_rate_hz: float | None,
                    no_denoise: bool) -> Any:
    from dataclasses import replace

    from myocollab.config import FeatureConfig

    cfg = FeatureConfig()
    kw: dict[str, Any] = {}
    if rms_window is not None:
        kw["rms_window"] = rms_window
    if lpf_zeta is not None:
        kw["lpf_zeta"] = lpf_zeta
    if model_rate_hz is not None:
        kw["model_rate_hz"] = model_rate_hz
    if no_denoise:
        kw["denoise"] = False
    try:
        cfg = replace(cfg, **kw)
        cfg.decimation(fs_hz)
    except ValueError as exc:
        fail(escape(str(exc)))
    return cfg


def _parse_hp(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            fail(f"--hp {item!r}: use KEY=VALUE (VALUE as JSON, e.g. hidden_size=32, logit_relu=false)")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = json.loads(v)
        except json.JSONDecodeError:
            out[k.strip()] = v
    return out


@app.command()
def train(
    data: Path = typer.Option(..., "--data", help="Training recording (one participant's calibration session)."),
    model: str = typer.Option("aga-tgnn", "--model", help="aga-tgnn, fixed-tgnn, lstm-only, fos, lstm, deep-lstm."),
    out: Path = typer.Option(..., "--out", help="MODEL directory to write."),
    columns: str | None = typer.Option(None, "--columns", help=_COLUMNS_HELP),
    format: str = typer.Option("auto", "--format", "-f", help=_FORMAT_HELP),
    epochs: int | None = typer.Option(None, "--epochs", help="Epoch budget of neural models (default 80)."),
    seed: int = typer.Option(0, "--seed", help="Seed of weight initialisation and shuffling."),
    hp: list[str] = typer.Option([], "--hp", help="Extra hyperparameter KEY=VALUE (repeatable)."),
    rms_window: int | None = typer.Option(None, "--rms-window", help="N of Eq. 1, samples (default 64)."),
    lpf_zeta: float | None = typer.Option(None, "--lpf-zeta", help="zeta of Eq. 2 (default 0.00628)."),
    model_rate_hz: float | None = typer.Option(None, "--model-rate", help="Model rate, Hz (default 100)."),
    no_denoise: bool = typer.Option(False, "--no-denoise", help="Skip the band-pass/notch before the RMS."),
    checkpoint_dir: Path | None = typer.Option(None, "--checkpoint-dir", help="Write a checkpoint each epoch."),
    resume: bool = typer.Option(False, "--resume", help="Continue from --checkpoint-dir after an interruption."),
    threads: int = typer.Option(1, "--threads", help=_THREADS_HELP),
    drop_channel: list[str] = typer.Option([], "--drop-channel", help=_DROP_HELP),
    rig_file: Path | None = typer.Option(
        None, "--rig", help=RIG_HELP + " The recording is checked (or down-sampled) to it; stored in the model."),
    rereference_s: float = typer.Option(
        0.0, "--rereference-s", help="Store the amplitude statistic of the recording's first S s (its standard "
        "reference movement) with the model, for `force evaluate --rereference-s S` on later sessions "
        "(default 0 = none). See docs/force.md."),
    augment_gain: float = typer.Option(0.0, "--augment-gain", help=_AUGMENT_GAIN_HELP),
    augment_angle_deg: float = typer.Option(0.0, "--augment-angle-deg", help=_AUGMENT_ANGLE_HELP),
) -> None:
    """Calibrate a force model on one participant's recording and save it (with the rig it was trained on)."""
    import warnings

    from myocollab.force import make_estimator
    from myocollab.force.base import spec_rig
    from myocollab.rig import RigMismatch

    seed_everything(seed)
    _threads(threads)
    rig = load_rig(rig_file)
    rec = drop_or_refuse_flat(_read(data, format, columns), drop_channel, str(data))
    if rig is not None:
        if model_rate_hz is not None and model_rate_hz != rig.timing.model_rate_hz:
            fail(f"--model-rate {model_rate_hz:g} disagrees with the rig's model rate {rig.timing.model_rate_hz:g} Hz")
        model_rate_hz = rig.timing.model_rate_hz
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                rec = rec.check_rig(rig, what=f"recording {data}")
            except RigMismatch as exc:
                fail(escape(str(exc)))
        for w in caught:
            err_console.print(f"[yellow]notice:[/] {escape(str(w.message))}", highlight=False)
    params = _parse_hp(hp)
    params["feature_config"] = _feature_config(rec.fs_hz, rms_window, lpf_zeta, model_rate_hz, no_denoise)
    if epochs is not None and model != "fos":
        params["epochs"] = epochs
    if augment_gain or augment_angle_deg:
        from myocollab.experiments.force_compare import DETERMINISTIC

        if model.strip().lower() in DETERMINISTIC:
            fail(f"--augment-gain/--augment-angle-deg apply to the neural models only, not to {escape(model)}")
        params["augment_gain"], params["augment_angle_deg"] = augment_gain, augment_angle_deg
    try:
        est = make_estimator(model, seed=seed, **params)
        if not (math.isfinite(rereference_s) and rereference_s >= 0):
            raise ValueError(f"--rereference-s must be >= 0 s, got {rereference_s}")
        est.fit([rec], checkpoint_dir=checkpoint_dir, resume=resume, progress=True)
        if rereference_s:
            est.fit_session_reference(rec, rereference_s)
        path = est.save(out, rig=spec_rig(est, rig if rig is not None else rec.rig))  # rates from the model
    except (ValueError, TypeError) as exc:
        fail(escape(str(exc)))
    info = est.fit_info_
    console.print(
        f"[green]trained[/] {model} on {escape(str(data))}: {info['train_steps']} train / {info['val_steps']} "
        f"validation steps"
        + (f", best epoch {info['best_epoch']} of {info['epochs_run']}" if "best_epoch" in info else "")
        + f", {info.get('train_seconds', float('nan')):.1f} s -> {escape(str(path))}"
    )


@app.command()
def evaluate(
    model: Path = typer.Option(..., "--model", help="MODEL directory."),
    data: Path = typer.Option(..., "--data", help="Recording with measured force."),
    json_out: Path | None = typer.Option(
        None, "--json", help="Also write the metrics JSON here, with the predictions (CSV, NPZ) beside it."
    ),
    columns: str | None = typer.Option(None, "--columns", help=_COLUMNS_HELP),
    format: str = typer.Option("auto", "--format", "-f", help=_FORMAT_HELP),
    drop_channel: list[str] = typer.Option([], "--drop-channel", help="EMG channel to leave out (repeatable), "
                                           "as the model was trained with --drop-channel."),
    rereference_s: float = typer.Option(0.0, "--rereference-s", help=_REREFERENCE_HELP),
) -> None:
    """Per-axis median/mean/max error, RMSE, R2 and NRMSE of a model on a recording."""
    import numpy as np

    from myocollab.force import ModelFileError, axis_metrics, load_model
    from myocollab.force.metrics import axis_labels

    try:
        est = load_model(model)
    except ModelFileError as exc:
        fail(escape(str(exc)))
    rec = _read(data, format, columns)
    if drop_channel:
        try:
            rec = rec.drop_emg(drop_channel)
        except ValueError as exc:
            fail(f"--drop-channel: {escape(str(exc))}")
    if not (math.isfinite(rereference_s) and rereference_s >= 0):
        fail(f"--rereference-s must be >= 0 s, got {rereference_s}")
    try:
        mi, _, _ = est.normalised_inputs(rec, need_force=True)
        pred = est.predict(rec, rereference_s=rereference_s)
        gains = est.session_gains(mi, rereference_s, str(data)) if rereference_s else None
    except ValueError as exc:
        fail(escape(str(exc)))
    assert mi.force is not None
    labels = axis_labels(est.spec_.force_names)
    # the re-reference window is not scored
    scored = pred.t >= pred.t[0] + rereference_s if rereference_s else np.ones(pred.t.shape[0], dtype=bool)
    metrics = axis_metrics(mi.force[scored], pred.force[scored], labels)
    if gains is not None:
        console.print(f"re-referenced on the first {rereference_s:g} s (not scored): gains "
                      + ", ".join(f"{n} {g:.3f}" for n, g in zip(est.spec_.emg_names, gains, strict=True)))
    table = Table(title=f"{est.name} on {data.name}")
    for col in ("axis", "median", "mean", "max", "RMSE", "R²", "NRMSE"):
        table.add_column(col)
    for axis, m in metrics.items():
        table.add_row(axis, *(f"{m[k]:.3f}" for k in ("median_error", "mean_error", "max_error", "rmse", "r2", "nrmse")))
    console.print(table)
    if json_out is None:
        return
    json_out.parent.mkdir(parents=True, exist_ok=True)
    stem = json_out.with_suffix("")
    csv_path = stem.with_name(stem.name + "_predictions.csv")
    npz_path = stem.with_name(stem.name + "_predictions.npz")
    header = ",".join(["t"] + [f"{n}_true" for n in est.spec_.force_names] + [f"{n}_pred" for n in est.spec_.force_names])
    with atomic_path(csv_path) as tmp_csv:
        np.savetxt(tmp_csv, np.column_stack([pred.t, mi.force, pred.force]), delimiter=",", header=header, comments="")
    with atomic_path(npz_path) as tmp_npz:
        np.savez(tmp_npz, t=pred.t, force_true=mi.force, force_pred=pred.force)
    doc = {
        "model": est.name,
        "model_dir": str(model),
        "data": str(data),
        "model_rate_hz": est.spec_.feature_config.model_rate_hz,
        "n_steps": int(pred.t.shape[0]),
        "n_scored_steps": int(scored.sum()),
        "rereference_s": float(rereference_s),
        "session_gains": None if gains is None else dict(zip(est.spec_.emg_names, map(float, gains), strict=True)),
        "axes": metrics,
        "predictions": {"csv": csv_path.name, "npz": npz_path.name},
    }
    write_json_atomic(json_out, doc, sort_keys=False, default=None)
    console.print(f"wrote {escape(str(json_out))}, {escape(csv_path.name)}, {escape(npz_path.name)}")


@app.command()
def compare(
    train_path: Path = typer.Option(..., "--train", help="Training recording."),
    test_path: Path | None = typer.Option(None, "--test", help="Test recording (default: tail of --train)."),
    out: Path = typer.Option(..., "--out", help="Output directory for tables, figures and models."),
    seeds: int = typer.Option(3, "--seeds", help="Training runs per model (seeds 0..N-1)."),
    models: str = typer.Option("aga-tgnn,aga-tgnn-literal,fixed-tgnn,lstm-only,fos,lstm,deep-lstm,ridge", "--models",
                               help="Comma list."),
    epochs: int | None = typer.Option(None, "--epochs", help="Epoch budget of neural models."),
    test_fraction: float = typer.Option(0.3, "--test-fraction", help="Without --test: chronological tail used as test."),
    format: str = typer.Option("auto", "--format", "-f", help=_FORMAT_HELP),
    rms_window: int | None = typer.Option(None, "--rms-window", help="N of Eq. 1, samples (default 64)."),
    lpf_zeta: float | None = typer.Option(None, "--lpf-zeta", help="zeta of Eq. 2 (default 0.00628)."),
    no_denoise: bool = typer.Option(False, "--no-denoise", help="Skip the band-pass/notch before the RMS."),
    threads: int = typer.Option(1, "--threads", help=_THREADS_HELP),
    task_trials: list[Path] = typer.Option(
        [], "--task-trials",
        help="Recordings taken during assembly trials (repeatable; e.g. written by `force record-trials`): every "
             "model is also evaluated on them (tables *_task.*)."),
    skip_s: float = typer.Option(2.0, "--skip-s", help="Seconds at the start of each --task-trials recording left "
                                 "out of the metrics (the estimator warm-up)."),
    hp_grid: str | None = typer.Option(
        None, "--hp-grid",
        help="JSON list of hyperparameter settings tried for every neural model the same way, chosen by the "
             "validation MSE of --train's tail, e.g. '[{\"learning_rate\": 3e-3}, {\"learning_rate\": 1e-3}]'."),
    rereference_s: float = typer.Option(0.0, "--rereference-s", help=_REREFERENCE_HELP + " Applies to --test only "
                                        "(task trials keep the calibration's electrodes); the same fits are also "
                                        "scored without it (tables *_noreref.*)."),
    augment_gain: float = typer.Option(0.0, "--augment-gain", help=_AUGMENT_GAIN_HELP + " Every neural model, "
                                       "the same; FOS and ridge are fitted as without it."),
    augment_angle_deg: float = typer.Option(0.0, "--augment-angle-deg", help=_AUGMENT_ANGLE_HELP),
) -> None:
    """Train all models over seeds; write Tables 2-3 (with the paper's values) and Figures 9-11."""
    from myocollab.data.splits import chronological_split
    from myocollab.experiments.force_compare import run_force_compare

    seed_everything(0)
    _threads(threads)
    if seeds < 1:
        fail("--seeds must be >= 1")
    train_rec = _read(train_path, format, None)
    if test_path is None:
        if not 0 < test_fraction < 1:
            fail("--test-fraction must be in (0, 1)")
        tr, _, te = chronological_split(train_rec.n_samples, (1 - test_fraction, 0.0, test_fraction), 0)
        test_rec = train_rec.slice(te.start, te.stop)
        train_rec = train_rec.slice(tr.start, tr.stop)
    else:
        test_rec = _read(test_path, format, None)
    fcfg = _feature_config(train_rec.fs_hz, rms_window, lpf_zeta, None, no_denoise)
    names = [m.strip() for m in models.split(",") if m.strip()]
    grid = None
    if hp_grid is not None:
        try:
            grid = json.loads(hp_grid)
        except json.JSONDecodeError as exc:
            fail(f"--hp-grid is not valid JSON: {escape(str(exc))}")
        if not isinstance(grid, list) or not grid or not all(isinstance(g, dict) for g in grid):
            fail("--hp-grid must be a non-empty JSON list of objects")
    extra: dict[str, Any] | None = {"task": [_read(p, format, None) for p in task_trials]} if task_trials else None
    try:
        res = run_force_compare(
            train_rec, test_rec, out, seeds=tuple(range(seeds)), models=names, epochs=epochs,
            feature_config=fcfg, progress=True, label=f"train={train_path} test={test_path or 'tail'}",
            extra_tests=extra, skip_s=skip_s, hp_grid=grid, rereference_s=rereference_s,
            augment_gain=augment_gain, augment_angle_deg=augment_angle_deg,
        )
    except (ValueError, TypeError) as exc:
        fail(escape(str(exc)))
    for t in ("table2", "table3", "table2_noreref", "table3_noreref", "table2_task", "table3_task"):
        p = out / f"{t}.md"
        if p.exists():
            console.print(p.read_text())
    w = res["winner"]
    console.print(f"lowest mean absolute error: [bold]{w['by_mean_abs_error']}[/] (ranking {', '.join(w['ranking'])})")


@app.command("compare-per-file")
def compare_per_file(
    data: list[Path] = typer.Argument(..., help="Recordings (each is split into train head / test tail)."),
    out: Path = typer.Option(..., "--out", help="Output directory."),
    seeds: int = typer.Option(3, "--seeds", help="Training runs per model (seeds 0..N-1)."),
    models: str = typer.Option("aga-tgnn,fixed-tgnn,lstm-only,fos,lstm,deep-lstm", "--models", help="Comma list."),
    epochs: int | None = typer.Option(None, "--epochs", help="Epoch budget of neural models."),
    test_fraction: float = typer.Option(0.3, "--test-fraction", help="Chronological tail of each file used as test."),
    skip_duplicates: bool = typer.Option(True, "--skip-duplicates/--keep-duplicates",
                                         help="Drop recordings whose meta marks them duplicate_of another."),
    require_unit: str | None = typer.Option(None, "--require-force-unit", help="Drop recordings whose force unit differs (e.g. N)."),
    format: str = typer.Option("auto", "--format", "-f", help=_FORMAT_HELP),
    rms_window: int | None = typer.Option(None, "--rms-window", help="N of Eq. 1, samples (default 64)."),
    lpf_zeta: float | None = typer.Option(None, "--lpf-zeta", help="zeta of Eq. 2 (default 0.00628)."),
    no_denoise: bool = typer.Option(False, "--no-denoise", help="Skip the band-pass/notch before the RMS."),
    threads: int = typer.Option(1, "--threads", help=_THREADS_HELP),
) -> None:
    """Within-file comparison over many short recordings (e.g. the Dutra grip-force set)."""
    from myocollab.experiments.force_compare import run_force_compare_per_file

    seed_everything(0)
    _threads(threads)
    recs = []
    for p in data:
        rec = _read(p, format, None)
        if skip_duplicates and rec.meta.get("duplicate_of"):
            console.print(f"skipping {escape(p.name)}: duplicate of {escape(str(rec.meta['duplicate_of']))}")
            continue
        if require_unit is not None and rec.units.get("force") != require_unit:
            console.print(f"skipping {escape(p.name)}: force unit {rec.units.get('force')!r} is not {require_unit!r}")
            continue
        recs.append(rec)
    if not recs:
        fail("no recordings left to compare")
    fcfg = _feature_config(recs[0].fs_hz, rms_window, lpf_zeta, None, no_denoise)
    names = [m.strip() for m in models.split(",") if m.strip()]
    try:
        doc = run_force_compare_per_file(recs, out, test_fraction=test_fraction, seeds=tuple(range(seeds)),
                                         models=names, epochs=epochs, feature_config=fcfg, progress=True)
    except ValueError as exc:
        fail(escape(str(exc)))
    console.print(doc["markdown"])


@app.command()
def export(
    model: Path = typer.Option(..., "--model", help="MODEL directory of a neural model."),
) -> None:
    """Export the streaming step to MODEL/step.onnx and check it against the torch model."""
    import numpy as np

    from myocollab.force import ModelFileError, load_model
    from myocollab.force.export import OnnxForceModel, export_onnx

    try:
        est = load_model(model)
        path = export_onnx(est, model)
        onnx_model = OnnxForceModel.load(model)
    except (ModelFileError, ValueError) as exc:
        fail(escape(str(exc)))
    rng = np.random.default_rng(0)
    d, c, a = est.history_len, est.spec_.n_channels, est.spec_.n_angles
    e_hist, a_hist = rng.standard_normal((d, c)), rng.standard_normal((d, a))
    y1, _ = est.step_normalised(e_hist, a_hist, est.init_state())
    y2, _ = onnx_model.step_normalised(e_hist, a_hist, onnx_model.init_state())
    diff = float(np.max(np.abs(np.asarray(y1) - np.asarray(y2))))
    console.print(f"wrote {escape(str(path))}; max |torch - onnx| on a random step = {diff:.2e}")
    if diff > 1e-6:
        fail(f"exported step differs from the torch model by {diff:.2e}")


@app.command("record-trials")
def record_trials(
    out: Path = typer.Option(..., "--out", help="Folder for trial_00.npz, trial_01.npz, ..."),
    participant: int = typer.Option(1, "--participant", help="Simulated participant seed."),
    n: int = typer.Option(10, "--n", help="Number of assembly trials."),
    arm: str = typer.Option("light", "--arm", help=f"Arm backend: {ARM_NAMES_HELP}."),
    seed_base: int = typer.Option(2_000_000, "--seed-base", help="Trial i uses env.reset(seed=seed_base + i)."),
) -> None:
    """Record a simulated participant's EMG, angles and force during assembly trials (test data of a force model).

    The reference follower controls the robot on the true-force path, so the trials do not depend on
    any force model; use the files with `force compare --task-trials` or `force evaluate`.
    """
    from myocollab.data.io import write_recording
    from myocollab.experiments.calibration import record_task_trials
    from myocollab.sim.participant import available_arms

    if n < 1:
        fail(f"--n must be >= 1, got {n}")
    if arm not in available_arms():
        fail(f"--arm {escape(arm)}: unknown backend; available: {', '.join(available_arms())}")
    with console.status(f"recording {n} assembly trials of participant {participant}"):
        recs = record_task_trials(participant, n, arm=arm, seed_base=seed_base)
    for i, rec in enumerate(recs):
        write_recording(rec, out / f"trial_{i:02d}.npz")
    ok = sum(bool(r.meta["trial"]["success"]) for r in recs)
    console.print(f"wrote {n} trials to {escape(str(out))} ({ok} assembled; {sum(r.duration_s for r in recs):.0f} s)")
