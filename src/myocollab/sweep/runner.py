"""The sweep driver: expand, skip what the cache has, run the rest on an executor, aggregate.

:func:`run_sweep` submits a cell once its upstream cells are finished, commits each result into
the cache (:class:`~myocollab.sweep.cache.CellCache`) as it arrives, and keeps going when a cell
fails: the cells below a failed one are marked ``blocked``, everything else finishes. A re-run
of the same config skips every committed cell, so an interrupted or partly failed sweep resumes
with only the unfinished cells. Progress is reported through ``on_update(SweepState)``.

:func:`run_cells` is that loop on any list of cells (the demo builds its own graph); among the
cells ready at one time it submits the highest :attr:`~myocollab.sweep.cells.Cell.priority` first.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from myocollab.atomic import write_json_atomic
from myocollab.sweep.cache import CellCache, CellLock
from myocollab.sweep.cells import Cell, expand_cells
from myocollab.sweep.config import SweepSpec
from myocollab.sweep.executors import Executor, Upstream

__all__ = ["CellRun", "CellState", "SweepResult", "SweepState", "run_cells", "run_sweep"]

#: States a cell passes through. ``elsewhere``: another sweep sharing the cache holds its lock.
STATES: tuple[str, ...] = ("pending", "running", "elsewhere", "done", "cached", "failed", "blocked")


@dataclass
class CellState:
    """Where one cell is."""

    cell: Cell
    status: str = "pending"
    started: float | None = None
    seconds: float | None = None
    error: str | None = None


@dataclass
class SweepState:
    """Live view of a sweep (for progress displays)."""

    cells: dict[str, CellState]
    t0: float = field(default_factory=time.monotonic)

    def count(self, *statuses: str) -> int:
        return sum(1 for c in self.cells.values() if c.status in statuses)

    def slowest_running(self, n: int = 3) -> list[tuple[str, float]]:
        """The ``n`` longest-running cells with their elapsed seconds."""
        now = time.monotonic()
        running = [(c.cell.id, now - c.started) for c in self.cells.values()
                   if c.status == "running" and c.started is not None]
        return sorted(running, key=lambda x: -x[1])[:n]

    def slowest_done(self, n: int = 3) -> list[tuple[str, float]]:
        done = [(c.cell.id, c.seconds) for c in self.cells.values() if c.status == "done" and c.seconds is not None]
        return sorted(done, key=lambda x: -x[1])[:n]  # type: ignore[arg-type, return-value]


@dataclass
class SweepResult:
    """Outcome of :func:`run_sweep`."""

    out_dir: Path
    cache_dir: Path
    state: SweepState
    summary: dict[str, Any]
    wall_seconds: float

    @property
    def failed(self) -> dict[str, str]:
        """Failed and blocked cells with their errors."""
        return {cid: str(c.error) for cid, c in self.state.cells.items() if c.status in ("failed", "blocked")}

    @property
    def ok(self) -> bool:
        return not self.failed


@dataclass
class CellRun:
    """Outcome of :func:`run_cells`: the final state, the executor's description and retries."""

    state: SweepState
    cache: CellCache
    described: dict[str, Any]
    retries: dict[str, int]
    wall_seconds: float

    @property
    def failed(self) -> dict[str, str]:
        """Failed and blocked cells with their errors."""
        return {cid: str(c.error) for cid, c in self.state.cells.items() if c.status in ("failed", "blocked")}


def run_cells(
    cells: list[Cell],
    cache: CellCache,
    executor: Executor,
    *,
    on_update: Callable[[SweepState], None] | None = None,
    poll_s: float = 0.25,
) -> CellRun:
    """Run every cell of ``cells`` (upstream before downstream) that ``cache`` lacks, on ``executor``.

    Each result is committed into ``cache`` as it arrives; a failed cell blocks the cells below it
    and the rest still run. Among the cells ready at one time the highest ``priority`` is
    submitted first (ties: list order). ``executor`` is started here and shut down at the end.
    """
    by_id = {c.id: c for c in cells}
    order = sorted(range(len(cells)), key=lambda i: (-cells[i].priority, i))
    state = SweepState({cells[i].id: CellState(cells[i]) for i in order})
    t_start = time.perf_counter()
    locks: dict[str, CellLock] = {}

    def notify() -> None:
        if on_update is not None:
            on_update(state)

    def upstream_of(cell: Cell) -> dict[str, Upstream]:
        return {role: Upstream(by_id[uid].key, str(cache.dir(by_id[uid].key))) for role, uid in cell.upstream}

    def finished(status: str) -> bool:
        return status in ("done", "cached", "failed", "blocked")

    # Cells already in the cache need no executor at all.
    for st in state.cells.values():
        if cache.has(st.cell.key):
            st.status = "cached"
    notify()
    executor.start()  # an executor that cannot start (Ray missing, bad address) fails before any cell
    try:
        while not all(finished(s.status) for s in state.cells.values()):
            changed = False
            running = state.count("running")
            for st in state.cells.values():
                if st.status not in ("pending", "elsewhere"):
                    continue
                ups = [state.cells[uid] for _, uid in st.cell.upstream]
                bad = [u.cell.id for u in ups if u.status in ("failed", "blocked")]
                if bad:
                    st.status, st.error, changed = "blocked", f"upstream cell {bad[0]} failed", True
                    continue
                if not all(u.status in ("done", "cached") for u in ups):
                    continue
                if cache.has(st.cell.key):
                    st.status, changed = "cached", True
                    continue
                if running >= executor.slots(st.cell.cpus):
                    continue  # submit only what can run now: "running" means running, timings are honest
                lock = cache.try_lock(st.cell.key)
                if lock is None:  # another sweep sharing the cache runs it; check again later
                    if st.status != "elsewhere":
                        st.status, changed = "elsewhere", True
                    continue
                if cache.has(st.cell.key):  # committed between our check and the lock
                    lock.release()
                    st.status, changed = "cached", True
                    continue
                locks[st.cell.id] = lock
                executor.submit(st.cell, upstream_of(st.cell))
                st.status, st.started, changed = "running", time.monotonic(), True
                running += 1
            if changed:
                notify()
            if all(finished(s.status) for s in state.cells.values()):
                break
            completions = executor.poll(poll_s)
            if not completions:
                if not any(s.status == "running" for s in state.cells.values()):
                    time.sleep(poll_s)  # only cells held by another sweep are left: wait for them
                notify()
                continue
            for comp in completions:
                st = state.cells[comp.cell_id]
                st.seconds = time.monotonic() - (st.started or time.monotonic())
                try:
                    if comp.output is not None:
                        cache.commit(st.cell, comp.output, {role: by_id[uid].key for role, uid in st.cell.upstream})
                        st.status = "done"
                    else:
                        st.status, st.error = "failed", comp.error
                except Exception as exc:  # a result that cannot be stored is a failed cell, not a lost sweep
                    st.status, st.error = "failed", f"commit: {type(exc).__name__}: {exc}"
                finally:
                    lk = locks.pop(comp.cell_id, None)
                    if lk is not None:
                        lk.release()
            notify()
    finally:
        for lk in locks.values():
            lk.release()
        retries = executor.retries()
        described = executor.describe()
        executor.shutdown()
    return CellRun(state, cache, described, retries, time.perf_counter() - t_start)


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    executor: Executor,
    *,
    cache_dir: str | Path | None = None,
    on_update: Callable[[SweepState], None] | None = None,
    poll_s: float = 0.25,
    figure: bool = True,
) -> SweepResult:
    """Run (or resume) ``spec`` with ``executor``; write the aggregate into ``out_dir``.

    Parameters
    ----------
    spec : SweepSpec
    out_dir : path
        Receives ``summary.json`` (deterministic: the same for any executor, worker count,
        completion order or cache state), ``table3*.md|csv``, ``table5.md|csv``,
        ``figure_participants.png``, ``cells.json`` (each cell's key, status, cache folder, error)
        and ``run.json`` (executor, wall times, retries, hosts).
    executor : Executor
        Started here and shut down at the end.
    cache_dir : path, optional
        The cell cache (default ``out_dir/cache``); several sweeps may share one.
    on_update : callable, optional
        Called with the live :class:`SweepState` after every change and at least every ``poll_s``.
    figure : bool
        Draw the per-participant figure.
    """
    from myocollab.sweep.aggregate import aggregate

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cache = CellCache(cache_dir if cache_dir is not None else out / "cache")
    cells = expand_cells(spec)
    run = run_cells(cells, cache, executor, on_update=on_update, poll_s=poll_s)
    state, wall, retries, described = run.state, run.wall_seconds, run.retries, run.described

    summary = aggregate(spec, cells, {c.id: state.cells[c.id].status for c in cells}, cache, out, figure=figure)
    cells_doc = {c.id: {"key": c.key, "kind": c.kind, "status": state.cells[c.id].status,
                        "seconds": state.cells[c.id].seconds, "error": state.cells[c.id].error,
                        "cache": str(cache.dir(c.key)) if cache.has(c.key) else None} for c in cells}
    write_json_atomic(out / "cells.json", cells_doc, sort_keys=False)
    write_json_atomic(out / "run.json", {
        **described, "wall_seconds": wall, "cache_dir": str(cache.root), "source": spec.source,
        "counts": {s: state.count(s) for s in STATES if state.count(s)}, "retries": retries,
        "cell_timing": {c.id: cache.entry(c.key).get("timing", {}) for c in cells if cache.has(c.key)},
    }, sort_keys=False)
    return SweepResult(out, cache.root, state, summary, wall)
