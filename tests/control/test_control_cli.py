"""`myocollab assembly compare` refuses bad force-model options before any training."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from myocollab.cli import app


def test_force_model_count_must_match_participants(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "o"), "--participants", "2",
                                   "--force-model", str(tmp_path)])
    assert res.exit_code == 2
    assert "one model per participant" in res.output
    assert not (tmp_path / "o").exists()


def test_foreign_force_model_folder_is_refused(tmp_path: Path) -> None:
    bogus = tmp_path / "not_a_model"
    bogus.mkdir()
    (bogus / "config.json").write_text("{}")
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "o"), "--force-model", str(bogus)])
    assert res.exit_code == 2
    assert "--force-model" in res.output and "not_a_model" in res.output
    assert not (tmp_path / "o").exists()


def test_bad_reward_window_and_participants_are_refused(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "o"), "--reward-window", "abc"])
    assert res.exit_code == 2 and "reward-window" in res.output and "'abc'" in res.output
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "o"), "--participants", "0"])
    assert res.exit_code == 2 and "--participants must be >= 1" in res.output
    res = CliRunner().invoke(app, ["assembly", "reward-probe", "--gains", "x"])
    assert res.exit_code == 2 and "--gains/--noise" in res.output
    res = CliRunner().invoke(app, ["control", "train", "--out", str(tmp_path / "t"), "--variant", "magic"])
    assert res.exit_code == 2 and "--variant" in res.output
    assert not (tmp_path / "o").exists() and not (tmp_path / "t").exists()  # nothing half-written
