"""``train_force_path`` (issue 12 deviation): train on the true force, evaluate on the estimate.

Wiring only (which env the training gets, which the trials get), the default's results unchanged,
validation and the CLI plumbing; the runs themselves are in docs/results/force_estimated_path.md.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from control_fakes import captured_compare, compare_wiring
from typer.testing import CliRunner

from myocollab.control.deadband import DeadbandObservation, DescentDeadband


class ZeroForce:
    """A stand-in ForceSource: the estimate is always 0 N (counts its resets)."""

    def __init__(self) -> None:
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        return np.zeros(3)


@pytest.fixture(scope="module")
def demos_criteria() -> tuple[Any, Any]:
    """The run's demonstrations and criteria, simulated once for the module (as run_assembly_compare does)."""
    from myocollab.experiments.assembly_compare import DEMO_SEED, N_DEMOS
    from myocollab.rig import Rig
    from myocollab.sim.assembly.config import AssemblyConfig
    from myocollab.sim.assembly.demos import simulate_demos
    from myocollab.skill.criteria import extract_skill

    rig = Rig.build(arm="light")
    demos = simulate_demos(N_DEMOS, seed=DEMO_SEED, config=AssemblyConfig.from_rig(rig))
    return demos, extract_skill(demos, rig=rig)


def _strip_times(res: dict[str, Any]) -> str:
    """The result's JSON without its wall-clock fields and figure path (all that differs between equal runs)."""
    def walk(x: Any) -> Any:
        if isinstance(x, dict):
            return {k: walk(v) for k, v in x.items() if not (k.endswith("seconds") or k == "figure13")}
        if isinstance(x, list):
            return [walk(v) for v in x]
        return x

    return json.dumps(walk(res), sort_keys=True, default=str)


def test_true_training_reaches_the_training_envs_only(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                                      demos_criteria: tuple[Any, Any]) -> None:
    demos, criteria = demos_criteria
    d = DescentDeadband(3.0, down_n=2.5)
    res, train_envs, eval_envs = compare_wiring(
        monkeypatch, tmp_path / "t", force_source_factories=[ZeroForce], train_force_path="true",
        descent_deadband=d, deadband_in_training=True, demos=demos, criteria=criteria)
    # training: the true force (+ sensor noise), still through the deadband
    assert isinstance(train_envs[0], DeadbandObservation) and train_envs[0].deadband == d
    assert train_envs[0].unwrapped.force_path == "true" and train_envs[0].unwrapped.force_source is None
    # evaluation: the estimate, as without the option
    ev = eval_envs[0][0]
    assert ev.force_path == "estimated" and isinstance(ev.force_source, ZeroForce)
    assert res["protocol"]["train_force_path"] == "true"
    part = res["participants"]["1"]
    assert part["force_path"] == "estimated (EMG force model)"
    assert part["training_force_path"] == "true force + sensor noise"
    # the Markdown written beside the JSON states the deviations (tests/experiments/test_assembly_compare_protocol_md.py)
    md = (tmp_path / "t" / "assembly_compare.md").read_text()
    assert "- Force path in the trials: estimated (EMG force model)" in md
    assert "- Force path in training (a deviation): true force + sensor noise; " in md
    assert "- Descent deadband (a deviation): " in md and "- Deadband in training (a further deviation): " in md


def test_the_training_setup_reuses_the_evaluation_setup(demos_criteria: tuple[Any, Any]) -> None:
    """The true-path training setup is the evaluation's with a new env factory: nothing prepared twice."""
    from dataclasses import replace

    from myocollab.experiments.assembly_compare import _with_force_path, prepare_participant
    from myocollab.rig import Rig

    demos, criteria = demos_criteria
    rig = Rig.build(arm="light").with_participant(seed=2)
    ev = prepare_participant(2, force_source_factory=ZeroForce, demos=demos, criteria=criteria, rig=rig)
    tr = _with_force_path(ev, None)
    assert tr.samples is ev.samples and tr.criteria is ev.criteria and tr.rig is ev.rig and tr.reward is ev.reward
    assert tr.force_path_label == "true force + sensor noise" and ev.force_path_label == "estimated (EMG force model)"
    env = tr.env_factory("assembly")
    assert env.force_path == "true" and env.force_source is None and env.criteria is criteria
    # what a second full preparation on the true path gives: the same world, the same first observation
    fresh = prepare_participant(2, force_source_factory=None, demos=demos, criteria=criteria, rig=rig)
    ref = fresh.env_factory("assembly")
    np.testing.assert_array_equal(env.reset(seed=7)[0], ref.reset(seed=7)[0])
    np.testing.assert_array_equal(env.step(np.full(3, 0.01))[0], ref.step(np.full(3, 0.01))[0])
    with pytest.raises(ValueError, match="the setup has no rig"):
        _with_force_path(replace(ev, rig=None), None)


def test_default_and_explicit_same_path_are_the_old_run(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                                        demos_criteria: tuple[Any, Any]) -> None:
    demos, criteria = demos_criteria
    kw: dict[str, Any] = {"force_source_factories": [ZeroForce], "demos": demos, "criteria": criteria}
    base, train0, _ = compare_wiring(monkeypatch, tmp_path / "a", **kw)
    same, train1, _ = compare_wiring(monkeypatch, tmp_path / "b", train_force_path="estimated", **kw)
    # the default trains on the evaluation's (estimated) path; nothing new in the results
    assert train0[0].force_path == "estimated" and train1[0].force_path == "estimated"
    assert "train_force_path" not in base["protocol"] and "training_force_path" not in base["participants"]["1"]
    assert _strip_times(same) == _strip_times(base)
    # on the true-force path, 'true' is the default made explicit: a no-op, nothing recorded
    t0, _, _ = compare_wiring(monkeypatch, tmp_path / "c", demos=demos, criteria=criteria)
    t1, train2, _ = compare_wiring(monkeypatch, tmp_path / "d", train_force_path="true", demos=demos, criteria=criteria)
    assert train2[0].force_path == "true" and "train_force_path" not in t1["protocol"]
    assert _strip_times(t1) == _strip_times(t0)


def test_bad_values_are_refused_before_anything_is_written(tmp_path: Path) -> None:
    from myocollab.experiments.assembly_compare import run_assembly_compare

    with pytest.raises(ValueError, match="train_force_path must be None, 'true' or 'estimated', got 'sensor'"):
        run_assembly_compare(tmp_path / "a", trials=1, budget="smoke", include=["ADC"], train_force_path="sensor")
    with pytest.raises(ValueError, match="train_force_path='estimated' needs a force-source factory"):
        run_assembly_compare(tmp_path / "b", trials=1, budget="smoke", include=["ADC"], train_force_path="estimated")
    with pytest.raises(ValueError, match="train_force_path='estimated' needs a force-source factory"):
        run_assembly_compare(tmp_path / "c", trials=1, budget="smoke", include=["ADC"], participants=[1, 2],
                             force_source_factories=[ZeroForce, None], train_force_path="estimated")
    assert not any((tmp_path / n).exists() for n in "abc")


def _cli(args: list[str]) -> Any:
    from myocollab.cli import app

    return CliRunner().invoke(app, ["assembly", "compare", *args])


def test_cli_refuses_bad_values(tmp_path: Path) -> None:
    res = _cli(["--out", str(tmp_path / "a"), "--train-force-path", "sensor"])
    assert res.exit_code != 0 and "--train-force-path must be 'true' or 'estimated'" in res.output
    res = _cli(["--out", str(tmp_path / "b"), "--train-force-path", "estimated"])
    assert res.exit_code != 0 and "--train-force-path estimated" in res.output and "--force-path estimated" in res.output
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.parametrize(("args", "expected"), [([], None), (["--train-force-path", "true"], "true"),
                                                 (["--train-force-path", "estimated"], "estimated")])
def test_cli_passes_the_option_through(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                       args: list[str], expected: str | None) -> None:
    import myocollab.cli.control as cc

    monkeypatch.setattr(cc, "_force_source_factory", lambda p, rig=None: ZeroForce)
    res, seen = captured_compare(monkeypatch, tmp_path, "--force-path", "estimated", "--force-model", str(tmp_path / "m"),
                                 "--controllers", "proposed", *args)
    assert res.exit_code == 0, res.output
    assert seen["train_force_path"] == expected and seen["force_source_factories"] == [ZeroForce]
