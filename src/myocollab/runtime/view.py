"""The live terminal view of a running loop (rich)."""

from __future__ import annotations

import numpy as np
from rich.table import Table

from myocollab.runtime.loop import CycleRecord, LoopStats
from myocollab.runtime.safety import Stop

_SUB = {-1: "?", 0: "Accel", 1: "RT", 2: "Decel", 3: "FA"}


def _vec(x: np.ndarray, scale: float = 1.0, fmt: str = "{:+7.2f}") -> str:
    return " ".join(fmt.format(v * scale) for v in np.asarray(x).reshape(-1))


def render(rec: CycleRecord | None, stats: LoopStats, cycle_s: float, title: str = "myocollab runtime") -> Table:
    """One table: cycle time, force, velocity, sub-motion, deadline misses, safety state."""
    t = Table(title=title, show_header=False, expand=False)
    t.add_column("what", style="bold")
    t.add_column("value")
    if rec is None:
        t.add_row("state", "waiting for the first cycle")
        return t
    comp = stats.compute.summary_ms()
    t.add_row("cycle", f"{rec.cycle}  ({cycle_s * 1e3:.0f} ms target)")
    t.add_row("compute ms", f"last {rec.compute_s * 1e3:.3f}  p50 {comp['p50']:.3f}  p99 {comp['p99']:.3f}  max {comp['max']:.3f}")
    t.add_row("deadline misses", f"{stats.deadline_misses}  (started late {stats.late_start_misses}, skipped slots {stats.skipped_slots})")
    t.add_row("force N", _vec(rec.force_n))
    t.add_row("dF N/cycle", _vec(rec.dforce_n))
    t.add_row("sub-motion x y z", " ".join(_SUB.get(int(s), str(s)) for s in rec.submotion))
    t.add_row("v request mm/s", _vec(rec.v_request_m_s, 1e3))
    t.add_row("v command mm/s", _vec(rec.v_command_m_s, 1e3))
    t.add_row("robot pos mm", _vec(rec.robot_position_m, 1e3, "{:+8.1f}"))
    flags = Stop(rec.flags)
    names = [f.name for f in Stop if f and flags & f and f.name]
    style = "bold red" if rec.stopped else "green"
    t.add_row("safety", f"[{style}]{', '.join(n for n in names if n) or 'ok'}[/]")
    t.add_row("samples", " ".join(f"{k} {v}" for k, v in rec.n_accepted.items()))
    t.add_row("stop", "press q / space, or Ctrl-C")
    return t
