"""Cached, resumable stages: reuse, invalidation, force and resume after a failure."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from myocollab.experiments.stages import Stage, run_stages


def _counting_stage(name: str, calls: list[str], config: dict[str, Any] | None = None,
                    depends: tuple[str, ...] = (), fail: bool = False) -> Stage:
    def run(stage_dir: Path, cfg: dict[str, Any], upstream: dict[str, dict[str, Any]]) -> dict[str, Any]:
        calls.append(name)
        if fail:
            raise RuntimeError("boom")
        (stage_dir / "out.txt").write_text(name)
        return {"value": cfg.get("x", 0) + sum(u["value"] for u in upstream.values())}

    return Stage(name, name.upper(), run, config or {}, depends)


def test_second_run_is_served_from_cache(tmp_path: Path) -> None:
    calls: list[str] = []
    stages = [_counting_stage("a", calls, {"x": 1}), _counting_stage("b", calls, {"x": 2}, ("a",))]
    first = run_stages(stages, tmp_path)
    assert [r.manifest["value"] for r in first] == [1, 3]
    second = run_stages(stages, tmp_path)
    assert calls == ["a", "b"]
    assert all(r.cached for r in second)
    assert [r.manifest["value"] for r in second] == [1, 3]


def test_config_change_redoes_stage_and_dependants(tmp_path: Path) -> None:
    calls: list[str] = []
    run_stages([_counting_stage("a", calls, {"x": 1}), _counting_stage("b", calls, {}, ("a",))], tmp_path)
    calls.clear()
    res = run_stages([_counting_stage("a", calls, {"x": 5}), _counting_stage("b", calls, {}, ("a",))], tmp_path)
    assert calls == ["a", "b"]
    assert res[1].manifest["value"] == 5


def test_force_redoes_everything(tmp_path: Path) -> None:
    calls: list[str] = []
    stages = [_counting_stage("a", calls)]
    run_stages(stages, tmp_path)
    run_stages(stages, tmp_path, force=True)
    assert calls == ["a", "a"]


def test_interrupted_run_resumes_from_last_finished_stage(tmp_path: Path) -> None:
    calls: list[str] = []
    with pytest.raises(RuntimeError):
        run_stages([_counting_stage("a", calls), _counting_stage("b", calls, depends=("a",), fail=True)], tmp_path)
    assert not (tmp_path / "b" / "stage.json").exists()
    calls.clear()
    res = run_stages([_counting_stage("a", calls), _counting_stage("b", calls, depends=("a",))], tmp_path)
    assert calls == ["b"]
    assert res[0].cached and not res[1].cached
    assert json.loads((tmp_path / "b" / "stage.json").read_text())["manifest"]["value"] == 0


def test_dependency_must_run_first(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="depends"):
        run_stages([_counting_stage("b", [], depends=("a",))], tmp_path)
