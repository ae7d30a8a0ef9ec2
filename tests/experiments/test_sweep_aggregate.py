"""Aggregation over participants against hand-computed statistics (made-up cell results)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from myocollab.sweep.aggregate import FORCE_METRICS, aggregate
from myocollab.sweep.cache import CellCache
from myocollab.sweep.cells import CellOutput, expand_cells
from myocollab.sweep.config import parse_sweep_config

DOC: dict[str, Any] = {
    "sweep": {"name": "hand", "seeds": [0, 1]},
    "participants": [{"seeds": [1, 2]}],
    "force": {"models": ["fos", "lstm"]},
    "control": {"controllers": ["ADC"], "trials": 2},
}
#: mean_error on every axis: (participant seed, model, training seed) -> N
MEAN_ERR = {(1, "lstm", 0): 1.0, (1, "lstm", 1): 3.0, (2, "lstm", 0): 4.0, (2, "lstm", 1): 6.0,
            (1, "fos", None): 2.0, (2, "fos", None): 2.5}
T_975_1 = 12.706204736174705  # Student t, 97.5 % quantile, 1 degree of freedom


def _trial(i: int, success: bool, comfort: float) -> dict[str, Any]:
    return {"controller": "ADC", "trial": i, "seed": 1_000_000 + i, "comfort": comfort, "smoothness": 1.0,
            "time_s": 18.0 if success else None, "error_mm": 0.5, "success": success, "safety_stop": False,
            "duration_s": 20.0, "aligned_fraction": 0.5, "peak_contact_force_n": 10.0, "nonfinite_commands": 0,
            "safety_reason": None}


def _fill(tmp_path: Path) -> tuple[Any, Any, CellCache]:
    spec = parse_sweep_config(DOC, "hand.toml")
    cells = expand_cells(spec)
    cache = CellCache(tmp_path / "cache")
    for c in cells:
        p = c.config["participant"]
        if c.kind == "recordings":
            result = {"participant": p, "coverage": {"angles": {"outside_any": 0.1 * p["seed"]}}}
        elif c.kind == "force":
            e = MEAN_ERR[(p["seed"], c.config["model"], c.config["seed"])]
            metrics = {a: {m: (e if m == "mean_error" else 0.0) for m in FORCE_METRICS} for a in ("x", "y", "z")}
            result = {"participant": p, "model": c.config["model"], "seed": c.config["seed"], "metrics": metrics,
                      "display_name": c.config["model"].upper()}
        else:
            # participant 1: seed 0 both trials succeed, seed 1 one of two; participant 2: none succeed
            ok = [True, True] if (p["seed"], c.config["seed"]) == (1, 0) else [p["seed"] == 1, False]
            result = {"participant": p, "controller": "ADC", "seed": c.config["seed"], "force_path": "true",
                      "trials": [_trial(i, s, 1.0 + i) for i, s in enumerate(ok)]}
        assert cache.commit(c, CellOutput(result), {})
    return spec, cells, cache


def test_table3_over_participants_by_hand(tmp_path: Path) -> None:
    spec, cells, cache = _fill(tmp_path)
    s = aggregate(spec, cells, {c.id: "cached" for c in cells}, cache, tmp_path, figure=False)
    lstm = next(r for r in s["table3"] if r["model"] == "lstm" and r["axis"] == "y")["mean_error"]
    # per participant: mean over seeds 2.0 and 5.0; across: mean 3.5, sd |5-2|/sqrt(2), CI t * sd / sqrt(2)
    sd = 3.0 / math.sqrt(2.0)
    assert lstm["mean"] == pytest.approx(3.5) and lstm["std"] == pytest.approx(sd) and lstm["n"] == 2
    assert lstm["ci_low"] == pytest.approx(3.5 - T_975_1 * sd / math.sqrt(2.0))
    assert lstm["ci_high"] == pytest.approx(3.5 + T_975_1 * sd / math.sqrt(2.0))
    per = [r for r in s["table3_per_participant"] if r["model"] == "lstm" and r["axis"] == "y"]
    assert [r["mean_error"]["mean"] for r in per] == [2.0, 5.0]
    assert [r["mean_error"]["std"] for r in per] == pytest.approx([math.sqrt(2.0), math.sqrt(2.0)])  # sample std
    fos = next(r for r in s["table3"] if r["model"] == "fos" and r["axis"] == "x")["mean_error"]
    assert fos["mean"] == pytest.approx(2.25)  # deterministic model: one fit per participant
    assert s["coverage_outside_any"] == {"p1": pytest.approx(0.1), "p2": pytest.approx(0.2)}


def test_table5_pools_seeds_per_participant_then_averages_participants(tmp_path: Path) -> None:
    spec, cells, cache = _fill(tmp_path)
    s = aggregate(spec, cells, {c.id: "cached" for c in cells}, cache, tmp_path, figure=False)
    rows = {r["participant"]: r for r in s["table5"]}
    assert rows["p1"]["summary"]["n_trials"] == 4 and rows["p1"]["summary"]["n_success"] == 3
    assert rows["p1"]["summary"]["success_rate"]["mean"] == pytest.approx(0.75)
    assert rows["p2"]["summary"]["success_rate"]["mean"] == pytest.approx(0.0)
    assert rows["all (2)"]["summary"]["success_rate"]["mean"] == pytest.approx(0.375)
    assert rows["all (2)"]["summary"]["comfort"]["mean"] == pytest.approx(1.5)  # trials 1.0 and 2.0 everywhere
    md = (tmp_path / "table5.md").read_text()
    assert "| p1 | ADC | true | " in md and "75.0%" in md


def test_summary_lists_failed_cells_and_is_incomplete(tmp_path: Path) -> None:
    spec, cells, cache = _fill(tmp_path)
    statuses = {c.id: "cached" for c in cells}
    statuses["force/p2/lstm/s1"] = "failed"
    s = aggregate(spec, cells, statuses, cache, tmp_path, figure=True)
    assert s["failed"] == ["force/p2/lstm/s1"] and not s["complete"]
    assert (tmp_path / "figure_participants.png").stat().st_size > 0
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["failed"] == ["force/p2/lstm/s1"]
