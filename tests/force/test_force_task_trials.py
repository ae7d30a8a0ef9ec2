"""Force error on task trials, validation-only hyperparameter choice, trial recording, calibration."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from force_testdata import small_feature_config, synthetic_recording
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.data.io import read_recording, write_recording
from myocollab.experiments.force_compare import run_force_compare

TINY = dict(hidden_size=8, graph_dim=3, aga_hidden=6, window_s=0.5, stride_s=0.5, patience_epochs=5)


def test_extra_test_sets_and_grid_selection(tmp_path: Path) -> None:
    train, test = synthetic_recording(8, 0), synthetic_recording(3, 1)
    trials = [synthetic_recording(2.0, 10 + i) for i in range(2)]
    grid = [{"learning_rate": 3e-3}, {"learning_rate": 1e-9}]  # the second cannot learn in 2 epochs
    res = run_force_compare(train, test, tmp_path, seeds=(0, 1), models=("lstm", "ridge"), epochs=2,
                            hyperparameters={"lstm": TINY, "ridge": {"products": False}}, feature_config=small_feature_config(), figures=False,
                            extra_tests={"task": trials}, skip_s=0.5, hp_grid=grid)
    sel = res["hp_selection"]["lstm"]
    assert len(sel["tried"]) == 2 and sel["chosen"] == {"learning_rate": 3e-3}
    assert "ridge" not in res["hp_selection"]  # deterministic models pick their penalty on validation themselves
    assert res["models"]["lstm"]["hyperparameters"]["learning_rate"] == 3e-3
    task = res["models"]["lstm"]["sets"]["task"]
    assert len(task["per_seed"]) == 2 and task["summary"]["x"]["mean_error"]["n"] == 2
    assert len(res["models"]["ridge"]["sets"]["task"]["per_seed"]) == 1
    # the pooled task metric equals the metric over both trials' predictions after the skipped 0.5 s
    from myocollab.force import load_model
    from myocollab.force.metrics import axis_metrics

    est = load_model(tmp_path / "models" / "ridge")
    t, p = [], []
    for r in trials:
        mi = est.normalised_inputs(r, need_force=True)[0]
        keep = mi.t >= mi.t[0] + 0.5
        t.append(mi.force[keep])
        p.append(est.predict(r).force[keep])
    m = axis_metrics(np.concatenate(t), np.concatenate(p), ("x", "y", "z"))
    assert res["models"]["ridge"]["sets"]["task"]["per_seed"][0]["y"]["mean_error"] == pytest.approx(m["y"]["mean_error"])
    assert (tmp_path / "table3_task.md").read_text().count("| Ridge") == 3
    assert "on 'task'" in (tmp_path / "table3_task.md").read_text()
    assert res["sets"]["task"]["n_recordings"] == 2 and res["sets"]["task"]["winner"]["ranking"]


@pytest.mark.slow
def test_cli_compare_with_task_trials_and_bad_grid(tmp_path: Path) -> None:
    tr = write_recording(synthetic_recording(8, 0), tmp_path / "train.npz")
    te = write_recording(synthetic_recording(3, 1), tmp_path / "test.npz")
    t1 = write_recording(synthetic_recording(2, 5), tmp_path / "t1.npz")
    feat = ["--rms-window", "16", "--lpf-zeta", "0.05", "--no-denoise"]
    runner = CliRunner()
    res = runner.invoke(app, ["force", "compare", "--train", str(tr), "--test", str(te), "--out", str(tmp_path / "c"),
                              "--models", "fos", "--seeds", "1", "--task-trials", str(t1), "--skip-s", "0.2", *feat])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "c" / "table3_task.md").is_file()
    bad = runner.invoke(app, ["force", "compare", "--train", str(tr), "--test", str(te), "--out", str(tmp_path / "d"),
                              "--models", "ridge", "--hp-grid", "{not json", *feat])
    assert bad.exit_code == 2 and "--hp-grid" in bad.output


@pytest.mark.slow
def test_record_trials_cli_writes_trials(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["force", "record-trials", "--out", str(tmp_path), "--participant", "1", "--n", "1"])
    assert res.exit_code == 0, res.output
    rec = read_recording(tmp_path / "trial_00.npz")
    assert rec.emg.shape[1] == 6 and rec.angles is not None and rec.force is not None
    assert rec.meta["protocol"] == "assembly_trial" and rec.duration_s > 10
    bad = CliRunner().invoke(app, ["force", "record-trials", "--out", str(tmp_path / "x"), "--n", "0"])
    assert bad.exit_code == 2


def test_calibrate_participant_warns_when_the_task_is_not_covered(tmp_path: Path) -> None:
    from myocollab.experiments.calibration import calibrate_participant

    with pytest.warns(UserWarning, match=r"% of the task's samples lie outside"):
        cal = calibrate_participant(1, tmp_path, seconds=3.0, model="ridge", hyperparameters={"products": False})  # 4 s cannot cover the task
    assert cal.warning is not None and cal.coverage["angles"]["outside_any"] > 0.2
    assert (tmp_path / "model" / "config.json").is_file() and (tmp_path / "calibration.npz").is_file()
    doc = json.loads(json.dumps(cal.to_dict()))
    assert doc["protocol"] == "workstation" and doc["seconds"] == 3.0


def test_calibration_with_rehearsal_trials_trains_on_the_session_and_the_trials(tmp_path: Path) -> None:
    """``rehearsal_trials``: follower trials on seeds REHEARSAL_SEED_BASE + i are written beside the
    session and the model is the one fitted on both; bad counts are refused before anything is written."""
    from myocollab.experiments.calibration import (
        REHEARSAL_SEED_BASE,
        TASK_TRIAL_SEED_BASE,
        calibrate_participant,
        record_task_trials,
    )
    from myocollab.force import make_estimator
    from myocollab.force.base import ForceEstimator

    hp = {"products": False}
    with pytest.warns(UserWarning):
        cal = calibrate_participant(1, tmp_path / "r", seconds=3.0, model="ridge", hyperparameters=hp, rehearsal_trials=1)
    with pytest.warns(UserWarning):
        plain = calibrate_participant(1, tmp_path / "p", seconds=3.0, model="ridge", hyperparameters=hp)
    assert cal.data_files == [tmp_path / "r" / "calibration.npz", tmp_path / "r" / "rehearsal.npz"]
    assert plain.data_files == [tmp_path / "p" / "calibration.npz"] and plain.rehearsal_trials == 0
    session, reh = (read_recording(f) for f in cal.data_files)
    trial = record_task_trials(1, 1, seed_base=REHEARSAL_SEED_BASE)[0]
    np.testing.assert_array_equal(reh.emg, trial.emg)
    np.testing.assert_array_equal(reh.force, trial.force)
    assert REHEARSAL_SEED_BASE not in (1_000_000, TASK_TRIAL_SEED_BASE) and abs(cal.rehearsal_s - trial.duration_s) < 1e-9
    np.testing.assert_array_equal(session.emg, read_recording(plain.data_files[0]).emg)  # the same session
    both = make_estimator("ridge", **hp).fit([session, reh])
    test = trial
    np.testing.assert_allclose(ForceEstimator.load(cal.model_dir).predict(test).force, both.predict(test).force, atol=1e-9)
    assert cal.coverage["angles"]["outside_any"] < plain.coverage["angles"]["outside_any"]  # the trials' postures
    doc = json.loads(json.dumps(cal.to_dict()))
    assert doc["rehearsal_trials"] == 1 and doc["data_files"][1].endswith("rehearsal.npz")
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="rehearsal_trials must be an integer >= 0"):
            calibrate_participant(1, tmp_path / "bad", seconds=3.0, model="ridge", rehearsal_trials=bad)  # type: ignore[arg-type]
    assert not (tmp_path / "bad").exists()


def test_assembly_compare_rehearsal_trials_refusals(tmp_path: Path) -> None:
    runner = CliRunner()
    for extra, msg in ((["--force-path", "estimated", "--rehearsal-trials", "-1"], "--rehearsal-trials must be >= 0"),
                       (["--rehearsal-trials", "2"], "needs --force-path estimated without --force-model"),
                       (["--rehearsal-trials", "2", "--force-model", str(tmp_path)],
                        "needs --force-path estimated without --force-model")):
        res = runner.invoke(app, ["assembly", "compare", "--out", str(tmp_path / "o"), *extra])
        assert res.exit_code == 2 and msg in res.output, res.output
    assert not (tmp_path / "o").exists()


def test_assembly_compare_force_path_refusals(tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["assembly", "compare", "--out", str(tmp_path / "a"), "--force-path", "guess"])
    assert res.exit_code == 2 and "--force-path" in res.output
    res = runner.invoke(app, ["assembly", "compare", "--out", str(tmp_path / "b"), "--force-path", "true",
                              "--force-model", str(tmp_path)])
    assert res.exit_code == 2 and "--force-path estimated" in res.output
    res = runner.invoke(app, ["assembly", "compare", "--out", str(tmp_path / "c"), "--arm", "wooden"])
    assert res.exit_code == 2 and "--arm" in res.output
    assert not (tmp_path / "a").exists() and not (tmp_path / "c").exists()


@pytest.mark.slow
def test_assembly_compare_calibrates_each_participant_on_the_estimated_path(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path), "--force-path", "estimated",
                                   "--calibration-s", "20", "--controllers", "ADC", "--trials", "1",
                                   "--train-budget", "smoke"])
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "assembly_compare.json").read_text())
    assert doc["participants"]["1"]["force_path"].startswith("estimated")
    assert (tmp_path / "calibration" / "participant_1" / "model" / "config.json").is_file()
    assert "n_stop_estimated_force" in doc["participants"]["1"]["controllers"]["ADC"]["summary"]
    assert doc["protocol"]["calibration"] == {"seconds": 20.0}  # the non-default calibration option, recorded


def test_assembly_compare_passes_rehearsal_trials_to_every_calibration_and_records_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The CLI's plumbing (calibration, further seeds and run replaced by recorders: no simulation)."""
    import myocollab.experiments.assembly_compare as ac
    import myocollab.experiments.calibration as calib
    import myocollab.experiments.force_ensemble as fe
    import myocollab.force.ensemble as ens

    seen: dict[str, list] = {"cal": [], "seeds": [], "run": []}

    def fake_calibrate(p: int, out_dir: Path, **kw: object) -> calib.Calibration:
        seen["cal"].append((p, kw["rehearsal_trials"]))
        files = [Path(out_dir) / "calibration.npz", Path(out_dir) / "rehearsal.npz"]
        return calib.Calibration(p, "light", Path(out_dir) / "model", "workstation", 600.0,
                                 {"angles": {"outside_any": 0.1}}, None, 1.0, 2.0, {}, 4, 100.0, files)

    def fake_seeds(base: Path, files: object, seeds: object, out: Path) -> tuple[list, list]:
        seen["seeds"].append(files)
        return [Path(out) / f"model_seed{s}" for s in seeds], [1.0 for _ in seeds]  # type: ignore[attr-defined]

    def fake_run(out: Path, **kw: object) -> dict:
        seen["run"].append(kw["calibration"])
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "assembly_compare.md").write_text("ok\n")
        return {"wall_seconds": 0.0}

    monkeypatch.setattr(calib, "calibrate_participant", fake_calibrate)
    monkeypatch.setattr(fe, "fit_seed_members", fake_seeds)
    monkeypatch.setattr(ens, "ensemble_factory", lambda members, fs_hz=None: None)  # where the CLI imports it from
    monkeypatch.setattr(ac, "run_assembly_compare", fake_run)
    args = ["assembly", "compare", "--out", str(tmp_path / "o"), "--force-path", "estimated", "--participants", "2"]
    res = CliRunner().invoke(app, [*args, "--rehearsal-trials", "4", "--calibration-seeds", "2"])
    assert res.exit_code == 0, res.output
    assert seen["cal"] == [(1, 4), (2, 4)] and "4 rehearsal trials (100 s)" in res.output
    assert [[Path(f).name for f in fs] for fs in seen["seeds"]] == [["calibration.npz", "rehearsal.npz"]] * 2
    assert seen["run"] == [{"seeds": 2, "rehearsal_trials": 4, "rehearsal_seed_base": calib.REHEARSAL_SEED_BASE}]
    res = CliRunner().invoke(app, args)  # the defaults: nothing recorded (default results keep their exact JSON)
    assert res.exit_code == 0, res.output
    assert seen["cal"][-2:] == [(1, 0), (2, 0)] and seen["run"][-1] == {}


def test_assembly_compare_records_the_saved_force_models_per_participant(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--force-model`` folders (one value per participant, ``A,B`` an ensemble) reach ``protocol.calibration``."""
    import myocollab.cli.control as cc
    import myocollab.experiments.assembly_compare as ac

    runs: list = []

    def fake_run(out: Path, **kw: object) -> dict:
        runs.append((kw["participants"], kw["calibration"]))
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "assembly_compare.md").write_text("ok\n")
        return {"wall_seconds": 0.0}

    monkeypatch.setattr(cc, "_force_source_factory", lambda p, rig=None: None)  # no model loaded: plumbing only
    monkeypatch.setattr(ac, "run_assembly_compare", fake_run)
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "o"), "--participants", "4,6",
                                   "--force-model", "m/p4/seed0, m/p4/seed1", "--force-model", "m/p6/seed0"])
    assert res.exit_code == 0, res.output
    assert runs == [([4, 6], {"force_models": {"4": ["m/p4/seed0", "m/p4/seed1"], "6": ["m/p6/seed0"]}})]


def test_record_rehearsal_refuses_a_bad_count_and_calibration_record_keeps_only_non_defaults() -> None:
    from myocollab.experiments.calibration import CALIBRATION_S, calibration_record, record_rehearsal

    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="n_trials must be an integer >= 1"):
            record_rehearsal(1, bad)  # type: ignore[arg-type]
    assert calibration_record() == {} and calibration_record(seconds=CALIBRATION_S, seeds=1, rehearsal_trials=0) == {}
    assert calibration_record(seconds=20, protocol="free_guiding") == {"seconds": 20.0, "protocol": "free_guiding"}
    assert calibration_record(force_models={}) == {}
    assert calibration_record(force_models={2: [Path("a/m0"), "a/m1"]}) == {"force_models": {"2": ["a/m0", "a/m1"]}}


def test_run_assembly_compare_records_the_calibration_only_when_given(tmp_path: Path) -> None:
    from myocollab.experiments.assembly_compare import run_assembly_compare

    rec = {"rehearsal_trials": 2, "rehearsal_seed_base": 3_000_000}
    res = run_assembly_compare(tmp_path / "c", trials=1, budget="smoke", include=["ADC"], calibration=rec)
    assert res["protocol"]["calibration"] == rec
    assert json.loads((tmp_path / "c" / "assembly_compare.json").read_text())["protocol"]["calibration"] == rec
    res = run_assembly_compare(tmp_path / "d", trials=1, budget="smoke", include=["ADC"])
    assert "calibration" not in res["protocol"]  # the default: the JSON as before
