"""The online human-in-the-loop control cycle.

Each cycle (``RuntimeConfig.cycle_s``, default 50 ms) the loop

1. reads the robot state (contact force) and pulls whatever EMG, angle (and optionally
   force-stream) samples arrived, vetting them with :class:`~myocollab.runtime.sources.InputGuard`;
2. feeds the accepted EMG, with the angles aligned to its timestamps by sample-and-hold, to the
   :class:`~myocollab.interfaces.ForceSource` (the offline force model's streaming form);
3. computes Delta F_d[t] = F_d[t] - F_d[t-1] (per control cycle, Section 3.3.1);
4. classifies the sub-motion (fuzzy rules of Table 1 / Eq. 23, from ``control.fuzzy``);
5. asks the :class:`~myocollab.interfaces.Controller` for v[t] = pi(F_d[t], Delta F_d[t]);
6. passes the request through the :class:`~myocollab.runtime.safety.SafetyLayer` and sends the
   result to the :class:`~myocollab.interfaces.Robot`;
7. publishes force and command to the sinks (LSL outlets) and hands everything to the recorder.

Every stage is time-stamped on the injected :class:`~myocollab.runtime.clock.Clock`. The loop
itself holds no computation of its own beyond the difference of step 3: all models are the
offline objects, called in their streaming form.
"""

from __future__ import annotations

import copy
import gc
import logging
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from myocollab.config import CONTROL_CYCLE_S
from myocollab.interfaces import Controller, ForceSource, Robot
from myocollab.runtime.clock import Clock, PerfClock
from myocollab.runtime.config import RealtimeConfig
from myocollab.runtime.realtime import realtime_scheduling
from myocollab.runtime.safety import OperatorStop, SafetyDecision, SafetyLayer, Stop
from myocollab.runtime.sources import (
    ChannelCountError,
    Chunk,
    GuardResult,
    InputGuard,
    SampleHold,
    SampleSource,
    StreamLostError,
)
from myocollab.runtime.stats import LatencyHistogram

log = logging.getLogger("myocollab.runtime")

#: Clock reads taken in every cycle, in order.
STAGES: tuple[str, ...] = ("start", "inputs", "force", "classify", "control", "safety", "sent")

_CLAMPED = int(Stop.CLAMPED)
_FAULT = int(Stop.FAULT)
_F64 = np.dtype(np.float64)
_FLAG_BITS: tuple[tuple[int, str], ...] = tuple((int(f), str(f.name)) for f in Stop if f)

#: ``input_event`` codes stored per stream and cycle (what replay must reproduce).
EVENT_OK, EVENT_CHANNELS, EVENT_LOST = 0, 1, 2


class Sink(Protocol):
    """Something that takes one vector per cycle (an LSL outlet, a list in tests)."""

    def push(self, values: np.ndarray) -> None: ...


#: Sub-motion classifier: ``(force (3,) N, dforce (3,) N) -> sub-motion per axis (3,) int``
#: (``control.fuzzy.FuzzySubMotionClassifier.classify``); -1 means unknown.
Classifier = Callable[[np.ndarray, np.ndarray], np.ndarray]


class HeldForce:
    """:class:`~myocollab.interfaces.ForceSource` that returns the newest sample of a force stream.

    Used when ``force.kind == "stream"``: the loop feeds it the accepted samples of the force
    inlet (e.g. the simulator's true force), so the rest of the loop can be tested without a
    trained model.
    """

    def __init__(self, n_axes: int = 3) -> None:
        self.n_axes = n_axes
        self.reset()

    def reset(self) -> None:
        self.value_n = np.zeros(self.n_axes)

    def feed(self, result: GuardResult) -> None:
        if result.fresh:
            self.value_n = result.samples[-1].copy()

    def update(self, emg: np.ndarray, angles: np.ndarray | None) -> np.ndarray:
        return self.value_n.copy()


class _PreIngest:
    """What :meth:`OnlineLoop.ingest` gathered of the current cycle so far.

    Per stream: the raw chunks in arrival order, summed raw and accepted counts, the cycle's
    first input event (and refused width) and whether any sample was accepted; the EMG rows
    not consumed yet (their angle is not final); the newest estimate; whether the estimator
    failed.
    """

    __slots__ = ("n_channels", "chunks", "n_received", "n_accepted", "events", "bad", "fresh", "pending_x", "pending_t",
                 "force", "failed")

    def __init__(self, inputs: tuple[tuple[str, SampleSource, InputGuard], ...]) -> None:
        keys = [k for k, _, _ in inputs]
        self.n_channels = {k: int(src.n_channels) for k, src, _ in inputs}
        self.chunks: dict[str, list[Chunk]] = {k: [] for k in keys}
        self.n_received = dict.fromkeys(keys, 0)
        self.n_accepted = dict.fromkeys(keys, 0)
        self.events = dict.fromkeys(keys, EVENT_OK)
        self.bad = dict.fromkeys(keys, 0)
        self.fresh = dict.fromkeys(keys, False)
        self.pending_x: list[np.ndarray] = []
        self.pending_t: list[np.ndarray] = []
        self.force: np.ndarray | None = None
        self.failed = False

    def add(self, results: dict[str, GuardResult], raw: dict[str, Chunk], events: dict[str, int],
            bad: dict[str, int]) -> None:
        """Account one pull of every stream (:meth:`OnlineLoop._pull_all`'s results)."""
        for key, result in results.items():
            chunk, event = raw[key], events[key]
            if chunk.samples.shape[0]:
                self.chunks[key].append(chunk)
            self.n_received[key] += result.n_received
            n = result.samples.shape[0]
            self.n_accepted[key] += n
            if event != EVENT_OK and self.events[key] == EVENT_OK:
                self.events[key], self.bad[key] = event, bad[key]
            # a stream with an input event this cycle is not fresh (as with one pull per cycle,
            # where the faulty pull delivers nothing), whatever arrived before the event
            self.fresh[key] = (self.fresh[key] or n > 0) and self.events[key] == EVENT_OK

    def merged_raw(self) -> dict[str, Chunk]:
        """The cycle's raw chunk per stream: every pull's rows concatenated (what is logged)."""
        out: dict[str, Chunk] = {}
        for key, parts in self.chunks.items():
            if len(parts) == 1:
                out[key] = parts[0]
            elif parts:
                out[key] = Chunk(np.concatenate([c.samples for c in parts]), np.concatenate([c.timestamps for c in parts]))
            else:
                out[key] = Chunk.empty(self.n_channels[key])
        return out

    def take_pending(self) -> tuple[np.ndarray, np.ndarray]:
        """The EMG rows (m, C) and stamps (m,) waiting to be consumed, removed from the queue."""
        xs, ts = self.pending_x, self.pending_t
        self.pending_x, self.pending_t = [], []
        if len(xs) == 1:
            return xs[0], ts[0]
        return np.concatenate(xs), np.concatenate(ts)


@dataclass
class CycleRecord:
    """Everything one cycle received, decided and sent (one row of a session recording).

    Attributes
    ----------
    cycle : int
        Index from 0.
    t_sched_s : float
        Scheduled start, s (loop clock).
    t_stage_s : ndarray, shape (len(STAGES),), s
        Clock reads at the stages of :data:`STAGES`.
    late_streak : int
        Consecutive missed deadlines before this cycle (safety input).
    operator_stop : bool
        Stop button seen this cycle (safety input).
    n_received, n_accepted : dict of str -> int
        Raw and accepted sample counts per stream.
    input_event : dict of str -> int
        :data:`EVENT_OK`, :data:`EVENT_CHANNELS` or :data:`EVENT_LOST` per stream.
    bad_width : dict of str -> int
        Width of a refused chunk (0 when none).
    force_n, dforce_n : ndarray, shape (3,), N
        F_d[t] and Delta F_d[t].
    submotion : ndarray, shape (3,), int
        Sub-motion per axis (``control.fuzzy.SubMotion``; -1 unknown).
    v_request_m_s, v_command_m_s : ndarray, shape (3,), m/s
        Controller output and the command actually sent.
    flags : int
        :class:`~myocollab.runtime.safety.Stop` bits.
    robot_t_s : float
    robot_position_m, robot_contact_n : ndarray, shape (3,)
        Robot state read at the start of the cycle.
    """

    cycle: int
    t_sched_s: float
    t_stage_s: np.ndarray
    late_streak: int
    operator_stop: bool
    n_received: dict[str, int]
    n_accepted: dict[str, int]
    input_event: dict[str, int]
    bad_width: dict[str, int]
    force_n: np.ndarray
    dforce_n: np.ndarray
    submotion: np.ndarray
    v_request_m_s: np.ndarray
    v_command_m_s: np.ndarray
    flags: int
    robot_t_s: float
    robot_position_m: np.ndarray
    robot_contact_n: np.ndarray

    @property
    def compute_s(self) -> float:
        """From the cycle's start to the command being sent, s."""
        return float(self.t_stage_s[-1] - self.t_stage_s[0])

    @property
    def stopped(self) -> bool:
        return bool(self.flags & ~_CLAMPED)


@dataclass
class CycleResult:
    """A :class:`CycleRecord` and the raw chunks of each stream (for the recorder)."""

    record: CycleRecord
    raw: dict[str, Chunk]


@dataclass
class LoopStats:
    """Counters and latency histograms of a run."""

    cycles: int = 0
    deadline_misses: int = 0
    #: of the deadline misses, those whose cycle started more than half a cycle after its slot: the
    #: time went before the cycle's own work (the thread was woken late: another process, the
    #: hypervisor, an interrupt; or the previous cycle or a pre-ingest call ran past the slot)
    late_start_misses: int = 0
    skipped_slots: int = 0
    #: warm-ups (``run(warm_stages=True)``) not run because less time than their cost was left before the slot
    warm_skipped: int = 0
    max_late_streak: int = 0
    stopped_cycles: int = 0
    flag_counts: dict[str, int] = field(default_factory=dict)
    realtime: dict[str, object] = field(default_factory=dict)
    compute: LatencyHistogram = field(default_factory=LatencyHistogram)
    cycle_work: LatencyHistogram = field(default_factory=LatencyHistogram)
    ingest_work: LatencyHistogram = field(default_factory=LatencyHistogram)
    warm_work: LatencyHistogram = field(default_factory=LatencyHistogram)
    wake_jitter: LatencyHistogram = field(default_factory=LatencyHistogram)
    stages: dict[str, LatencyHistogram] = field(
        default_factory=lambda: {name: LatencyHistogram() for name in STAGES[1:]}
    )

    def add(self, rec: CycleRecord) -> None:
        self.cycles += 1
        t = rec.t_stage_s.tolist()  # Python floats: cheaper arithmetic than numpy scalars
        self.compute.add(t[-1] - t[0])
        self.wake_jitter.add(t[0] - rec.t_sched_s)
        stages = self.stages
        for i, name in enumerate(STAGES[1:], start=1):
            stages[name].add(t[i] - t[i - 1])
        if rec.flags:
            if rec.flags & ~_CLAMPED:
                self.stopped_cycles += 1
            for bit, key in _FLAG_BITS:
                if rec.flags & bit:
                    self.flag_counts[key] = self.flag_counts.get(key, 0) + 1

    def summary(self) -> dict[str, object]:
        """JSON-ready summary (latencies in ms)."""
        return {
            "cycles": self.cycles,
            "deadline_misses": self.deadline_misses,
            "deadline_misses_late_start": self.late_start_misses,
            "skipped_slots": self.skipped_slots,
            "warm_skipped": self.warm_skipped,
            "max_late_streak": self.max_late_streak,
            "stopped_cycles": self.stopped_cycles,
            "flag_counts": dict(self.flag_counts),
            "realtime": dict(self.realtime),
            "compute_ms": self.compute.summary_ms(),
            "cycle_work_ms": self.cycle_work.summary_ms(),
            "ingest_work_ms": self.ingest_work.summary_ms(),
            "warm_work_ms": self.warm_work.summary_ms(),
            "wake_jitter_ms": self.wake_jitter.summary_ms(),
            "stages_ms": {k: v.summary_ms() for k, v in self.stages.items()},
        }


class Recorder(Protocol):
    """Receives every cycle (``runtime.recorder.SessionRecorder``)."""

    def append(self, result: CycleResult) -> None: ...

    def close(self) -> None: ...


class OnlineLoop:
    """The control cycle (see the module docstring).

    Parameters
    ----------
    emg : SampleSource
        EMG inlet, C channels, mV.
    force_source : ForceSource
        Streaming force estimator (``force.streaming.StreamingForceEstimator``) or, with
        ``force_stream``, ignored in favour of the stream.
    controller : Controller
        Maps (F, dF) to a velocity request.
    robot : Robot
        Receives the safe command.
    clock : Clock
        Time base (``PerfClock`` live, ``FakeClock`` in tests and replay).
    cycle_s : float
        Control cycle, s.
    angles : SampleSource, optional
        Joint-angle inlet (A channels, degrees), aligned to EMG by sample-and-hold.
    force_stream : SampleSource, optional
        A force inlet (N) whose newest sample is used as F_d instead of the estimator.
    classifier : callable, optional
        Sub-motion classifier; None records -1.
    safety : SafetyLayer, optional
        Default: :class:`SafetyLayer` with default limits.
    operator : OperatorStop, optional
        The stop button (shared with signal handlers / key listeners).
    sinks : dict, optional
        ``{"force": Sink, "velocity": Sink}``, each optional.
    recorder : Recorder, optional
        Receives every :class:`CycleResult`.
    """

    def __init__(
        self,
        emg: SampleSource,
        force_source: ForceSource,
        controller: Controller,
        robot: Robot,
        clock: Clock,
        cycle_s: float = CONTROL_CYCLE_S,
        *,
        angles: SampleSource | None = None,
        force_stream: SampleSource | None = None,
        classifier: Classifier | None = None,
        safety: SafetyLayer | None = None,
        operator: OperatorStop | None = None,
        sinks: dict[str, Sink] | None = None,
        recorder: Recorder | None = None,
    ) -> None:
        if not cycle_s > 0:
            raise ValueError(f"cycle_s must be > 0, got {cycle_s}")
        self.emg = emg
        self.angles = angles
        self.force_stream = force_stream
        self.force_source: ForceSource = force_source
        self.held_force = HeldForce() if force_stream is not None else None
        self.controller = controller
        self.robot = robot
        self.clock = clock
        self.cycle_s = float(cycle_s)
        self.classifier = classifier
        self.safety = safety or SafetyLayer()
        self.operator = operator or OperatorStop()
        self.sinks = dict(sinks or {})
        self.recorder = recorder
        self.streams: dict[str, SampleSource] = {"emg": emg}
        if angles is not None:
            self.streams["angles"] = angles
        if force_stream is not None:
            self.streams["force"] = force_stream
        self.guards = {k: InputGuard(f"{k}:{s.name}", s.n_channels) for k, s in self.streams.items()}
        #: (key, source, guard) per stream, in pull order (the cycle's input loop)
        self._inputs = tuple((k, s, self.guards[k]) for k, s in self.streams.items())
        self._events_ok = dict.fromkeys(self.streams, EVENT_OK)  # copied per pull (input events, refused widths)
        self._bad_none = dict.fromkeys(self.streams, 0)
        self.hold = SampleHold(angles.n_channels) if angles is not None else None
        self.stats = LoopStats()
        # A classifier that is a bound ``classify`` of an object with ``classify_into`` (the fuzzy
        # classifier) is called allocation-free; compiled kernels are compiled (or loaded from
        # their cache) now, so the first cycle carries no JIT cost.
        owner = getattr(classifier, "__self__", None)
        self._classify_into: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = getattr(
            owner, "classify_into", None
        )
        for obj in (owner, controller, force_source, self.hold, *self.guards.values()):
            warm = getattr(obj, "warm_up", None)
            if callable(warm):
                warm()
        self._submotion_buf = np.empty(3, dtype=np.int64)
        self._unknown = np.full(3, -1, dtype=np.int64)
        self._unknown.setflags(write=False)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Start of a trial: forget filter, controller and safety state."""
        self.force_source.reset()
        self.controller.reset()
        self.safety.reset()
        for g in self.guards.values():
            g.reset()
        if self.hold is not None:
            self.hold.reset()
        if self.held_force is not None:
            self.held_force.reset()
        self.cycle = 0
        self.force_n = np.zeros(3)
        self._prev_force: np.ndarray | None = None
        self.n_waiting_for_angles = 0
        self.last: CycleRecord | None = None
        self._pre: _PreIngest | None = None

    # ------------------------------------------------------------------ one cycle
    def _pull_all(self) -> tuple[dict[str, GuardResult], dict[str, Chunk], dict[str, int], dict[str, int]]:
        """Pull and vet every stream in order: (vetted results, raw chunks, input events, refused widths).

        A lost publisher or a changed channel count latches a fault and yields no samples
        (``events``/``bad`` record which, ``raw`` what is logged). Written as one loop (no call
        per stream beyond the pull and the guard: this runs in every cycle and pre-ingest call).
        """
        results: dict[str, GuardResult] = {}
        raw: dict[str, Chunk] = {}
        events = self._events_ok.copy()
        bad = self._bad_none.copy()
        for key, src, guard in self._inputs:
            try:
                chunk = src.pull()
            except StreamLostError as exc:
                events[key] = EVENT_LOST
                self.safety.latch(Stop.FAULT, f"stream '{src.name}' ({key}) lost its publisher: {exc}")
                chunk = Chunk.empty(src.n_channels)
            raw[key] = chunk
            try:
                results[key] = guard.check(chunk)
            except ChannelCountError as exc:
                events[key] = EVENT_CHANNELS
                bad[key] = int(np.asarray(chunk.samples).shape[-1]) if np.ndim(chunk.samples) == 2 else -1
                self.safety.latch(Stop.FAULT, str(exc))
                raw[key] = Chunk.empty(src.n_channels)
                results[key] = GuardResult(np.empty((0, src.n_channels)), np.empty(0), 0, 0, 0)
        return results, raw, events, bad

    def _estimate(self, x: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The force source's estimate after consuming EMG rows ``x`` (m, C) stamped ``t`` (m,),
        with the angles aligned to them when there is an angle stream (started)."""
        if self.hold is None:
            return self.force_source.update(x, None)
        return self.force_source.update(x, self.hold.align(t))

    def ingest(self) -> None:
        """Pull, vet and consume what arrived so far, between two cycles (pre-ingest).

        :meth:`run` with ``ingest_s`` calls this every ``ingest_s`` while it waits for the next
        slot, so that the slot's :meth:`step` pulls and estimates only the last few samples:
        the work of a cycle is spread over the time its samples arrive, and the command leaves
        sooner after the deadline. The cycle's outputs are the same as with one pull per
        cycle, bit for bit, because

        * every stream's chunks of the cycle are vetted in order by the same guard (its state
          is the newest accepted timestamp) and logged concatenated, with summed counts and the
          cycle's first input event;
        * the force sources are chunk-invariant (tested for every model: same state after any
          chunking), and EMG rows are consumed here only when their sample-and-hold angle is
          final (timestamp <= the newest angle held: no later angle can be older); the rest
          wait for the next call or the cycle;
        * a fault latched anywhere in the cycle makes the cycle keep the previous force (as one
          pull per cycle does), and an estimator failure here gives NaN as it would there.

        So a recording of a pre-ingested run replays exactly with one pull per cycle.
        """
        pre = self._pre
        if pre is None:
            pre = self._pre = _PreIngest(self._inputs)
        got, raw, events, bad = self._pull_all()
        pre.add(got, raw, events, bad)
        if self.hold is not None:
            self.hold.push(got["angles"])
        if self.held_force is not None:  # the newest force sample, fault or not (as step)
            self.held_force.feed(got["force"])
            return
        if pre.failed or self.safety.latched & _FAULT:
            return
        emg = got["emg"]
        if emg.fresh:
            pre.pending_x.append(emg.samples)
            pre.pending_t.append(emg.timestamps)
        if not pre.pending_t or (self.hold is not None and not self.hold.started):
            return
        x, t = pre.take_pending()
        n = t.shape[0] if self.hold is None else int(np.searchsorted(t, self.hold.newest_t, side="right"))
        if n < t.shape[0]:
            pre.pending_x.append(x[n:])
            pre.pending_t.append(t[n:])
        if n == 0:
            return
        try:
            pre.force = self._estimate(x[:n], t[:n])
        except Exception as exc:  # as in step: a model failure ends in a safe state
            self.safety.latch(Stop.FAULT, f"force estimation failed: {type(exc).__name__}: {exc}")
            pre.failed = True

    def step(self, t_sched_s: float | None = None, late_streak: int = 0, operator_stop: bool | None = None) -> CycleResult:
        """Run one cycle now.

        Parameters
        ----------
        t_sched_s : float, optional
            When the cycle was due (default: now).
        late_streak : int
            Consecutive deadline misses before this cycle (computed by :meth:`run`; replay
            passes the logged value).
        operator_stop : bool, optional
            Override of the stop button (replay); default: :attr:`operator`.
        """
        clock = self.clock
        ts = np.empty(len(STAGES))
        ts[0] = clock.now()
        t_sched = ts[0] if t_sched_s is None else float(t_sched_s)
        state = self.robot.read_state()
        results, raw, events, bad = self._pull_all()
        pre = self._pre
        if pre is None:
            fresh = {key: r.samples.shape[0] > 0 for key, r in results.items()}
        else:  # this cycle's earlier pulls (``ingest``): counts summed; the raw chunks are
            # concatenated for the log after the command is sent (they only go to the recorder)
            self._pre = None
            pre.add(results, raw, events, bad)
            events, bad, fresh = pre.events, pre.bad, pre.fresh
        fault_free = not (self.safety.latched & _FAULT)
        ts[1] = clock.now()

        # --- force estimate
        emg_ok = results["emg"]
        hold = self.hold
        if hold is not None:
            angles_ok = results["angles"]
            if angles_ok.samples.shape[0]:
                hold.push(angles_ok)
        try:
            if self.held_force is not None:
                self.held_force.feed(results["force"])
                force = self.held_force.update(emg_ok.samples, None)
            elif pre is not None and pre.failed:
                force = np.full(3, np.nan)
            elif not fault_free:
                force = self.force_n
            else:
                # the EMG rows still to consume: this pull's, after those pre-ingest held back
                fresh_emg = emg_ok.samples.shape[0] > 0
                rows: tuple[np.ndarray, np.ndarray] | None
                if pre is not None and pre.pending_t:
                    if fresh_emg:
                        pre.pending_x.append(emg_ok.samples)
                        pre.pending_t.append(emg_ok.timestamps)
                    rows = pre.take_pending()
                else:
                    rows = (emg_ok.samples, emg_ok.timestamps) if fresh_emg else None
                if rows is None:  # nothing new now: pre-ingest's newest estimate, else the last one
                    force = pre.force if pre is not None and pre.force is not None else self.force_n
                elif hold is None or hold.started:
                    force = self._estimate(*rows)
                else:
                    self.n_waiting_for_angles += rows[0].shape[0]
                    force = self.force_n
            if not (type(force) is np.ndarray and force.dtype == _F64 and force.shape == (3,)):
                force = np.asarray(force, dtype=np.float64).reshape(-1)
                if force.shape != (3,):
                    raise ValueError(f"force source returned shape {force.shape}, expected (3,)")
        except Exception as exc:  # a model failure must end in a safe state, not a crash
            self.safety.latch(Stop.FAULT, f"force estimation failed: {type(exc).__name__}: {exc}")
            force = np.full(3, np.nan)
        self.force_n = force
        fx, fy, fz = force.tolist()
        finite = math.isfinite(fx) and math.isfinite(fy) and math.isfinite(fz)
        prev = self._prev_force
        if prev is None or not finite:
            dforce = np.zeros(3) if finite else np.full(3, np.nan)
        else:
            dforce = force - prev
        if finite:
            self._prev_force = force.copy()
        ts[2] = clock.now()

        # --- sub-motion and controller
        submotion = self._unknown
        if self.classifier is not None and finite:
            try:
                if self._classify_into is not None and force.flags.c_contiguous:
                    submotion = self._classify_into(force, dforce, self._submotion_buf)
                else:
                    submotion = np.asarray(self.classifier(force, dforce), dtype=np.int64).reshape(3)
            except Exception as exc:
                log.warning("sub-motion classifier failed: %s: %s", type(exc).__name__, exc)
        ts[3] = clock.now()
        if finite:
            try:
                v_req = self.controller.act(force, dforce)
                if not (type(v_req) is np.ndarray and v_req.dtype == _F64 and v_req.shape == (3,)):
                    v_req = np.asarray(v_req, dtype=np.float64).reshape(-1)
                    if v_req.shape != (3,):
                        raise ValueError(f"controller returned shape {v_req.shape}, expected (3,)")
            except Exception as exc:
                self.safety.latch(Stop.FAULT, f"controller failed: {type(exc).__name__}: {exc}")
                v_req = np.zeros(3)
        else:
            v_req = np.zeros(3)
        ts[4] = clock.now()

        # --- safety and robot
        op = self.operator.triggered if operator_stop is None else bool(operator_stop)
        decision = self.safety.decide(
            v_req,
            fresh=fresh,
            force_n=force,
            contact_force_n=state.contact_force_n,
            late_streak=late_streak,
            operator_stop=op,
        )
        ts[5] = clock.now()
        # the button is checked again right before sending: a press during the cycle wins
        if operator_stop is None and not decision.stopped and self.operator.triggered:
            op = True
            self.safety.latch(Stop.OPERATOR, "operator stop")
            decision = SafetyDecision(np.zeros(3), decision.flags | Stop.OPERATOR, True, True)
        if decision.stopped:
            self.robot.stop()
        else:
            self.robot.send_velocity(decision.velocity_m_s)
        ts[6] = clock.now()
        if pre is not None:
            raw = pre.merged_raw()
        if self.sinks:
            for name, value in (("force", force), ("velocity", decision.velocity_m_s)):
                sink = self.sinks.get(name)
                if sink is not None:
                    sink.push(value)

        rec = CycleRecord(
            cycle=self.cycle,
            t_sched_s=t_sched,
            t_stage_s=ts,
            late_streak=int(late_streak),
            operator_stop=op,
            n_received={k: r.n_received for k, r in results.items()} if pre is None else pre.n_received,
            n_accepted={k: r.samples.shape[0] for k, r in results.items()} if pre is None else pre.n_accepted,
            input_event=events,
            bad_width=bad,
            force_n=force.copy(),
            dforce_n=np.asarray(dforce, dtype=np.float64).copy(),
            submotion=submotion.copy(),
            v_request_m_s=v_req.copy(),
            v_command_m_s=np.asarray(decision.velocity_m_s, dtype=np.float64).copy(),
            flags=int(decision.flags),
            robot_t_s=float(state.t_s),
            robot_position_m=np.asarray(state.position_m, dtype=np.float64).reshape(3).copy(),
            robot_contact_n=np.asarray(state.contact_force_n, dtype=np.float64).reshape(3).copy(),
        )
        self.cycle += 1
        self.last = rec
        return CycleResult(rec, raw)

    # ------------------------------------------------------------------ scheduling
    def run(
        self,
        *,
        n_cycles: int | None = None,
        duration_s: float | None = None,
        on_cycle: Callable[[CycleResult], None] | None = None,
        stop_on_operator: bool = True,
        discard_backlog: bool = True,
        realtime_gc: bool = True,
        realtime: RealtimeConfig | None = None,
        ingest_s: float | None = None,
        ingest_lead_s: float = 0.0,
        warm_stages: bool = False,
    ) -> LoopStats:
        """Run cycles on the clock's grid until ``n_cycles``/``duration_s`` or the operator stops.

        Pre-ingest (``ingest_s``): while waiting for the next slot the loop calls :meth:`ingest`
        every ``ingest_s`` (on the grid ``t_next - k * ingest_s``) and, with ``ingest_lead_s``,
        once more ``ingest_lead_s`` before the slot, so the slot's cycle handles only the
        samples of that last stretch and starts with its code and data recently used; outputs
        are unchanged (see :meth:`ingest`). The time these calls take is in
        :attr:`LoopStats.ingest_work`; a call that runs past the slot delays the cycle (its
        start is then late: :attr:`LoopStats.wake_jitter`). None or 0: one pull per cycle.
        ``ingest_s`` is at most half a cycle, ``ingest_lead_s`` in ``[0, ingest_s)``.

        Warm stages (``warm_stages``, with pre-ingest only): after the last pre-ingest call
        before each slot the loop runs the stages after the force estimate on scratch state
        (:class:`_StageWarmer`: the classifier kernel into a scratch buffer, a copy of the
        controller, a scratch safety layer with the same limits), so their code and the
        interpreter's data are in the caches when the slot comes; pre-ingest already does this
        for the input and force stages. Nothing the cycle reads or writes is touched, so outputs
        are unchanged; the time is in :attr:`LoopStats.warm_work`. A warm-up runs only when at
        least its recent cost is left before the slot (else it is counted in
        :attr:`LoopStats.warm_skipped`), so it does not delay the cycle.

        Deadline policy (what the scheduler does; the safety layer decides what to command):
        a cycle whose work (compute, recording, view) ends after its slot ``t_sched + cycle_s``
        is a *deadline miss*; the next cycle starts at once and is told the streak of misses
        (``late_streak``); slots that passed entirely are skipped, not run in a burst, and counted
        in :attr:`LoopStats.skipped_slots`.

        Samples that sources buffered before the run starts (an LSL inlet opened seconds
        earlier) are discarded when ``discard_backlog`` (sources with a ``discard_backlog``
        method), so the first cycle is not a burst of stale data.

        Garbage collection (``realtime_gc``): a pass of Python's cyclic collector over the
        objects of a process that imported torch takes milliseconds (generation 1) to hundreds
        of milliseconds (generation 2), whenever an allocation count triggers it, i.e. inside
        some cycle. Passes are rare (the loop frees almost everything it allocates by reference
        counting) but a generation-2 one misses any deadline. With ``realtime_gc`` the objects
        alive at the start are frozen (``gc.freeze``: never scanned again), automatic collection
        is off during the run, and the young generations are collected by
        :class:`SlackCollector` in a cycle's slack (after its work, only when enough time remains
        before the next slot); the previous state is restored at the end.

        Scheduling (``realtime``): with a :class:`~myocollab.runtime.config.RealtimeConfig` of
        nonzero priority the calling thread runs the cycles on ``SCHED_FIFO`` (pinned and with
        locked memory as configured; :class:`~myocollab.runtime.realtime.realtime_scheduling`)
        and returns to its previous scheduling at the end; what was applied is in
        :attr:`LoopStats.realtime`. A :class:`~myocollab.runtime.clock.PerfClock` that spins
        through more than half of each cycle is refused then (a real-time thread that hardly
        sleeps is throttled by the kernel): use ``PerfClock.for_cycle(cycle_s, realtime=True)``.

        The robot is always stopped when this method returns, whatever the reason (end of
        run, operator, exception).
        """
        if n_cycles is None and duration_s is None:
            raise ValueError("run needs n_cycles or duration_s")
        if duration_s is not None and duration_s <= 0:
            raise ValueError(f"duration_s must be > 0, got {duration_s}")
        if ingest_s is not None and ingest_s != 0 and not 0 < ingest_s <= 0.5 * self.cycle_s:
            raise ValueError(
                f"ingest_s must be 0 (off) or in (0, cycle_s / 2] = (0, {0.5 * self.cycle_s:g}] s, got {ingest_s}"
            )
        if ingest_s and not 0.0 <= ingest_lead_s < ingest_s:
            raise ValueError(f"ingest_lead_s must be in [0, ingest_s) = [0, {ingest_s:g}) s, got {ingest_lead_s}")
        limit = n_cycles if n_cycles is not None else math.inf
        if duration_s is not None:
            limit = min(limit, max(1, int(round(duration_s / self.cycle_s))))
        rt = realtime if realtime is not None else RealtimeConfig()
        if rt.enabled and isinstance(self.clock, PerfClock) and self.clock.spin_s > 0.5 * self.cycle_s:
            raise ValueError(
                f"real-time scheduling with a clock that spins {self.clock.spin_s * 1e3:g} ms of each "
                f"{self.cycle_s * 1e3:g} ms cycle: a SCHED_FIFO thread that hardly sleeps is throttled by the kernel; "
                "use PerfClock.for_cycle(cycle_s, realtime=True)"
            )
        with realtime_scheduling(rt) as status:
            self.stats.realtime = status.to_dict()
            return self._run_cycles(limit, on_cycle, stop_on_operator, discard_backlog, realtime_gc, ingest_s or 0.0,
                                    ingest_lead_s if ingest_s else 0.0, warm_stages and bool(ingest_s))

    def _run_cycles(
        self,
        limit: float,
        on_cycle: Callable[[CycleResult], None] | None,
        stop_on_operator: bool,
        discard_backlog: bool,
        realtime_gc: bool,
        ingest_s: float = 0.0,
        ingest_lead_s: float = 0.0,
        warm_stages: bool = False,
    ) -> LoopStats:
        """The scheduling loop of :meth:`run` (after its checks, inside its scheduling)."""
        stats = self.stats
        clock = self.clock
        warmer = _StageWarmer(self) if warm_stages else None
        collector = SlackCollector(clock) if realtime_gc else None
        if collector is not None:
            collector.start()  # the one full collection (~0.1-0.5 s) before the backlog is dropped
        try:
            if discard_backlog:
                for key, src in self.streams.items():
                    drop = getattr(src, "discard_backlog", None)
                    if drop is not None:
                        try:
                            n = int(drop())
                        except StreamLostError:
                            n = 0  # the first cycle sees it again and latches the fault
                        if n:
                            log.info("%s: discarded %d sample(s) buffered before the start", key, n)
        except BaseException:
            if collector is not None:
                collector.stop()
            raise
        t0 = clock.now()
        slot = 0
        t_next = t0
        late_streak = 0
        done = 0
        try:
            while done < limit:
                if ingest_s:
                    self._ingest_until(t_next, ingest_s, ingest_lead_s)
                    if warmer is not None:
                        warmer.maybe_touch(t_next, stats)
                clock.sleep_until(t_next)
                result = self.step(t_next, late_streak)
                rec = result.record
                stats.add(rec)
                if self.recorder is not None:
                    self.recorder.append(result)
                if on_cycle is not None:
                    on_cycle(result)
                done += 1
                t_end = clock.now()
                stats.cycle_work.add(t_end - rec.t_stage_s[0])
                deadline = t_next + self.cycle_s
                if t_end > deadline:
                    stats.deadline_misses += 1
                    start_late = float(rec.t_stage_s[0]) - t_next
                    if start_late > 0.5 * self.cycle_s:
                        stats.late_start_misses += 1
                    late_streak += 1
                    stats.max_late_streak = max(stats.max_late_streak, late_streak)
                    if stats.deadline_misses <= 5 or stats.deadline_misses % 100 == 0:
                        log.warning(
                            "cycle %d missed its deadline by %.2f ms (started %.2f ms after its slot; %d misses so far)",
                            rec.cycle,
                            (t_end - deadline) * 1e3,
                            start_late * 1e3,
                            stats.deadline_misses,
                        )
                else:
                    late_streak = 0
                slot += 1
                behind = int((t_end - t0) // self.cycle_s) - slot
                if behind > 0:  # whole slots already over: skip them rather than burst
                    stats.skipped_slots += behind
                    slot += behind
                t_next = t0 + slot * self.cycle_s
                if stop_on_operator and rec.operator_stop:
                    log.error("operator stop: ending the run after cycle %d", rec.cycle)
                    break
                if collector is not None:
                    collector.maybe_collect(t_next)
        finally:
            try:
                self.robot.stop()
            finally:
                try:
                    if self.recorder is not None:
                        self.recorder.close()
                finally:
                    if collector is not None:
                        collector.stop()
        return stats

    def _ingest_until(self, t_next: float, ingest_s: float, lead_s: float) -> None:
        """:meth:`ingest` at ``t_next - k * ingest_s`` (k >= 1) before ``t_next - lead_s``, then at
        ``t_next - lead_s`` when ``lead_s`` > 0; times already past are skipped."""
        clock = self.clock
        work = self.stats.ingest_work
        t_last = t_next - lead_s
        k = int((t_next - clock.now()) / ingest_s)
        while k >= 0:
            t_sub = t_next - k * ingest_s
            k -= 1
            if t_sub >= t_last:  # inside the lead (or the slot itself): the lead call, if any, is last
                if lead_s <= 0:
                    return
                t_sub, k = t_last, -1
            if t_sub <= clock.now():
                continue  # late: skip this one
            clock.sleep_until(t_sub)
            t0 = clock.now()
            self.ingest()
            work.add(clock.now() - t0)


class _StageWarmer:
    """Runs the loop's classify, control and safety code on scratch state before a slot
    (``OnlineLoop.run(warm_stages=True)``).

    After a sleep of milliseconds the code and data of a cycle are out of the CPU caches (other
    programs, or the host's other guests, ran on the core): the 3-vector stages then cost 2-4x
    what they cost back to back. :meth:`touch` calls, with the last finite force estimate and a
    zero Delta F,

    * the classifier's allocation-free kernel (``classify_into``) into a buffer of its own;
    * ``act`` of a deep copy of the controller taken when the run starts (a controller with
      state keeps its state: only the copy's changes); none when the copy fails;
    * :meth:`SafetyLayer.decide` of a scratch layer with the same configuration, with fresh
      streams, zero force, contact and request (nothing latches, nothing is logged).

    None of it reads or writes what a cycle uses, so the loop's outputs do not change: the
    force and zero vectors handed over are scratch copies (a callee that writes into its inputs
    writes into those). An error here switches the warmer off with a warning; the run goes on.

    Time (:meth:`maybe_touch`): a warm-up runs only when the time left before the slot is at
    least its cost estimate, the shortest of the last four warm-ups that ran (two run when
    the warmer is made, before the run's first slot), so a warm-up that takes long does not
    push the cycle's start past its slot by more than its own jitter (one preempted warm-up
    does not switch it off).
    Skipped warm-ups are counted in :attr:`LoopStats.warm_skipped`.
    """

    def __init__(self, loop: OnlineLoop) -> None:
        self.loop = loop
        self.zeros = np.zeros(3)
        self.force = np.zeros(3)
        self.dforce = np.zeros(3)
        self.request = np.zeros(3)
        self.contact = np.zeros(3)
        self.submotion = np.empty(3, dtype=np.int64)
        self.fresh = dict.fromkeys(loop.streams, True)
        self.safety = SafetyLayer(loop.safety.config)
        self.controller: object | None
        try:
            self.controller = copy.deepcopy(loop.controller)
        except Exception as exc:  # e.g. an object holding a device handle: warm the rest
            log.info("warm stages: the controller cannot be copied (%s: %s); its code is not warmed", type(exc).__name__, exc)
            self.controller = None
        self.active = True
        self.recent_s: deque[float] = deque(maxlen=4)  # durations of the last warm-ups that ran, s
        clock = loop.clock
        for _ in range(2):  # before the first slot: the cost is known when the slots come
            t0 = clock.now()
            self.touch()
            self.recent_s.append(clock.now() - t0)

    def maybe_touch(self, t_next: float, stats: LoopStats) -> None:
        """:meth:`touch` now if at least its cost estimate is left before ``t_next`` (its
        time into ``stats.warm_work``), else count it in ``stats.warm_skipped``."""
        clock = self.loop.clock
        t0 = clock.now()
        left = t_next - t0
        if left <= 0.0:
            return  # the slot is due (the run's first, or pre-ingest ran late): nothing to warm for
        if left < min(self.recent_s):
            stats.warm_skipped += 1
            return
        self.touch()
        dt = clock.now() - t0
        self.recent_s.append(dt)
        stats.warm_work.add(dt)

    def touch(self) -> None:
        if not self.active:
            return
        loop = self.loop
        f, df, v, z, c = self.force, self.dforce, self.request, self.zeros, self.contact
        if loop._prev_force is not None:
            f[:] = loop._prev_force
        else:
            f.fill(0.0)
        for a in (df, v, z, c):
            a.fill(0.0)
        try:
            classify_into = loop._classify_into  # None when there is no classifier
            if classify_into is not None:
                classify_into(f, df, self.submotion)
            ctrl = self.controller
            if ctrl is not None:
                ctrl.act(f, df)  # type: ignore[attr-defined]
            self.safety.decide(v, fresh=self.fresh, force_n=z, contact_force_n=c, late_streak=0, operator_stop=False)
        except Exception as exc:
            self.active = False
            log.warning("warm stages switched off: %s: %s", type(exc).__name__, exc)


class SlackCollector:
    """Python's cyclic garbage collection moved into the loop's slack time (see :meth:`OnlineLoop.run`).

    :meth:`start` collects once, freezes every live object (``gc.freeze``) and disables the
    automatic collector; :meth:`maybe_collect`, called after a cycle's work, collects the young
    generations when their allocation counts passed the interpreter's thresholds *and* the time
    left before ``t_next`` exceeds the budget of that generation; :meth:`stop` restores the
    automatic collector (if it was on) and unfreezes. A run that never has the slack still
    collects generation 0 once its count is ``force_factor`` times the threshold, so memory stays
    bounded whatever the load.

    Parameters
    ----------
    clock : Clock
        The loop's clock (time left = ``t_next - clock.now()``).
    slack_s : tuple of float
        Time that must remain before the next slot to collect generation 0, 1 and 2, s
        (measured costs after the freeze, at load ~1: ~20 us, ~0.1 ms, ~1 ms).
    force_factor : int
        Generation 0 is collected regardless of the slack at this multiple of its threshold.
    """

    def __init__(self, clock: Clock, slack_s: tuple[float, float, float] = (2e-4, 5e-4, 5e-3), force_factor: int = 50) -> None:
        self.clock = clock
        self.slack_s = slack_s
        self.force_factor = int(force_factor)
        self.thresholds = gc.get_threshold()
        self.collections = [0, 0, 0]
        self._was_enabled = False
        self._active = False

    def start(self) -> None:
        self._was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        self._active = True

    def maybe_collect(self, t_next: float) -> int:
        """Collect if due and affordable before ``t_next``; returns the generation collected or -1."""
        c0, c1, c2 = gc.get_count()
        th0, th1, th2 = self.thresholds
        if c0 < th0 or th0 <= 0:
            return -1
        left = t_next - self.clock.now()
        s0, s1, s2 = self.slack_s
        if left >= s2 and c2 >= th2 and c1 >= th1:
            gen = 2
        elif left >= s1 and c1 >= th1:
            gen = 1
        elif left >= s0 or c0 >= self.force_factor * th0:
            gen = 0
        else:
            return -1
        gc.collect(gen)
        self.collections[gen] += 1
        return gen

    def stop(self) -> None:
        if not self._active:
            return
        self._active = False
        gc.unfreeze()
        if self._was_enabled:
            gc.enable()
