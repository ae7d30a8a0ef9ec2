"""Cycle compute latency of the online loop at 50 ms and at 1 ms cycles.

In-process (no LSL, so the numbers are the loop's own computation): a simulated participant's
session is paced into the loop by ``ArraySource`` on the real clock (``PerfClock``); each cycle
runs input vetting, the force source, Delta F, the fuzzy sub-motion classifier, ADC, the safety
layer and the (kinematic) robot. Compute latency = from the cycle's start to the command being
sent (exact per-cycle values, not histogram bins). Three force sources:

* ``stream``  - the newest sample of a force stream (no model: the loop's own overhead);
* ``fos``     - the FOS estimator (fast linear baseline);
* ``aga-tgnn`` - the paper's AGA-TGNN (small, 3 training epochs; speed does not depend on accuracy);
* ``stream`` without the fuzzy sub-motion classifier, to show its share.

    .venv/bin/python benchmarks/bench_runtime.py

Writes ``docs/results/runtime_bench.json`` and ``docs/results/runtime_bench.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from _common import plain_numpy_step, run_queue_wait_ns, steal_ms  # benchmarks/ is on sys.path
from pause_probe import Canary, overlapping

from myocollab.runtime.clock import PerfClock
from myocollab.runtime.config import ControllerConfig, RealtimeConfig, RuntimeConfig
from myocollab.runtime.factory import NullForceSource, build_controller
from myocollab.runtime.loop import STAGES, OnlineLoop
from myocollab.runtime.robot import KinematicRobot
from myocollab.runtime.sources import ArraySource

REPO = Path(__file__).resolve().parents[1]


class _NumpyADC:
    """ADC computed in plain numpy (Eq. 28 as ``AdaptiveAdmittanceController.gains``): the reference."""

    def __init__(self, adc) -> None:  # type: ignore[no-untyped-def]
        self.adc = adc

    def reset(self) -> None:
        pass

    def act(self, f: np.ndarray, df: np.ndarray) -> np.ndarray:
        from myocollab.safety import sanitize_velocity

        kp, kd = self.adc.gains(f)
        return sanitize_velocity((kp * f + kd * df / self.adc.cycle_s) / 1000.0, self.adc.v_max_m_s).velocity_m_s


def _numpy_classifier(fmax: float, dfmax: float):  # type: ignore[no-untyped-def]
    from myocollab.control.fuzzy import SubMotion, sub_motion_scores

    def classify(f: np.ndarray, df: np.ndarray) -> np.ndarray:
        z = sub_motion_scores(f, df, fmax, dfmax)
        out = np.argmax(z, axis=1)
        out[z.sum(axis=1) <= 0.0] = SubMotion.FA
        return out

    return classify


class _BackToBackClock:
    """Runs the cycles back to back (caches warm) while the sources see the paced time.

    ``now()`` = the scheduled (virtual) time of the current slot + the real time elapsed since the
    loop reached it, so stage stamps and compute latency are real durations, while the sources
    deliver the samples of one cycle per cycle; ``sleep_until`` jumps (no waiting)."""

    def __init__(self) -> None:
        self.t_virtual = 0.0
        self.t_real = time.perf_counter()

    def now(self) -> float:
        return self.t_virtual + (time.perf_counter() - self.t_real)

    def sleep_until(self, t_s: float) -> None:
        if t_s > self.t_virtual:
            self.t_virtual = t_s
        self.t_real = time.perf_counter()


class _WakeStampClock(PerfClock):
    """The loop's clock, stamping the thread's CPU time and run-queue wait when each wait ends.

    The last ``sleep_until`` before a cycle is its slot's wait (``OnlineLoop._run_cycles``: the
    pre-ingest waits come before it, nothing sleeps between it and the cycle), so in ``on_cycle``
    the difference to these stamps covers the cycle's work: wall time minus thread CPU time minus
    the run-queue wait (another guest task ran) is, as the cycle's work does not block, the steal
    the hypervisor reported for this virtual CPU in that interval (thread CPU time excludes steal:
    KVM steal clock with ``CONFIG_PARAVIRT_TIME_ACCOUNTING``). It is a lower bound on the time the
    virtual CPU did not run the guest: time spent in the host handling VM exits, or a stop the
    host does not report as steal, is charged to the thread as CPU time, and so are the guest's
    interrupts (no ``IRQ_TIME_ACCOUNTING``). One ``pread`` of ``/proc/thread-self/schedstat``
    (~2 us) per wait: only in the probed row."""

    def __init__(self, spin_s: float, schedstat_fd: int) -> None:
        super().__init__(spin_s=spin_s)
        self.fd = schedstat_fd
        self.wake_wall = 0.0
        self.wake_cpu_ns = 0
        self.wake_wait_ns = 0

    def sleep_until(self, t_s: float) -> None:
        super().sleep_until(t_s)
        self.wake_wait_ns = run_queue_wait_ns(self.fd)
        self.wake_cpu_ns = time.thread_time_ns()
        self.wake_wall = time.perf_counter()


class _PhasedSource(ArraySource):
    """An :class:`ArraySource` whose sample grid starts at its first pull minus ``phase_s``.

    The loop's first pull comes right at its first slot (nothing is pre-ingested before it), so
    every later slot sees the grid at the same phase: samples due ``phase_s`` (mod the sample
    period) before each slot. The phase decides whether a 50 ms slot's last 0.5 ms holds a sample
    (its cycle then consumes it: force stage ~0.015 vs ~0.04 ms); unpinned it is whatever the
    start-up gives, different per row.
    """

    def __init__(self, *args, phase_s: float, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kwargs)
        self.phase_s = phase_s
        self._started = False

    def pull(self):  # type: ignore[no-untyped-def]
        if not self._started:
            self._started = True
            self.t0_s = self.clock.now() - self.phase_s
        return super().pull()


def run_case(rec, force_kind: str, model, cycle_s: float, seconds: float, classify: bool = True,  # type: ignore[no-untyped-def]
             reference: bool = False, realtime_gc: bool = True, spin_whole: bool = True,
             rt_priority: int = 0, rt_cpu: int = -1, scheduler_reference: bool = False,
             back_to_back: bool = False, ingest: bool = True,
             ingest_cfg: dict[str, float] | None = None, warm: bool = True,
             phase_ms: float | None = None, canary_cpu: int = -1) -> dict[str, object]:
    """One row. ``canary_cpu`` >= 0 (the ``aga-tgnn-probed`` case): a ``pause_probe.py`` canary runs on
    that CPU beside the loop, and each cycle's work (from the slot's wake-up to ``on_cycle``) is
    split into thread CPU time, run-queue wait (``/proc/thread-self/schedstat``) and the rest (the
    steal on this CPU); every command sent after its deadline is classed by what was measured: the
    canary also late in the window [slot - the clock's final spin (0.2 ms), command] / the cycle woke more than half a
    cycle late / neither (its work split tells where the time went). The wake-up's own lateness is
    not split. Only the probed row does this per-cycle work; the other rows' ``on_cycle`` is as
    before."""
    from myocollab.force.streaming import StreamingForceEstimator

    rt = RealtimeConfig(priority=rt_priority, cpu=rt_cpu)
    probed = canary_cpu >= 0
    sstat = os.open("/proc/thread-self/schedstat", os.O_RDONLY) if probed else -1  # the thread that runs the loop
    clock: PerfClock | _BackToBackClock
    if back_to_back:
        clock = _BackToBackClock()
    else:
        clock = PerfClock.for_cycle(cycle_s, realtime=rt.enabled) if spin_whole else PerfClock()
        if probed:
            clock = _WakeStampClock(clock.spin_s, sstat)
    t0 = clock.now() + 0.01
    ctrl, classifier = build_controller(ControllerConfig(), cycle_s, 0.02)
    force_source = NullForceSource() if model is None else StreamingForceEstimator(model, fused=not reference)
    if reference:  # the same loop with the fuzzy classifier, ADC and the model step in plain numpy
        cc = ControllerConfig()
        ctrl, classifier = _NumpyADC(ctrl), _numpy_classifier(cc.force_max_n, cc.dforce_max_n)
        if model is not None and hasattr(model, "stepper"):
            st = model.stepper
            st.step = lambda lag, ang, state: plain_numpy_step(st, lag, ang, state)  # this instance only
    def source(x, name):  # type: ignore[no-untyped-def]
        if phase_ms is None:
            return ArraySource(x, rec.fs_hz, clock, t0, name, loop=True)
        return _PhasedSource(x, rec.fs_hz, clock, t0, name, loop=True, phase_s=phase_ms / 1e3)

    force_stream = source(rec.force, "force") if force_kind == "stream" else None
    loop = OnlineLoop(
        emg=source(rec.emg, "emg"),
        angles=source(rec.angles, "angles"),
        force_stream=force_stream,
        force_source=force_source,
        controller=ctrl,
        classifier=classifier if classify else None,
        robot=KinematicRobot(clock),
        clock=clock,
        cycle_s=cycle_s,
    )
    comp: list[float] = []
    stage: list[np.ndarray] = []

    late: list[float] = []
    sched: list[float] = []
    work_wall: list[float] = []  # probed: wake -> on_cycle, wall s / thread CPU s / run-queue wait s
    work_cpu: list[float] = []
    work_wait: list[float] = []

    def on_cycle(result) -> None:  # type: ignore[no-untyped-def]
        rec = result.record
        comp.append(rec.compute_s)
        late.append(float(rec.t_stage_s[-1] - rec.t_sched_s))
        stage.append(np.diff(rec.t_stage_s))

    def on_cycle_probed(result) -> None:  # type: ignore[no-untyped-def]
        """:func:`on_cycle` plus the probe's stamps (only in the probed row: the main rows' cycles do what they did)."""
        wait, cpu = run_queue_wait_ns(sstat), time.thread_time_ns()
        assert isinstance(clock, _WakeStampClock)
        work_wall.append(time.perf_counter() - clock.wake_wall)
        work_cpu.append((cpu - clock.wake_cpu_ns) / 1e9)
        work_wait.append((wait - clock.wake_wait_ns) / 1e9)
        on_cycle(result)
        sched.append(float(result.record.t_sched_s))

    clock.sleep_until(t0 + 0.05)  # after the kernels' warm-up in the loop's constructor
    if realtime_gc:  # run() collects and freezes once more: ~0.1 ms after this, not ~0.1-0.5 s
        gc.collect()
        gc.freeze()
    t_start = clock.now()
    for src in loop.streams.values():  # start the paced sources now (pinned ones at their first pull)
        if isinstance(src, ArraySource):
            src.t0_s = t_start
    steal0 = steal_ms()
    base = RuntimeConfig(cycle_s=cycle_s)
    rcfg = replace(base, ingest_s=(ingest_cfg or {}).get("ingest_s", base.ingest_s),
                   ingest_lead_s=(ingest_cfg or {}).get("ingest_lead_s", base.ingest_lead_s))
    ingest_s = rcfg.pre_ingest_s if ingest else 0.0  # what `runtime run` uses
    warm_stages = rcfg.warm_stages and warm and bool(ingest_s)
    canary = Canary(canary_cpu, Path(f"/tmp/bench_runtime_canary_{os.getpid()}.json")) if probed else None
    with canary if canary is not None else contextlib.nullcontext():
        stats = loop.run(duration_s=seconds, on_cycle=on_cycle_probed if probed else on_cycle, realtime_gc=realtime_gc, realtime=rt, ingest_s=ingest_s,
                         ingest_lead_s=rcfg.ingest_lead_s, warm_stages=warm_stages)
    steal1 = steal_ms()
    if probed:
        os.close(sstat)
    assert not probed or len(comp) == len(sched) == len(work_wall)
    # every command sent after its slot's deadline (the loop's own count also includes a cycle whose
    # bookkeeping after the command ran past the deadline)
    late_cmds: list[dict[str, object]] = []
    for i in np.flatnonzero(np.array(late) > cycle_s):
        wake = late[i] - comp[i]  # slot -> cycle start
        row: dict[str, object] = {"cycle": int(i), "slot_to_command_ms": late[i] * 1e3, "wake_late_ms": wake * 1e3,
                                  "compute_ms": comp[i] * 1e3}
        if probed:
            assert canary is not None
            # the window: from when the thread should have been running (its clock spins the last
            # spin_s before the slot) to the command
            lead = min(cycle_s, clock.spin_s) if isinstance(clock, PerfClock) else cycle_s
            o = overlapping(sched[i] - lead, late[i] + lead, canary.events)
            row["other_cpu_late_ms"] = o * 1e3
            row["work"] = {"wall_ms": work_wall[i] * 1e3, "thread_cpu_ms": work_cpu[i] * 1e3,
                           "run_queue_wait_ms": work_wait[i] * 1e3}
            row["cause"] = ("the other CPU's canary also late in the window (both CPUs held up: VM-wide?)" if o > 0 else
                            "late wake-up, the other CPU on time" if wake > 0.5 * cycle_s else
                            "slow cycle work")
        late_cmds.append(row)
    probe_rows: dict[str, object] = {}
    if probed:
        assert canary is not None
        ww, wc, wq = (np.array(x[1:]) * 1e3 for x in (work_wall, work_cpu, work_wait))
        gone = ww - wc - wq  # steal on this CPU in the cycle (a lower bound on the time its virtual CPU did not run), ms
        slow = np.flatnonzero(np.array(comp[1:]) * 1e3 > 0.25)  # compute above the target
        probe_rows = {
            "canary": {k: canary.row[k] for k in ("cycle_ms", "wakes", "late_ms", "late_over_ms", "realtime")},
            "work_ms": {"wall_p99": float(np.percentile(ww, 99)), "thread_cpu_p99": float(np.percentile(wc, 99)),
                        "not_running_p99": float(np.percentile(gone, 99)), "not_running_max": float(gone.max())},
            "compute_over_target": [{"cycle": int(j + 1), "compute_ms": float(comp[j + 1] * 1e3), "work_wall_ms": float(ww[j]),
                                     "work_thread_cpu_ms": float(wc[j]), "run_queue_wait_ms": float(wq[j]),
                                     "not_running_ms": float(gone[j])} for j in slow[:50]],
        }
    gc.unfreeze()
    if reference and model is not None and hasattr(model, "stepper"):
        model._stepper = None  # a fresh (compiled) stepper for later cases
    c = np.array(comp[1:]) * 1e3  # the first cycle carries start-up effects
    st = np.array(stage[1:]) * 1e3
    d2c = np.array(late[1:]) * 1e3
    label = force_kind if classify else f"{force_kind} (no fuzzy classifier)"
    return {
        "force": label + (" [plain-numpy stages: reference]" if reference else "")
        + ("" if realtime_gc else " [automatic GC: reference]")
        + ("" if spin_whole or cycle_s > PerfClock.SPIN_WHOLE_CYCLE_S else " [sleeping clock: reference]")
        + (" [normal scheduler: reference]" if scheduler_reference else "")
        + (" [back to back, warm caches: reference]" if back_to_back else "")
        + ("" if ingest or cycle_s < 2 * RuntimeConfig().ingest_s else " [one pull per cycle: reference]")
        + ("" if warm or not ingest_s else " [no warm stages: reference]")
        + (f" [canary on CPU {canary_cpu}, misses attributed: reference]" if probed else ""),
        "ingest_s": ingest_s,
        "phase_ms": phase_ms,
        "warm_stages": warm_stages,
        "warm_work_ms": stats.warm_work.summary_ms(),
        "warm_skipped": stats.warm_skipped,
        "ingest_lead_s": rcfg.ingest_lead_s if ingest_s else 0.0,
        "deadline_to_command_ms": {"p50": float(np.percentile(d2c, 50)), "p99": float(np.percentile(d2c, 99)),
                                   "max": float(d2c.max())},
        "ingest_work_ms": stats.ingest_work.summary_ms(),
        "realtime": stats.realtime,
        "wake_jitter_ms": stats.wake_jitter.summary_ms(),
        "steal_ms": steal1 - steal0 if steal0 >= 0 and steal1 >= 0 else None,
        "cycle_work_ms": stats.cycle_work.summary_ms(),
        "cycle_ms": cycle_s * 1e3,
        "cycles": stats.cycles,
        "deadline_misses": stats.deadline_misses,
        "deadline_misses_late_start": stats.late_start_misses,
        "commands_after_deadline": late_cmds,
        **probe_rows,
        "skipped_slots": stats.skipped_slots,
        "compute_ms": {
            "p50": float(np.percentile(c, 50)),
            "p99": float(np.percentile(c, 99)),
            "max": float(c.max()),
            "mean": float(c.mean()),
        },
        "stage_p50_ms": {name: float(np.percentile(st[:, i], 50)) for i, name in enumerate(STAGES[1:])},
        "stage_p99_ms": {name: float(np.percentile(st[:, i], 99)) for i, name in enumerate(STAGES[1:])},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds-50ms", type=float, default=30.0)
    ap.add_argument("--seconds-1ms", type=float, default=10.0)
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results" / "runtime_bench")
    ap.add_argument("--cases", default="stream,fos,aga-tgnn,stream-noclf,aga-tgnn-reference,aga-tgnn-autogc,aga-tgnn-normal,"
                    "aga-tgnn-sleep,aga-tgnn-warm,aga-tgnn-onepull,aga-tgnn-nowarm",
                    help="Comma-separated subset of stream, fos, aga-tgnn, stream-noclf, aga-tgnn-reference, "
                    "aga-tgnn-autogc (the loop with Python's automatic garbage collection, as before issue 14), "
                    "aga-tgnn-sleep (1 ms cycles on the sleeping clock, PerfClock() with a 0.2 ms final spin, as "
                    "before issue 14; at 50 ms the same as aga-tgnn), aga-tgnn-normal (the normal scheduler, "
                    "when --realtime-priority > 0), aga-tgnn-warm (the same cycles run back to back, caches warm), "
                    "aga-tgnn-onepull (50 ms cycles without pre-ingest: one pull per cycle, as before), "
                    "aga-tgnn-nowarm (50 ms cycles with pre-ingest but without warm stages, "
                    "RuntimeConfig.warm_stages = false, as before), aga-tgnn-probed (the main row with a pause_probe.py "
                    "canary on the other CPU and each command sent after its deadline attributed; not in the default set).")
    ap.add_argument("--cycles", default="50,1", help="Cycle lengths to run, ms (comma-separated, of 50 and 1).")
    ap.add_argument("--realtime-priority", type=int, default=0,
                    help="SCHED_FIFO priority of the loop's thread for the main rows (0: normal scheduler; "
                    "runtime.realtime); with > 0 the aga-tgnn-normal case adds the normal-scheduler reference row.")
    ap.add_argument("--realtime-cpu", type=int, default=-1, help="Pin the loop's thread to this CPU (-1: no pinning).")
    ap.add_argument("--ingest-ms", type=float, default=None,
                    help="Pre-ingest interval for the rows with pre-ingest, ms (default: RuntimeConfig's, 5).")
    ap.add_argument("--ingest-lead-ms", type=float, default=None,
                    help="Pre-ingest call before each slot, ms (default: RuntimeConfig's, 0.5).")
    ap.add_argument("--phase-ms", type=float, default=None,
                    help="Pin the sources' sample grid: samples due this long (mod 1 ms) before each slot. 0.25 puts one "
                    "sample into every 50 ms slot's last 0.5 ms (the slot's cycle consumes it: the worse case), 0.75 none. "
                    "Default: unpinned (the phase the start-up gives, different per row).")
    ap.add_argument("--md-only", action="store_true", help="Only rewrite OUT.md from an existing OUT.json.")
    args = ap.parse_args()
    if args.phase_ms is not None and not 0.0 <= args.phase_ms < 1.0:
        ap.error(f"--phase-ms must be in [0, 1) ms (the phase against the 1 kHz sample grid), got {args.phase_ms}")
    if "aga-tgnn-probed" in args.cases.split(",") and args.realtime_cpu < 0:
        ap.error("--cases aga-tgnn-probed needs --realtime-cpu N (its canary runs on another CPU than the loop's)")
    if args.md_only:
        write_md(json.loads(args.out.with_suffix(".json").read_text()), args.out)
        return
    torch.set_num_threads(1)
    load0 = os.getloadavg()
    from myocollab.force.registry import make_estimator
    from myocollab.sim.participant import Participant

    train = Participant(0).simulate_session(60.0, 0)
    test = Participant(0).simulate_session(20.0, 1)
    models: dict[str, object] = {"stream": None}
    fit_s = {}
    for name, hp in (("fos", {}), ("aga-tgnn", {"epochs": 3})):
        t = time.perf_counter()
        models[name] = make_estimator(name, **hp).fit(train)
        fit_s[name] = time.perf_counter() - t
    cases = []
    wanted = args.cases.split(",")
    rt, cpu = args.realtime_priority, args.realtime_cpu
    aga = models["aga-tgnn"]
    # keyword arguments of run_case per row (the main rows on the chosen scheduler)
    plan: list[dict[str, object]] = [
        {"force_kind": kind, "model": model, "rt_priority": rt, "rt_cpu": cpu} for kind, model in models.items() if kind in wanted
    ]
    if "stream-noclf" in wanted:
        plan.append({"force_kind": "stream", "model": None, "classify": False, "rt_priority": rt, "rt_cpu": cpu})
    if "aga-tgnn-reference" in wanted:
        plan.append({"force_kind": "aga-tgnn", "model": aga, "reference": True, "rt_priority": rt, "rt_cpu": cpu})
    if "aga-tgnn-autogc" in wanted:
        plan.append({"force_kind": "aga-tgnn", "model": aga, "realtime_gc": False, "rt_priority": rt, "rt_cpu": cpu})
    if "aga-tgnn-normal" in wanted and rt > 0:
        plan.append({"force_kind": "aga-tgnn", "model": aga, "scheduler_reference": True})
    if "aga-tgnn-sleep" in wanted:
        plan.append({"force_kind": "aga-tgnn", "model": aga, "spin_whole": False})
    if "aga-tgnn-warm" in wanted:
        plan.append({"force_kind": "aga-tgnn", "model": aga, "back_to_back": True, "rt_priority": rt, "rt_cpu": cpu})
    if "aga-tgnn-onepull" in wanted:
        plan.append({"force_kind": "aga-tgnn", "model": aga, "ingest": False, "rt_priority": rt, "rt_cpu": cpu})
    if "aga-tgnn-nowarm" in wanted:
        plan.append({"force_kind": "aga-tgnn", "model": aga, "warm": False, "rt_priority": rt, "rt_cpu": cpu})
    if "aga-tgnn-probed" in wanted:
        other = 0 if cpu != 0 else 1
        plan.append({"force_kind": "aga-tgnn", "model": aga, "canary_cpu": other, "rt_priority": rt, "rt_cpu": cpu})
    cycles = [(c, s) for c, s in ((0.05, args.seconds_50ms), (0.001, args.seconds_1ms)) if f"{c * 1e3:g}" in args.cycles.split(",")]
    ingest_cfg = {k: v / 1e3 for k, v in (("ingest_s", args.ingest_ms), ("ingest_lead_s", args.ingest_lead_ms))
                  if v is not None}
    for kw in plan:
        if ingest_cfg:
            kw["ingest_cfg"] = ingest_cfg
        if args.phase_ms is not None:
            kw["phase_ms"] = args.phase_ms
        for cycle_s, seconds in cycles:
            if kw.get("spin_whole") is False and cycle_s > PerfClock.SPIN_WHOLE_CYCLE_S:
                continue  # the same clock as the aga-tgnn row
            if kw.get("ingest") is False and RuntimeConfig(cycle_s=cycle_s).pre_ingest_s == 0:
                continue  # no pre-ingest at this cycle anyway: the same as the aga-tgnn row
            if kw.get("warm") is False and (RuntimeConfig(cycle_s=cycle_s).pre_ingest_s == 0 or not RuntimeConfig().warm_stages):
                continue  # no warm stages at this cycle (they need pre-ingest) or at all: the same as the aga-tgnn row
            res = run_case(test, cycle_s=cycle_s, seconds=seconds, **kw)  # type: ignore[arg-type]
            cases.append(res)
            comp = res["compute_ms"]
            assert isinstance(comp, dict)
            print(f"{res['force']:>9} {cycle_s * 1e3:>4.0f} ms: p50 {comp['p50']:.3f} p99 {comp['p99']:.3f} max {comp['max']:.3f} ms, misses {res['deadline_misses']}/{res['cycles']}")
    load = os.getloadavg()
    out = {
        "command": "nice -n 5 .venv/bin/python benchmarks/bench_runtime.py " + " ".join(sys.argv[1:]),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "torch_threads": 1, "load_avg_end": load},
        "fit_s": fit_s,
        "target_p99_ms": 0.25,
        "load_avg_start": load0,
        "realtime_priority": args.realtime_priority,
        "realtime_cpu": args.realtime_cpu,
        "cases": cases,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(out, indent=2))
    write_md(out, args.out)


def _d2c(row: dict[str, object]) -> str:
    """'p50 / p99' of the slot-to-command latency of a row ('n/a' in results written before it)."""
    d = row.get("deadline_to_command_ms")
    return f"{d['p50']:.3f} / {d['p99']:.3f}" if isinstance(d, dict) else "n/a"


def _misses(row: dict[str, object]) -> str:
    """'N' or 'N (K late start)': the deadline misses, and those whose cycle started more than half a cycle late."""
    k = row.get("deadline_misses_late_start")
    return f"{row['deadline_misses']}" + (f" ({k} late start)" if k else "")


def write_md(out: dict[str, object], path: Path) -> None:
    """Write the Markdown report of a results dict (``path.md``) from its JSON content."""
    cases = out["cases"]
    assert isinstance(cases, list)
    machine = out["machine"]
    assert isinstance(machine, dict)
    load: list[float] = machine["load_avg_end"]
    load0: list[float] = out["load_avg_start"]  # type: ignore[assignment]
    words = str(out["command"]).split()  # results written before these two fields: read the command line

    def _opt(name: str, default: int) -> int:
        return int(words[words.index(name) + 1]) if name in words else default

    rt = out.get("realtime_priority", _opt("--realtime-priority", 0))
    rt_cpu = out.get("realtime_cpu", _opt("--realtime-cpu", -1))
    assert isinstance(rt, int) and isinstance(rt_cpu, int)
    lines = [
        "# Runtime cycle latency",
        "",
        f"Command: `{out['command']}` (run {out['date_utc']}; {os.cpu_count()} CPUs, "
        f"load average at the end {load[0]:.1f}/{load[1]:.1f}/{load[2]:.1f}; torch 1 thread)."
        + (f" Sample grid pinned: samples due {cases[0].get('phase_ms'):g} ms (mod 1 ms) before each slot (`--phase-ms`)."
           if cases and cases[0].get("phase_ms") is not None else " Sample grid not pinned (its phase against the slots "
           "differs per row: a 50 ms slot whose last 0.5 ms holds a sample has a ~0.025 ms dearer force stage)."),
        "",
        "Compute latency = cycle start -> velocity command sent (inputs, force, Delta F, fuzzy, ADC, safety, robot).",
        "In-process sources (no LSL). Target (issue 14): p99 <= 0.25 ms at both cycles with AGA-TGNN, "
        "zero deadline misses in 60 s at 1 ms. The `[plain-numpy stages: reference]` row runs the same loop "
        "in the same process with the fuzzy classifier, ADC and the model's LSTM step in plain numpy and the force estimator "
        "on its stage-by-stage path (the implementations before the compiled kernels and the fused chunk "
        "kernel), for a ratio measured under the same load; the "
        "`[automatic GC: reference]` row runs the loop with Python's automatic garbage collection (`realtime_gc=False`, "
        "as before issue 14) instead of collecting in the cycles' slack; the `[sleeping clock: reference]` row "
        "runs 1 ms cycles on `PerfClock()` (sleep, then spin the last 0.2 ms, as before issue 14) instead of "
        "`PerfClock.for_cycle`, which spins through the whole slack of cycles <= 2 ms. The "
        "`[back to back, warm caches: reference]` row runs the same cycles without waiting between them (the sources "
        "still deliver one cycle's samples per cycle), i.e. what a cycle costs when its code and data are in the caches; "
        "its deadline-miss count means nothing. "
        "Pre-ingest (`runtime.ingest_s` 5 ms and `runtime.ingest_lead_s` 0.5 ms, the defaults; used for cycles >= 10 ms): "
        "while the loop waits for the next slot it pulls and consumes the samples that arrived, every 5 ms and once more "
        "0.5 ms before the slot (`OnlineLoop.ingest`; outputs bit-identical to one pull per cycle, tested), so a 50 ms cycle "
        "handles only its last 0.5 ms of samples; the `[one pull per cycle: reference]` row runs 50 ms cycles without it "
        "(as before). The time of those calls is outside the compute latency and is reported below; a call that runs past "
        "the slot delays the cycle's start, which the `deadline -> command` column (slot time to command sent: wake-up "
        "delay + compute) includes. "
        "Warm stages (`runtime.warm_stages`, default on, with pre-ingest only): after the last pre-ingest call before each "
        "slot the loop runs the classifier kernel, a copy of the controller and a scratch safety layer on scratch inputs, so "
        "the slot's cycle finds that code in the CPU caches (outputs unchanged, tested); the `[no warm stages: reference]` "
        "row runs without it, and its CPU time per cycle is reported below.",
        f"Load average at the start {load0[0]:.1f}/{load0[1]:.1f}/{load0[2]:.1f}.",
        "",
        (f"Scheduling of the main rows: the loop's thread on SCHED_FIFO priority {rt}"
         + (f", pinned to CPU {rt_cpu}" if rt_cpu >= 0 else "")
         + " (`OnlineLoop.run(realtime=RealtimeConfig(...))`, `runtime.realtime`; the clock sleeps and spins the last 0.2 ms, "
         "`PerfClock.for_cycle(cycle_s, realtime=True)`); the `[normal scheduler: reference]` row runs the same loop on "
         "Linux's normal scheduler with `PerfClock.for_cycle(cycle_s)`."
         if rt > 0 else "Scheduling: Linux's normal scheduler (no `--realtime-priority`)."),
        "Applied per row (`LoopStats.realtime`): "
        + "; ".join(sorted({f"{r['realtime'].get('policy', '?')} {r['realtime'].get('priority', 0)}"  # type: ignore[union-attr]
                             + (f" refused: {r['realtime'].get('refused')}" if r["realtime"].get("refused") else "")  # type: ignore[union-attr]
                             for r in cases})) + ".",
        "",
        "| force source | cycle | cycles | p50 ms | p99 ms | max ms | deadline -> command p50 / p99 ms | deadline misses | hypervisor steal during the row, ms | stage p50 ms: inputs / force / fuzzy / control / safety / send |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in cases:
        c = r["compute_ms"]
        s50, s99 = r["stage_p50_ms"], r["stage_p99_ms"]
        assert isinstance(c, dict) and isinstance(s50, dict) and isinstance(s99, dict)
        lines.append(
            f"| {r['force']} | {r['cycle_ms']:g} ms | {r['cycles']} | {c['p50']:.3f} | {c['p99']:.3f} | {c['max']:.3f} | "
            f"{_d2c(r)} | {_misses(r)} | {'n/a' if r.get('steal_ms') is None else format(r['steal_ms'], '.0f')} | " + " / ".join(f"{s50[k]:.3f}" for k in ("inputs", "force", "classify", "control", "safety", "sent")) + " |"
        )
    lines.append("")
    by = {(r["force"], r["cycle_ms"]): r["compute_ms"] for r in cases}
    misses = {(r["force"], r["cycle_ms"]): (r["deadline_misses"], r["cycles"]) for r in cases}
    for cyc in (50.0, 1.0):
        a, g = misses.get(("aga-tgnn", cyc)), misses.get(("aga-tgnn [normal scheduler: reference]", cyc))
        ca, cg = by.get(("aga-tgnn", cyc)), by.get(("aga-tgnn [normal scheduler: reference]", cyc))
        if a and g and isinstance(ca, dict) and isinstance(cg, dict):
            lines.append(f"AGA-TGNN at {cyc:g} ms: deadline misses {a[0]} / {a[1]} on SCHED_FIFO, {g[0]} / {g[1]} on the "
                         f"normal scheduler; compute p99 {ca['p99']:.3f} vs {cg['p99']:.3f} ms.")
    for cyc in (50.0, 1.0):
        ca, cw = by.get(("aga-tgnn", cyc)), by.get(("aga-tgnn [back to back, warm caches: reference]", cyc))
        if isinstance(ca, dict) and isinstance(cw, dict):
            lines.append(f"AGA-TGNN at {cyc:g} ms: compute p50 {ca['p50']:.3f} / p99 {ca['p99']:.3f} ms on the paced clock, "
                         f"{cw['p50']:.3f} / {cw['p99']:.3f} ms when the same cycles run back to back with warm caches "
                         f"({ca['p50'] / cw['p50']:.1f}x at p50).")
    for r in cases:
        iw = r.get("ingest_work_ms")
        if isinstance(iw, dict) and iw.get("n") and r["cycles"]:
            per_cycle = iw["mean"] * iw["n"] / r["cycles"]
            lines.append(f"{r['force']} at {r['cycle_ms']:g} ms: pre-ingest every {r['ingest_s'] * 1e3:g} ms and "
                         f"{r.get('ingest_lead_s', 0.0) * 1e3:g} ms before the slot, "
                         f"{iw['n'] / r['cycles']:.1f} calls per cycle, p50 {iw['p50']:.3f} / p99 {iw['p99']:.3f} ms per call, "
                         f"{per_cycle:.3f} ms per cycle in all (outside the compute latency).")
    for r in cases:
        ww = r.get("warm_work_ms")
        if isinstance(ww, dict) and ww.get("n") and r["cycles"]:
            lines.append(f"{r['force']} at {r['cycle_ms']:g} ms: warm stages (`RuntimeConfig.warm_stages`) after the last "
                         f"pre-ingest call, p50 {ww['p50']:.3f} / p99 {ww['p99']:.3f} ms per cycle (outside the compute latency)"
                         + (f"; {r['warm_skipped']} skipped (less than their cost left before the slot)."
                            if r.get("warm_skipped") else "."))
    ca, cn = by.get(("aga-tgnn", 50.0)), by.get(("aga-tgnn [no warm stages: reference]", 50.0))
    if isinstance(ca, dict) and isinstance(cn, dict):
        lines.append(f"AGA-TGNN at 50 ms: compute p50 {ca['p50']:.3f} / p99 {ca['p99']:.3f} ms with warm stages, "
                     f"{cn['p50']:.3f} / {cn['p99']:.3f} ms without.")
    ca, co = by.get(("aga-tgnn", 50.0)), by.get(("aga-tgnn [one pull per cycle: reference]", 50.0))
    if isinstance(ca, dict) and isinstance(co, dict):
        lines.append(f"AGA-TGNN at 50 ms: compute p50 {ca['p50']:.3f} / p99 {ca['p99']:.3f} ms with pre-ingest, "
                     f"{co['p50']:.3f} / {co['p99']:.3f} ms with one pull per cycle.")
    spin_row = "aga-tgnn [normal scheduler: reference]" if rt > 0 else "aga-tgnn"
    a, g = misses.get((spin_row, 1.0)), misses.get(("aga-tgnn [sleeping clock: reference]", 1.0))
    if a and g:
        lines.append(f"AGA-TGNN at 1 ms on the normal scheduler: deadline misses {a[0]} / {a[1]} spinning through the slack, "
                     f"{g[0]} / {g[1]} on the sleeping clock.")
    stolen = [(r["steal_ms"], r["deadline_misses"]) for r in cases
              if r["cycle_ms"] == 1.0 and r.get("steal_ms") is not None and "back to back" not in r["force"]]
    if len(stolen) >= 3:
        rho = float(np.corrcoef(np.array(stolen, dtype=float).T)[0, 1])
        lines.append(f"1 ms rows: correlation of deadline misses with the hypervisor's steal time during the row "
                     f"r = {rho:.2f} over {len(stolen)} rows.")
    for cyc in (50.0, 1.0):
        a, g = misses.get(("aga-tgnn", cyc)), misses.get(("aga-tgnn [automatic GC: reference]", cyc))
        if a and g:
            lines.append(f"AGA-TGNN at {cyc:g} ms: deadline misses {a[0]} / {a[1]} with the GC in the slack, "
                         f"{g[0]} / {g[1]} with automatic GC.")
    for cyc in (50.0, 1.0):
        new_c, ref_c = by.get(("aga-tgnn", cyc)), by.get(("aga-tgnn [plain-numpy stages: reference]", cyc))
        if isinstance(new_c, dict) and isinstance(ref_c, dict):
            lines.append(
                f"AGA-TGNN at {cyc:g} ms: compute p50 {new_c['p50']:.3f} ms vs {ref_c['p50']:.3f} ms with plain-numpy "
                f"stages ({ref_c['p50'] / new_c['p50']:.1f}x), p99 {new_c['p99']:.3f} vs {ref_c['p99']:.3f} ms "
                f"({ref_c['p99'] / new_c['p99']:.1f}x)."
            )
    for r in cases:
        lc = r.get("commands_after_deadline")
        if not isinstance(lc, list) or not lc:
            continue
        parts = []
        for m in lc:
            txt = (f"cycle {m['cycle']}: command {m['slot_to_command_ms'] - r['cycle_ms']:.2f} ms after the deadline "
                   f"(wake-up {m['wake_late_ms']:.2f} ms late, compute {m['compute_ms']:.2f} ms)")
            if "cause" in m:
                w = m["work"]
                txt += (f"; other CPU late {m['other_cpu_late_ms']:.2f} ms; work {w['wall_ms']:.2f} ms wall, "
                        f"{w['thread_cpu_ms']:.2f} ms thread CPU, {w['run_queue_wait_ms']:.2f} ms run-queue wait: {m['cause']}")
            parts.append(txt)
        lines.append(f"{r['force']} at {r['cycle_ms']:g} ms, commands sent after the deadline: " + "; ".join(parts) + ".")
    for r in cases:
        over = r.get("compute_over_target")
        wk = r.get("work_ms")
        if isinstance(over, list) and isinstance(wk, dict):
            lines.append(f"{r['force']} at {r['cycle_ms']:g} ms: cycle work (wake-up to the end of the cycle's bookkeeping) "
                         f"p99 {wk['wall_p99']:.3f} ms wall, {wk['thread_cpu_p99']:.3f} ms thread CPU; steal on this CPU (wall - thread "
                         f"CPU - run-queue wait: a lower bound on the time the virtual CPU did not run) p99 {wk['not_running_p99']:.3f} / "
                         f"max {wk['not_running_max']:.3f} ms. "
                         f"{len(over)} cycle(s) with compute above 0.25 ms"
                         + (": " + "; ".join(f"cycle {o['cycle']} compute {o['compute_ms']:.3f} ms, work {o['work_wall_ms']:.3f} ms wall / "
                                            f"{o['work_thread_cpu_ms']:.3f} ms CPU, steal {o['not_running_ms']:.3f} ms"
                                            for o in over[:10]) if over else "") + ".")
        can = r.get("canary")
        if isinstance(can, dict):
            lines.append(f"{r['force']} at {r['cycle_ms']:g} ms: its canary (`pause_probe.py canary`, "
                         f"{can['cycle_ms']:g} ms sleeps, {can['realtime']['policy']} on CPUs {can['realtime']['cpus']}) woke "
                         f"{can['wakes']} times, late p99 {can['late_ms']['p99']:.3f} / max {can['late_ms']['max']:.3f} ms, "
                         f"{can['late_over_ms']['0.5']} wakes > 0.5 ms late.")
    lines.append("")
    path.with_suffix(".md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
