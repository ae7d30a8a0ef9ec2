"""`myocollab assembly compare` refuses bad force-model options before any training."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from control_fakes import captured_compare as _captured_compare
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


def test_participants_takes_n_or_a_list(monkeypatch: Any, tmp_path: Path) -> None:
    from myocollab.experiments.assembly_compare import participant_list

    res, seen = _captured_compare(monkeypatch, tmp_path, "--participants", "3")
    assert res.exit_code == 0, res.output
    assert seen["participants"] == 3 and participant_list(3) == [1, 2, 3]
    res, seen = _captured_compare(monkeypatch, tmp_path, "--participants", "4, 5,6", "--controllers", "ADC")
    assert res.exit_code == 0, res.output
    assert seen["participants"] == [4, 5, 6]
    res, seen = _captured_compare(monkeypatch, tmp_path, "--participants", "5,", "--controllers", "ADC")
    assert res.exit_code == 0 and seen["participants"] == [5]
    # a force model per listed participant
    res, _ = _captured_compare(monkeypatch, tmp_path, "--participants", "4,5", "--force-model", str(tmp_path))
    assert res.exit_code == 2 and "one model per participant (2: [4, 5])" in res.output


@pytest.mark.parametrize(("arg", "msg"), [("a", "expected N or a comma-separated list"), ("4,x", "expected N"),
                                          ("4,4", "listed twice"), ("0,2", "integer >= 1"), (",", "is empty"),
                                          ("-2", ">= 1")])
def test_bad_participants_are_refused(tmp_path: Path, arg: str, msg: str) -> None:
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "o"), "--participants", arg])
    assert res.exit_code == 2 and "--participants" in res.output and msg in res.output
    assert not (tmp_path / "o").exists()


def test_participant_list_validation() -> None:
    from myocollab.experiments.assembly_compare import participant_list

    assert participant_list([4, 5, 6]) == [4, 5, 6] and participant_list(1) == [1]
    for bad, msg in ((0, ">= 1"), ([], "empty"), ([2, 2], "twice"), ([1.5], "integer"), (True, "an int")):
        with pytest.raises(ValueError, match=msg):
            participant_list(bad)  # type: ignore[arg-type]


def test_controllers_are_honoured_for_table5(monkeypatch: Any, tmp_path: Path) -> None:
    from myocollab.cli.control import TABLE4_DEFAULT
    from myocollab.experiments.assembly_compare import TABLE5_CONTROLLERS

    res, seen = _captured_compare(monkeypatch, tmp_path, "--participants", "3", "--controllers", "proposed")
    assert res.exit_code == 0, res.output
    assert seen["include"] == ["proposed"] and seen["table5_controllers"] == ["proposed"]
    res, seen = _captured_compare(monkeypatch, tmp_path, "--participants", "3")  # not given: the tables' defaults
    assert seen["include"] == list(TABLE4_DEFAULT) and seen["table5_controllers"] == list(TABLE5_CONTROLLERS)
    res, _ = _captured_compare(monkeypatch, tmp_path, "--controllers", " , ")
    assert res.exit_code == 2 and "no controller named" in res.output


def test_table5_of_listed_participants_runs_only_the_named_controllers(tmp_path: Path) -> None:
    from myocollab.experiments.assembly_compare import run_assembly_compare

    res = run_assembly_compare(tmp_path / "r", trials=1, participants=[2, 3], budget="smoke", include=["ADC"],
                               table5_controllers=["ADC"])
    assert list(res["participants"]) == ["2", "3"] and res["protocol"]["participants"] == [2, 3]
    assert all(list(p["controllers"]) == ["ADC"] for p in res["participants"].values())
    assert [p["participant_seed"] for p in res["participants"].values()] == [2, 3]
    md = (tmp_path / "r" / "assembly_compare.md").read_text()
    assert "Table 4" not in md and "| 2 (seed 2) | ADC |" in md and "| 3 (seed 3) | ADC |" in md


def test_cli_deadband_down_sets_the_onset_and_is_refused_alone_or_bad(tmp_path: Path, monkeypatch: Any) -> None:
    from myocollab.control.deadband import DescentDeadband

    res, seen = _captured_compare(monkeypatch, tmp_path, "--controllers", "ADC", "--descent-deadband", "3",
                                  "--deadband-down", "2.5")
    assert res.exit_code == 0, res.output
    assert seen["descent_deadband"] == DescentDeadband(3.0, down_n=2.5)
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "a"), "--deadband-down", "2.5"])
    assert res.exit_code == 2 and "--deadband-down" in res.output and "--descent-deadband" in res.output
    res = CliRunner().invoke(app, ["assembly", "compare", "--out", str(tmp_path / "a"), "--descent-deadband", "3",
                                   "--deadband-down", "0"])
    assert res.exit_code == 2 and "--deadband-down" in res.output and "down_n" in res.output
    assert not (tmp_path / "a").exists()
