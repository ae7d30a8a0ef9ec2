"""`myocollab force ...` commands and the comparison protocol on a tiny budget."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from force_testdata import small_feature_config, synthetic_recording
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.data.io import write_recording
from myocollab.experiments.force_compare import PAPER_TABLE2, PAPER_TABLE3, run_force_compare

FEAT = ["--rms-window", "16", "--lpf-zeta", "0.05", "--no-denoise"]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("force_cli")
    tr = write_recording(synthetic_recording(8, 0), d / "train.npz")
    te = write_recording(synthetic_recording(4, 1), d / "test.npz")
    return tr, te


def test_train_evaluate_export(files: tuple[Path, Path], tmp_path: Path) -> None:
    tr, te = files
    runner = CliRunner()
    res = runner.invoke(app, ["force", "train", "--data", str(tr), "--model", "aga-tgnn", "--out", str(tmp_path / "m"),
                              "--epochs", "2", "--seed", "1", "--hp", "hidden_size=8", *FEAT])
    assert res.exit_code == 0, res.output
    cfg = json.loads((tmp_path / "m" / "config.json").read_text())
    assert cfg["hyperparameters"]["hidden_size"] == 8 and cfg["hyperparameters"]["seed"] == 1
    res = runner.invoke(app, ["force", "evaluate", "--model", str(tmp_path / "m"), "--data", str(te),
                              "--json", str(tmp_path / "eval.json")])
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "eval.json").read_text())
    assert set(doc["axes"]) == {"x", "y", "z"}
    assert set(doc["axes"]["x"]) == {"median_error", "mean_error", "max_error", "rmse", "r2", "nrmse"}
    pred = np.load(tmp_path / "eval_predictions.npz")
    assert pred["force_pred"].shape == (400, 3)  # 4 s at 100 Hz
    assert (tmp_path / "eval_predictions.csv").read_text().startswith("t,fx_true")
    res = runner.invoke(app, ["force", "export", "--model", str(tmp_path / "m")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "m" / "step.onnx").is_file()


def test_cli_errors_exit_2(files: tuple[Path, Path], tmp_path: Path) -> None:
    tr, te = files
    runner = CliRunner()
    res = runner.invoke(app, ["force", "train", "--data", str(tr), "--model", "cnn", "--out", str(tmp_path / "m")])
    assert res.exit_code == 2 and "unknown force model" in res.output
    res = runner.invoke(app, ["force", "evaluate", "--model", str(tmp_path / "none"), "--data", str(te),
                              "--json", str(tmp_path / "e.json")])
    assert res.exit_code == 2 and "does not exist" in res.output
    res = runner.invoke(app, ["force", "train", "--data", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "m")])
    assert res.exit_code == 2
    res = runner.invoke(app, ["force", "train", "--data", str(tr), "--out", str(tmp_path / "m"), "--model-rate", "70"])
    assert res.exit_code == 2 and "whole multiple" in res.output
    other = write_recording(synthetic_recording(3, 2, n_channels=5), tmp_path / "five.npz")
    res = runner.invoke(app, ["force", "train", "--data", str(tr), "--model", "fos", "--out", str(tmp_path / "f"), *FEAT])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["force", "evaluate", "--model", str(tmp_path / "f"), "--data", str(other),
                              "--json", str(tmp_path / "e.json")])
    assert res.exit_code == 2 and "EMG channels" in res.output
    assert not (tmp_path / "e.json").exists()


def test_run_force_compare_writes_tables_and_figures(tmp_path: Path) -> None:
    train, test = synthetic_recording(8, 0), synthetic_recording(3, 1)
    hp = {m: dict(hidden_size=6, graph_dim=2, aga_hidden=6, window_s=1.0) for m in ("aga-tgnn", "lstm")}
    hp["fos"] = dict(max_terms=6, lags=(0,))
    res = run_force_compare(train, test, tmp_path, seeds=(0, 1), models=("aga-tgnn", "fos", "lstm"),
                            epochs=2, hyperparameters=hp, feature_config=small_feature_config())
    assert res["models"]["aga-tgnn"]["seeds"] == [0, 1] and res["models"]["fos"]["seeds"] == [0]
    s = res["models"]["aga-tgnn"]["summary"]["x"]["mean_error"]
    per = [r["x"]["mean_error"] for r in res["models"]["aga-tgnn"]["per_seed"]]
    assert s["mean"] == pytest.approx(np.mean(per)) and s["std"] == pytest.approx(np.std(per))
    for f in ("table2.md", "table2.csv", "table3.json", "force_compare.json", "fig9_ablation_curves.png",
              "fig10_baseline_curves.png", "fig11_error_boxplots.png", "adjacency_aga-tgnn.png",
              "models/aga-tgnn/weights.pt", "predictions_fos.npz"):
        assert (tmp_path / f).is_file(), f
    t3 = json.loads((tmp_path / "table3.json").read_text())
    row = next(r for r in t3 if r["model"] == "FOS" and r["axis"] == "y")
    assert row["paper_mean_error"] == PAPER_TABLE3["fos"]["y"][1]
    assert "Paper" in (tmp_path / "table2.md").read_text()
    assert res["winner"]["by_mean_abs_error"] in res["models"]
    with pytest.raises(ValueError, match="unknown models"):
        run_force_compare(train, test, tmp_path, models=("svm",))


def test_paper_tables_are_complete() -> None:
    assert set(PAPER_TABLE2) == {"aga-tgnn", "fixed-tgnn", "lstm-only"}
    assert set(PAPER_TABLE3) == {"aga-tgnn", "fos", "lstm", "deep-lstm"}
    assert PAPER_TABLE3["deep-lstm"]["x"] == (2.082, 2.854, 12.191)
    assert all(len(v) == 3 for t in (PAPER_TABLE2, PAPER_TABLE3) for m in t.values() for v in m.values())


def test_per_file_protocol_splits_each_recording_and_aggregates(tmp_path: Path) -> None:
    from myocollab.experiments.force_compare import run_force_compare_per_file

    recs = [synthetic_recording(6, s, n_channels=4, n_angles=0, n_forces=1).with_meta(source=f"f{s}.npz")
            for s in (0, 1)]
    doc = run_force_compare_per_file(recs, tmp_path, test_fraction=0.3, seeds=(0,), models=("fos",),
                                     feature_config=small_feature_config())
    assert doc["files"] == ["f0", "f1"]
    per = [doc["per_file"][f]["fos"]["force1"]["mean_error"] for f in doc["files"]]
    assert doc["summary"]["fos"]["force1"]["mean_error"]["mean"] == pytest.approx(np.mean(per))
    assert doc["wins"] == {"fos": 2}
    # each file's test part is its last 30 %: 1.8 s -> 180 model steps
    assert np.load(tmp_path / "f0" / "predictions_fos.npz")["force_pred"].shape == (180, 1)
    assert (tmp_path / "force_compare_per_file.md").is_file()
