"""The assembly comparison: statistics, tables, figures and a smoke run on the real environment."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from myocollab.experiments.assembly_compare import (
    PAPER_TABLE4,
    TrialResult,
    mean_ci,
    run_assembly_compare,
    summarise,
    table_csv,
    table_markdown,
)

torch.set_num_threads(1)


def _tr(name: str, i: int, ok: bool, comfort: float) -> TrialResult:
    return TrialResult(name, i, i, comfort, 0.9, 18.0 + i if ok else None, 0.5, ok, not ok, 20.0, 0.9, 5.0)


def test_mean_ci_by_hand() -> None:
    s = mean_ci([1.0, 2.0, 3.0])
    assert s["mean"] == pytest.approx(2.0) and s["std"] == pytest.approx(1.0)
    # t_{0.975, 2} = 4.302653 ; half width = 4.302653 / sqrt(3)
    assert s["ci_high"] - 2.0 == pytest.approx(4.302653 / np.sqrt(3), rel=1e-5)
    assert mean_ci([])["mean"] is None
    one = mean_ci([5.0])
    assert one["mean"] == 5.0 and one["ci_low"] is None
    assert mean_ci([1.0, None, float("nan"), 3.0])["n"] == 2  # type: ignore[list-item]


def test_summary_uses_successful_trials_for_time_and_error() -> None:
    res = [_tr("x", 0, True, 1.0), _tr("x", 1, True, 1.2), _tr("x", 2, False, 0.5)]
    s = summarise(res)
    assert s["success_rate"]["mean"] == pytest.approx(2 / 3)
    assert s["time_s"]["n"] == 2 and s["time_s"]["mean"] == pytest.approx(18.5)
    assert s["comfort"]["n"] == 3 and s["comfort"]["mean"] == pytest.approx(0.9)
    assert s["n_safety_stop"] == 1


def test_tables_show_ours_beside_the_paper() -> None:
    summ = summarise([_tr("ADC", 0, True, 1.0), _tr("ADC", 1, True, 1.1)])
    result = {
        "protocol": {"trials": 2},
        "participants": {"1": {"participant_seed": 1, "force_path": "true force + sensor noise",
                               "controllers": {"ADC": {"summary": summ}}}},
    }
    md = table_markdown(result)
    assert "| Collaborative comfort (Eq. 13) | 1.05 ± 0.07" in md
    assert f"({PAPER_TABLE4['ADC']['comfort']:g})" in md and "(93.3%)" in md
    rows = table_csv(result).strip().splitlines()
    assert rows[0].startswith("participant,controller,metric")
    assert len(rows) == 1 + 5


def test_validation_errors() -> None:
    with pytest.raises(ValueError, match="trials"):
        run_assembly_compare("/tmp/unused", trials=0)
    with pytest.raises(ValueError, match="participants"):
        run_assembly_compare("/tmp/unused", participants=0)
    with pytest.raises(ValueError, match="force-source factories"):
        run_assembly_compare("/tmp/unused", participants=2, force_source_factories=[None])
    with pytest.raises(ValueError, match="budget"):
        run_assembly_compare("/tmp/unused", budget="huge")
    with pytest.raises(ValueError, match="unknown controller"):
        run_assembly_compare("/tmp/unused", include=["PID"])


@pytest.mark.slow
def test_smoke_compare_on_the_assembly_env(tmp_path: Path) -> None:
    r = run_assembly_compare(tmp_path, trials=2, budget="smoke", include=["ADC", "GPRIL", "ablation"])
    p1 = r["participants"]["1"]["controllers"]
    assert set(p1) == {"ADC", "GPRIL", "ablation"}
    for c in p1.values():
        assert len(c["trials"]) == 2
        assert 0.0 <= c["summary"]["success_rate"]["mean"] <= 1.0
    on_disk = json.loads((tmp_path / "assembly_compare.json").read_text())
    assert on_disk["protocol"]["trials"] == 2
    assert (tmp_path / "figure13.png").stat().st_size > 0
    assert (tmp_path / "assembly_compare.md").read_text().startswith("### Table 4")
    # the same seeds give the same trials
    r2 = run_assembly_compare(tmp_path / "again", trials=2, budget="smoke", include=["ADC"])
    assert r2["participants"]["1"]["controllers"]["ADC"]["trials"] == p1["ADC"]["trials"]


def test_cli_rejects_bad_options(tmp_path: Path) -> None:
    from myocollab.cli import app

    runner = CliRunner()
    res = runner.invoke(app, ["assembly", "compare", "--out", str(tmp_path), "--controllers", "ADC,PID"])
    assert res.exit_code == 2 and "PID" in res.output
    res = runner.invoke(app, ["assembly", "compare", "--out", str(tmp_path), "--train-budget", "huge"])
    assert res.exit_code == 2
    res = runner.invoke(app, ["control", "train", "--out", str(tmp_path), "--force-model", str(tmp_path / "nope")])
    assert res.exit_code == 2 and "does not exist" in res.output
    res = runner.invoke(app, ["control", "plot", "--run", str(tmp_path)])
    assert res.exit_code == 2 and "curves.json" in res.output


def test_figure12_from_curves(tmp_path: Path) -> None:
    from myocollab.report.control import plot_reward_curves

    curves = {"pretrain_reward": list(np.linspace(-1, 2, 300)), "task_mean_reward": [1.0, 1.5, 1.8, 2.1], "demo_reward_level": 2.0}
    (tmp_path / "curves.json").write_text(json.dumps(curves))
    out = plot_reward_curves(tmp_path / "curves.json", tmp_path / "fig.png")
    assert out.stat().st_size > 1000


def test_probe_controllers_are_sanitised_controllers() -> None:
    from myocollab.experiments.reward_probe import probe_controllers
    from myocollab.interfaces import Controller

    makers = probe_controllers(gains_mm_s_n=(1.0, 5.0))
    assert set(makers) == {"zero speed", "bang-bang 0.02 sign(F)", "proportional 1 mm/s per N", "proportional 5 mm/s per N"}
    f = np.array([5.0, -40.0, np.nan])
    for make in makers.values():
        c = make(0.0)
        assert isinstance(c, Controller)
        np.testing.assert_array_equal(c.act(f, np.zeros(3)), np.zeros(3))  # NaN -> no motion
    np.testing.assert_allclose(makers["proportional 1 mm/s per N"](0.0).act(np.array([5.0, -40.0, 0.0]), np.zeros(3)),
                               [0.005, -0.02, 0.0])
    noisy = makers["zero speed"](0.1)
    a = [noisy.act(np.zeros(3), np.zeros(3)) for _ in range(200)]
    assert 0.0015 < np.std(a) < 0.0025  # 0.1 v_max = 2 mm/s on every axis
    noisy.reset()
    np.testing.assert_array_equal(noisy.act(np.zeros(3), np.zeros(3)), a[0])  # reset restarts the noise


def test_reward_probe_scores_each_reading_on_the_same_motion() -> None:
    from myocollab.experiments.reward_probe import probe_controllers, probe_markdown, reward_probe
    from myocollab.skill.reward import PAPER_READING, SLIDING20_READING

    makers = probe_controllers(gains_mm_s_n=(5.0,))
    rows = reward_probe({"zero speed": makers["zero speed"]}, modes=("pretrain",), noise_levels=(0.0,),
                        readings=(PAPER_READING, SLIDING20_READING))
    assert [r["reading"] for r in rows] == ["cumulative-pooled", "window20-per-axis"]
    assert rows[0]["cycles"] == rows[1]["cycles"] == 600
    # zero speed: neutral comfort (no motion), V_cnt = 0 < V_imt so R_V = 1.5 - 0.5 h_P in [1, 2], and the
    # C2 penalty (2) on every axis: the reward lies in [0, 1] whatever the reading
    for r in rows:
        assert 0.0 <= r["reward_mean"] <= 1.0
    md = probe_markdown(rows, "myocollab assembly reward-probe")
    assert "Command: `myocollab assembly reward-probe`" in md and "| zero speed | " in md
