"""The cell graph builder and the driver's submission order (priority), with an in-process fake executor."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest

from myocollab.sweep.cache import CellCache
from myocollab.sweep.cells import Cell, CellGraph, CellOutput
from myocollab.sweep.executors import Completion, Upstream
from myocollab.sweep.runner import run_cells


class _Recorder:
    """Runs nothing: each submitted cell completes at the next poll with its id as the result."""

    name = "fake"

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.order: list[str] = []
        self._pending: list[Cell] = []
        self.started = self.stopped = False

    def start(self) -> None:
        self.started = True

    def submit(self, cell: Cell, upstream: Mapping[str, Upstream]) -> None:
        assert len(self._pending) < self.workers
        self.order.append(cell.id)
        self._pending.append(cell)

    def poll(self, timeout_s: float) -> list[Completion]:
        done, self._pending = self._pending[:1], self._pending[1:]
        return [Completion(c.id, output=CellOutput({"id": c.id})) for c in done]

    def slots(self, cpus_per_cell: float) -> int:
        return self.workers

    def retries(self) -> dict[str, int]:
        return {}

    def shutdown(self) -> None:
        self.stopped = True

    def describe(self) -> dict[str, Any]:
        return {"executor": "fake", "workers": self.workers}


def test_graph_keys_chain_through_upstream() -> None:
    a, b = CellGraph(), CellGraph()
    for g, x in ((a, 1), (b, 2)):
        g.add("root", "recordings", {"x": x})
        g.add("child", "force", {"y": 0}, (("recordings", "root"),))
    assert a.keys["root"] != b.keys["root"]
    assert a.keys["child"] != b.keys["child"]  # same own config, different upstream
    c = CellGraph()
    c.add("root", "recordings", {"x": 1})
    c.add("child", "force", {"y": 0}, (("recordings", "root"),), priority=99.0)
    assert c.keys == a.keys  # priority is not part of the key
    assert c.cells[1].priority == 99.0


def test_graph_refuses_duplicates_and_missing_upstream() -> None:
    g = CellGraph()
    g.add("root", "recordings", {})
    with pytest.raises(ValueError, match="added twice"):
        g.add("root", "recordings", {})
    with pytest.raises(ValueError, match="not in the graph"):
        g.add("child", "force", {}, (("recordings", "nowhere"),))


def test_ready_cells_run_highest_priority_first_and_upstream_first(tmp_path: Path) -> None:
    g = CellGraph()
    g.add("low", "skill", {"i": 0}, priority=1.0)
    g.add("root", "recordings", {"i": 1}, priority=5.0)
    g.add("high", "skill", {"i": 2}, priority=10.0)
    g.add("child", "force", {"i": 3}, (("recordings", "root"),), priority=100.0)  # ready only after root
    ex = _Recorder(workers=1)
    run = run_cells(g.cells, CellCache(tmp_path / "cache"), ex, poll_s=0.01)
    assert not run.failed and ex.started and ex.stopped
    assert ex.order == ["high", "root", "child", "low"]
    # a second run finds everything in the cache and submits nothing
    ex2 = _Recorder(workers=1)
    again = run_cells(g.cells, CellCache(tmp_path / "cache"), ex2, poll_s=0.01)
    assert ex2.order == [] and again.state.count("cached") == 4


def test_wall_times_leave_the_result_for_the_timing() -> None:
    from myocollab.sweep.cells import _split_timing

    timing: dict[str, Any] = {}
    info = {"curves": {"reward": [1.0, 2.0], "wall_s": {"task": 3.5}}, "train_seconds": 2.0, "epochs": 4,
            "trials": [{"time_s": 21.0, "eval_seconds": 1.0}]}
    out = _split_timing(info, timing)
    assert out == {"curves": {"reward": [1.0, 2.0]}, "epochs": 4, "trials": [{"time_s": 21.0}]}
    assert timing == {"curves.wall_s": {"task": 3.5}, "train_seconds": 2.0, "trials[0].eval_seconds": 1.0}
