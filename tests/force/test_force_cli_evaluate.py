"""`myocollab force evaluate` prints its table; files only with --json."""

from __future__ import annotations

from pathlib import Path

from force_testdata import synthetic_recording
from typer.testing import CliRunner

from myocollab.cli import app
from myocollab.data.io import write_recording

FEAT = ["--rms-window", "16", "--lpf-zeta", "0.05", "--no-denoise"]


def test_evaluate_prints_the_table_without_json(tmp_path: Path) -> None:
    tr = write_recording(synthetic_recording(6, 0), tmp_path / "train.npz")
    te = write_recording(synthetic_recording(3, 1), tmp_path / "test.npz")
    runner = CliRunner()
    res = runner.invoke(app, ["force", "train", "--data", str(tr), "--model", "fos", "--out", str(tmp_path / "m"), *FEAT])
    assert res.exit_code == 0, res.output
    before = set(tmp_path.iterdir())
    res = runner.invoke(app, ["force", "evaluate", "--model", str(tmp_path / "m"), "--data", str(te)])
    assert res.exit_code == 0, res.output
    for word in ("axis", "median", "RMSE", "NRMSE"):
        assert word in res.output
    assert [line.split()[1] for line in res.output.splitlines() if line.split()[1:2] in (["x"], ["y"], ["z"])] == [
        "x", "y", "z"
    ]
    assert "wrote" not in res.output
    assert set(tmp_path.iterdir()) == before  # nothing written without --json
