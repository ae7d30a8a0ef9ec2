"""How late this machine wakes a periodic thread that does nothing: the platform's floor under the loop.

A deadline miss of the 1 ms loop (``bench_runtime.py``) is a cycle that ended after its slot did
(``bench_runtime.py`` also lists the commands sent after it). When the cycle's own work is
~0.07 ms, a miss means the cycle lost most of a millisecond to something other than its work.
This probe runs the loop's clock (``PerfClock.for_cycle``, the same sleep-then-spin wait) and
its scheduling (``realtime_scheduling``: SCHED_FIFO, pinned) with no work at all, and records
every wake-up later than ``--threshold-ms``: if an empty cycle is as late as a missed one, as
often, the misses are explained by the platform (the hypervisor descheduling the virtual CPU,
an interrupt) without the loop's code.

Three modes:

* ``bare``: a periodic thread of ``--cycle-ms`` for ``--seconds`` (the 1 ms loop without its
  stages), written to ``OUT.json`` / ``OUT.md`` with the lateness percentiles, the count of wakes
  later than 0.5 / 0.75 / 1 ms, every late event, the hypervisor steal over the run and the machine
  load. ``--repeat N`` runs it N times, one row each.
* ``spin``: a thread pinned to ``--cpu`` on the normal scheduler spins reading the clock for
  ``--seconds``; wall time minus its CPU time minus its run-queue wait is the steal the
  hypervisor reported for its virtual CPU (a lower bound on the time that CPU did not run the
  guest: see :func:`spin`), with every gap longer than the threshold.
* ``canary``: the same as ``bare`` on another CPU with a short period (0.1 ms), started by ``bench_runtime.py``
  beside a loop (``--cases aga-tgnn-probed``) and stopped with SIGTERM; it writes its late events
  (slot time on ``time.perf_counter``, which is CLOCK_MONOTONIC and shared across processes, and the
  lateness) to ``--events``. A late wake of the loop whose interval overlaps a canary event had
  both virtual CPUs held up at the same moment: what a pause of the whole VM looks like from
  inside (two separate stalls that happen to overlap look the same); one with the canary on time
  was this CPU alone.

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/pause_probe.py bare --cycle-ms 1 --seconds 60 \\
        --priority 50 --cpu 1 --repeat 3 --out docs/results/pause_probe_1ms
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from _common import run_queue_wait_ns, steal_ms  # benchmarks/ is on sys.path when a script runs

from myocollab.atomic import write_text_atomic
from myocollab.runtime.clock import PerfClock
from myocollab.runtime.config import RealtimeConfig
from myocollab.runtime.realtime import realtime_scheduling

REPO = Path(__file__).resolve().parents[1]
LATE_BINS_MS = (0.5, 0.75, 1.0)


def periodic(cycle_s: float, seconds: float, threshold_s: float, rt: RealtimeConfig,
             stop: list[bool] | None = None, clock: PerfClock | None = None) -> dict[str, Any]:
    """Wake every ``cycle_s`` for ``seconds`` (or until ``stop[0]``), doing nothing.

    ``clock`` defaults to the loop's (``PerfClock.for_cycle(cycle_s, realtime=rt.enabled)``).
    Returns the lateness of every wake (s, as a float64 array), the late events
    ``[(slot time s, lateness s), ...]`` above ``threshold_s``, the realtime status applied and
    the steal over the run. After a late wake the next wake is the first slot still ahead: the
    loop would run the slot it woke in at once, late, which for an empty cycle only measures the
    same stall again (a stall longer than a cycle is one late wake here)."""
    if clock is None:
        clock = PerfClock.for_cycle(cycle_s, realtime=rt.enabled)
    n_max = int(seconds / cycle_s) + 2
    late = np.empty(n_max)
    events: list[tuple[float, float]] = []
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        with realtime_scheduling(rt) as status:
            s0 = steal_ms()
            t0 = clock.now() + 0.01
            slot = 0
            i = 0
            while i < n_max - 1 and not (stop is not None and stop[0]):
                t_next = t0 + slot * cycle_s
                if t_next - t0 > seconds:
                    break
                clock.sleep_until(t_next)
                t = clock.now()
                d = t - t_next
                late[i] = d
                i += 1
                if d > threshold_s:
                    events.append((t_next, d))
                slot = max(slot + 1, int((t - t0) // cycle_s) + 1)
            s1 = steal_ms()
    finally:
        gc.enable()
        gc.unfreeze()
    return {"late_s": late[:i], "events": events, "realtime": status.to_dict(), "spin_ms": clock.spin_s * 1e3,
            "steal_ms": s1 - s0 if s0 >= 0 and s1 >= 0 else None}


def spin(seconds: float, threshold_s: float, cpu: int) -> dict[str, Any]:
    """Spin on ``cpu`` (normal scheduler: a SCHED_FIFO spinner is throttled) for ``seconds``, reading
    the clock; every gap longer than ``threshold_s`` between two reads is time this thread's code
    did not run (another task, an interrupt, or the virtual CPU not running). Of the whole run:
    wall, thread CPU time (which excludes the steal the hypervisor reports through the KVM steal
    clock: ``CONFIG_PARAVIRT_TIME_ACCOUNTING``), run-queue wait (another guest task ran instead,
    ``/proc/thread-self/schedstat``), and their rest, that steal. The rest is a lower bound on the
    time the virtual CPU did not run the guest: time the host spends handling VM exits, or a stop
    it does not report as steal, is charged to the thread as CPU time, as are interrupts (no
    ``IRQ_TIME_ACCOUNTING``)."""
    fd = os.open("/proc/thread-self/schedstat", os.O_RDONLY)
    gaps: list[tuple[float, float]] = []
    saved = os.sched_getaffinity(0)
    gc.collect()
    gc.disable()
    try:
        if cpu >= 0:
            os.sched_setaffinity(0, {cpu})
        s0, w0, c0 = steal_ms(), run_queue_wait_ns(fd), time.thread_time()
        t0 = last = time.perf_counter()
        while last - t0 < seconds:
            t = time.perf_counter()
            if t - last > threshold_s:
                gaps.append((last, t - last))
            last = t
        w1, c1, s1 = run_queue_wait_ns(fd), time.thread_time(), steal_ms()
    finally:
        gc.enable()
        os.close(fd)
        os.sched_setaffinity(0, saved)
    wall, cpu_s, wait = last - t0, c1 - c0, (w1 - w0) / 1e9
    return {"mode": "spin", "cpu": cpu, "wall_ms": wall * 1e3, "thread_cpu_ms": cpu_s * 1e3, "run_queue_wait_ms": wait * 1e3,
            "not_running_ms": (wall - cpu_s - wait) * 1e3, "steal_ms": s1 - s0 if s0 >= 0 and s1 >= 0 else None,
            "gaps": [{"t_s": t, "ms": d * 1e3} for t, d in gaps]}


def summarise(res: dict[str, Any], cycle_s: float) -> dict[str, Any]:
    """The JSON row of one :func:`periodic` run (lateness in ms)."""
    late_ms = res["late_s"] * 1e3
    return {
        "cycle_ms": cycle_s * 1e3,
        "wakes": int(late_ms.size),
        "late_ms": {"p50": float(np.percentile(late_ms, 50)), "p99": float(np.percentile(late_ms, 99)),
                    "p99_9": float(np.percentile(late_ms, 99.9)), "max": float(late_ms.max())},
        "late_over_ms": {f"{b:g}": int((late_ms > b).sum()) for b in LATE_BINS_MS},
        "events": [{"t_s": t, "late_ms": d * 1e3} for t, d in res["events"]],
        "realtime": res["realtime"],
        "spin_ms": res["spin_ms"],
        "steal_ms": res["steal_ms"],
    }


class Canary:
    """A ``canary`` process on another CPU for the length of a ``with`` block; its late events after.

    It sleeps (no spin, so SCHED_FIFO is not throttled) in ``period_s`` steps, pinned to ``cpu`` at
    ``priority``, and records every wake later than ``threshold_s``. ``events`` (after the block):
    ``[(slot time s, lateness s), ...]`` on ``time.perf_counter`` (CLOCK_MONOTONIC, the same in
    every process); ``row``: its :func:`summarise` row.

    It never outlives its run: leaving the block (also by an exception, in ``__enter__`` too) stops
    it (SIGTERM, SIGKILL after 30 s) and removes its events file; it ignores SIGINT (a Ctrl-C
    reaches the parent, whose block stops it); PR_SET_PDEATHSIG ends it with the parent (it
    exits at once if the parent is already gone; the signal comes when the *thread* that made it
    ends: make it in one that outlives the block), and it stops by itself after ``max_s``.
    """

    def __init__(self, cpu: int, events_path: Path, priority: int = 50, period_s: float = 1e-4,
                 threshold_s: float = 2e-4, max_s: float = 900.0) -> None:
        self.args = [sys.executable, str(Path(__file__).resolve()), "canary", "--cpu", str(cpu),
                     "--priority", str(priority), "--cycle-ms", f"{period_s * 1e3:g}",
                     "--threshold-ms", f"{threshold_s * 1e3:g}", "--seconds", f"{max_s:g}", "--events", str(events_path),
                     "--parent-pid", str(os.getpid())]
        self.events_path = events_path
        self.events: list[tuple[float, float]] = []
        self.row: dict[str, Any] = {}
        self._proc: subprocess.Popen[str] | None = None

    def __enter__(self) -> Canary:
        self.events_path.unlink(missing_ok=True)
        self._proc = proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, text=True,
                                             env={**os.environ, "OMP_NUM_THREADS": "1"})
        try:
            assert proc.stdout is not None
            line = proc.stdout.readline()  # blocks until the canary runs (or dies)
            if line.strip() != "ready":
                raise RuntimeError(f"pause_probe canary did not start (exit {self._stop()}): {' '.join(self.args)}")
            time.sleep(0.05)  # its first wakes
        except BaseException:
            self._stop()
            self.events_path.unlink(missing_ok=True)
            raise
        return self

    def _stop(self) -> int | None:
        """SIGTERM, then SIGKILL after 30 s; the exit code (None: it had to be killed)."""
        proc = self._proc
        assert proc is not None
        rc: int | None
        try:
            proc.send_signal(signal.SIGTERM)  # nothing when it has already exited
            try:
                rc = proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                rc = None
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            if proc.stdout is not None:
                proc.stdout.close()
        return rc

    def __exit__(self, exc_type: type[BaseException] | None, *_: object) -> None:
        try:
            rc = self._stop()
            if exc_type is not None:
                return  # the block's own error goes on; the canary is stopped
            if rc is None:
                raise RuntimeError("pause_probe canary did not stop within 30 s of SIGTERM (killed)")
            if rc != 0 or not self.events_path.exists():
                raise RuntimeError(f"pause_probe canary failed (exit {rc}; no {self.events_path})")
            self.row = json.loads(self.events_path.read_text())
            self.events = [(e["t_s"], e["late_ms"] / 1e3) for e in self.row["events"]]
        finally:
            self.events_path.unlink(missing_ok=True)


def overlapping(t_s: float, late_s: float, events: list[tuple[float, float]], margin_s: float = 1e-4) -> float:
    """The largest lateness (s) among ``events`` whose interval [slot, slot + lateness] meets
    [``t_s``, ``t_s + late_s``] (widened by ``margin_s``); 0 when none does."""
    best = 0.0
    lo, hi = t_s - margin_s, t_s + late_s + margin_s
    for c, d in events:
        if c <= hi and c + d >= lo:
            best = max(best, d)
    return best


def _command_line(out: dict[str, Any]) -> str:
    """The results file's 'Command: ... (run ...; CPUs, load)' line."""
    load = lambda xs: "/".join(f"{x:.1f}" for x in xs)  # noqa: E731
    return (f"Command: `{out['command']}` (run {out['date_utc']}; {out['machine']['cpus']} CPUs, load average "
            f"at the start {load(out['load_avg_start'])}, at the end {load(out['machine']['load_avg_end'])}).")


def _head(title: str, out: dict[str, Any], note: str, columns: tuple[str, ...]) -> list[str]:
    """A results file's title, command line, note and table header (``columns``: the header cells)."""
    return [f"# {title}", "", _command_line(out), "", note, "", "| " + " | ".join(columns) + " |", "|" + " --- |" * len(columns)]


def write_md(out: dict[str, Any], path: Path) -> None:
    lines = _head(
        "Wake-up lateness of an empty periodic thread (the platform's floor under the loop)", out,
        "The loop's clock (`PerfClock.for_cycle`: sleep, then spin the last 0.2 ms on SCHED_FIFO) and its "
        "scheduling (`realtime_scheduling`), with no work in the cycle: lateness = wake-up time - slot time. "
        "A 1 ms loop cycle whose work takes ~0.07 ms misses its deadline when its wake-up is ~0.9 ms late; "
        "`bench_runtime.py` counts those misses for the loop itself.",
        ("run", "cycle", "wakes", "late p50 ms", "p99 ms", "p99.9 ms", "max ms", "wakes > 0.5 / 0.75 / 1 ms late",
         "steal during the run, ms", "scheduling"),
    )
    for k, r in enumerate(out["runs"]):
        lm = r["late_ms"]
        over = " / ".join(str(r["late_over_ms"][f"{b:g}"]) for b in LATE_BINS_MS)
        rt = r["realtime"]
        sched = f"{rt['policy']} {rt['priority']}, CPUs {rt['cpus']}, spin {r.get('spin_ms', 0.2):g} ms"
        steal = "n/a" if r["steal_ms"] is None else f"{r['steal_ms']:.0f}"
        lines.append(f"| {k + 1} | {r['cycle_ms']:g} ms | {r['wakes']} | {lm['p50']:.3f} | {lm['p99']:.3f} | "
                     f"{lm['p99_9']:.3f} | {lm['max']:.3f} | {over} | {steal} | {sched} |")
    lines += ["", "Wakes later than 0.5 ms (run: lateness in ms):", ""]
    for k, r in enumerate(out["runs"]):
        ev = [e for e in r["events"] if e["late_ms"] > 0.5]
        def _fmt(e: dict[str, Any]) -> str:
            if "other_cpu_late_ms" not in e:
                return f"{e['late_ms']:.2f}"
            o = e["other_cpu_late_ms"]
            return f"{e['late_ms']:.2f} (other CPU {'also late ' + format(o, '.2f') if o else 'on time'})"
        lines.append(f"- run {k + 1}: " + (", ".join(_fmt(e) for e in ev) if ev else "none"))
    if any("canary" in r for r in out["runs"]):
        lines += ["", "Canary on the other CPU (a thread sleeping 0.1 ms steps, SCHED_FIFO, pinned): a late wake of the probe "
                  "whose interval overlaps a late wake of the canary had both virtual CPUs held up at the same moment, which is "
                  "what a pause of the whole VM looks like (two separate stalls that overlap look the same); one with the canary "
                  "on time stalled this CPU alone (the host ran something else on it, or an interrupt). Canary per run: wakes, "
                  "late p99 / max ms, wakes > 0.5 / 0.75 / 1 ms late:", ""]
        for k, r in enumerate(out["runs"]):
            c = r.get("canary")
            if c:
                over = " / ".join(str(c["late_over_ms"][f"{b:g}"]) for b in LATE_BINS_MS)
                lines.append(f"- run {k + 1}: {c['wakes']} wakes, {c['late_ms']['p99']:.3f} / {c['late_ms']['max']:.3f} ms, {over}")
    write_text_atomic(path, "\n".join(lines) + "\n")


def write_spin_md(out: dict[str, Any], path: Path) -> None:
    lines = _head(
        "Where a spinning thread's wall time went: thread CPU, run-queue wait, steal", out,
        "A thread pinned to one CPU on the normal scheduler reads the clock in a tight loop. Wall time = its thread CPU "
        "time (which excludes the steal the hypervisor reports: paravirtual time accounting) + its run-queue wait (another "
        "guest task ran) + the rest, that steal (\"not running\"). The rest is a lower bound on the time the virtual CPU "
        "did not run the guest: host time spent on VM exits, or a stop not reported as steal, counts as thread CPU time, "
        "as do interrupts. Gaps: intervals between two clock reads longer than the threshold.",
        ("run", "CPU", "wall ms", "thread CPU ms", "run-queue wait ms", "rest (steal, \"not running\") ms", "gaps", "gap max ms",
         "gaps > 0.5 / 1 ms", "steal (/proc/stat, all CPUs, 10 ms ticks), ms"),
    )
    for k, r in enumerate(out["runs"]):
        g = [x["ms"] for x in r["gaps"]]
        steal = "n/a" if r["steal_ms"] is None else f"{r['steal_ms']:.0f}"
        lines.append(f"| {k + 1} | {r['cpu']} | {r['wall_ms']:.0f} | {r['thread_cpu_ms']:.1f} | {r['run_queue_wait_ms']:.1f} | "
                     f"{r['not_running_ms']:.1f} | {len(g)} | {max(g) if g else 0:.2f} | {sum(x > 0.5 for x in g)} / "
                     f"{sum(x > 1 for x in g)} | {steal} |")
    write_text_atomic(path, "\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=("bare", "canary", "spin"))
    ap.add_argument("--cycle-ms", type=float, default=None, help="Period, ms (bare: 1; canary: 0.1).")
    ap.add_argument("--seconds", type=float, default=60.0, help="Length of each run (canary: the longest it runs).")
    ap.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority (0: normal scheduler).")
    ap.add_argument("--cpu", type=int, default=1, help="CPU to pin to (-1: no pinning).")
    ap.add_argument("--threshold-ms", type=float, default=None, help="Record wakes later than this (bare: 0.25; canary: 0.2).")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--spin-ms", type=float, default=None,
                    help="bare: spin the last SPIN ms before each slot instead of the loop clock's (0.2 ms on SCHED_FIFO).")
    ap.add_argument("--canary-cpu", type=int, default=-1,
                    help="bare: run a canary (0.1 ms, SCHED_FIFO) on this CPU beside each run and mark the late wakes "
                         "that overlap one of its own (both virtual CPUs stalled: the VM was paused). -1: none.")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results" / "pause_probe_1ms")
    ap.add_argument("--events", type=Path, default=None, help="canary: write the late events here (JSON).")
    ap.add_argument("--parent-pid", type=int, default=0, help="canary: the process that started it (it exits when that is gone).")
    args = ap.parse_args()
    canary = args.mode == "canary"
    cycle_s = (args.cycle_ms if args.cycle_ms is not None else (0.1 if canary else 1.0)) / 1e3
    threshold_s = (args.threshold_ms if args.threshold_ms is not None else (0.2 if canary else 0.25)) / 1e3
    if args.repeat < 1 or args.seconds <= 0 or cycle_s <= 0:
        ap.error("--repeat must be >= 1, --seconds and --cycle-ms > 0")
    rt = RealtimeConfig(priority=args.priority, cpu=args.cpu)
    if canary:
        if args.events is None:
            ap.error("canary needs --events FILE")
        stop = [False]
        signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops it (a Ctrl-C reaches the whole group)
        # end with the parent (PR_SET_PDEATHSIG = 1): a killed benchmark leaves no real-time canary behind
        if ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0) != 0:
            sys.exit(f"pause_probe canary: prctl(PR_SET_PDEATHSIG) failed: {os.strerror(ctypes.get_errno())}")
        if os.getppid() != (args.parent_pid or os.getppid()) or os.getppid() == 1:
            return  # the parent is already gone (this process was re-parented before the prctl)
        print("ready", flush=True)  # the parent waits for this line before it starts its loop
        res = periodic(cycle_s, args.seconds, threshold_s, rt, stop=stop, clock=PerfClock(spin_s=0.0))
        row = summarise(res, cycle_s)
        write_text_atomic(args.events, json.dumps(row))
        return
    load0 = list(os.getloadavg())
    runs = []
    for k in range(args.repeat):
        if args.mode == "spin":
            runs.append(spin(args.seconds, threshold_s, args.cpu))
            continue
        clock = None if args.spin_ms is None else PerfClock(spin_s=args.spin_ms / 1e3)
        if args.canary_cpu < 0:
            runs.append(summarise(periodic(cycle_s, args.seconds, threshold_s, rt, clock=clock), cycle_s))
            continue
        with Canary(args.canary_cpu, args.out.parent / f".{args.out.name}_canary{k}.json", priority=max(args.priority, 1)) as can:
            res = periodic(cycle_s, args.seconds, threshold_s, rt, clock=clock)
        row = summarise(res, cycle_s)
        for e in row["events"]:
            e["other_cpu_late_ms"] = overlapping(e["t_s"], e["late_ms"] / 1e3, can.events) * 1e3
        row["canary"] = {k2: can.row[k2] for k2 in ("cycle_ms", "wakes", "late_ms", "late_over_ms", "realtime")}
        runs.append(row)
    out = {
        "command": "OMP_NUM_THREADS=1 .venv/bin/python benchmarks/pause_probe.py " + " ".join(sys.argv[1:]),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0], "load_avg_end": list(os.getloadavg())},
        "load_avg_start": load0,
        "runs": runs,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out.with_suffix(".json"), json.dumps(out, indent=1))
    if args.mode == "spin":
        write_spin_md(out, args.out.with_suffix(".md"))
        for k, r in enumerate(runs):
            print(f"run {k + 1}: rest (steal) {r['not_running_ms']:.1f} ms of {r['wall_ms']:.0f}, run-queue wait "
                  f"{r['run_queue_wait_ms']:.1f} ms, {len(r['gaps'])} gaps, steal {r['steal_ms']} ms")
        return
    write_md(out, args.out.with_suffix(".md"))
    for k, r in enumerate(runs):
        print(f"run {k + 1}: {r['wakes']} wakes, late p99 {r['late_ms']['p99']:.3f} ms, max {r['late_ms']['max']:.3f} ms, "
              f"> 0.5/0.75/1 ms: {r['late_over_ms']}, steal {r['steal_ms']} ms")


if __name__ == "__main__":
    main()
