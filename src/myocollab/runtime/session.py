"""Assembles a live loop from a configuration: LSL inlets and outlets, pipeline, robot, recorder.

Also installs the operator stop on SIGINT/SIGTERM (:func:`install_signal_stop`) and, when the
terminal is interactive, on the keys ``q``/space (:class:`KeyStop`).
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

from myocollab.config import FORCE_NAMES
from myocollab.rig import Rig, RigMismatch, stored_rig
from myocollab.runtime.clock import Clock, PerfClock
from myocollab.runtime.config import RuntimeConfig, config_to_json, split_model_paths
from myocollab.runtime.factory import Pipeline, build_pipeline, build_robot, force_models
from myocollab.runtime.loop import OnlineLoop, Sink
from myocollab.runtime.recorder import SessionLog, SessionRecorder
from myocollab.runtime.safety import OperatorStop, SafetyLayer
from myocollab.runtime.sources import SampleSource

log = logging.getLogger("myocollab.runtime")


@dataclass
class LiveSession:
    """A ready-to-run loop and what must be closed after it."""

    loop: OnlineLoop
    pipeline: Pipeline
    record_path: Path | None
    closers: list[Callable[[], None]] = field(default_factory=list)

    def close(self) -> None:
        for fn in reversed(self.closers):
            try:
                fn()
            except Exception as exc:  # closing must not mask the run's outcome
                log.warning("closing: %s", exc)
        self.closers.clear()


def resolve_record_path(template: str) -> Path | None:
    """``RecordConfig.path`` with ``{time}`` filled in (None when empty)."""
    if not template:
        return None
    return Path(template.replace("{time}", time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())))


def open_live_session(
    cfg: RuntimeConfig,
    *,
    operator: OperatorStop,
    clock: Clock | None = None,
    record_path: Path | None = None,
    sources: dict[str, SampleSource] | None = None,
    rig: Rig | None = None,
    rereference_s: float = 0.0,
    reference_progress: Callable[[float], None] | None = None,
) -> LiveSession:
    """Resolve the streams (bounded by ``lsl.resolve_timeout_s``) and build the loop.

    Parameters
    ----------
    sources : dict, optional
        Pre-opened sources by key (``emg``, ``angles``, ``force``), instead of LSL (tests).
    rereference_s : float
        > 0: session re-reference (``runtime.reference``). With the robot stopped, the first
        ``rereference_s`` s of the streams are the participant's standard reference movement;
        the gains against the calibration (stored with the model by ``force train
        --rereference-s``) go into ``force.session_gains`` of the run's config (and its session
        log), and the model reads every EMG channel divided by its gain; the loop then starts
        from a reset estimator. ``reference_progress(fraction)`` is called while it records.
    rig : Rig, optional
        The run's rig (default ``cfg.rig()``); it must agree with ``cfg`` (cycle, EMG rate,
        safety limits), the force model's EMG rate and the controller checkpoint's cycle and
        limits, and is stored in the session log (``rig_json``).

    Raises
    ------
    myocollab.runtime.lsl.StreamNotFoundError
        When a stream is not found in time.
    FileNotFoundError
        When a model or controller path does not exist.
    myocollab.rig.RigMismatch
        When the rig, the config, the force model or the checkpoint disagree (both values named).
    """
    clock = clock or PerfClock.for_cycle(cfg.cycle_s, realtime=cfg.realtime.enabled)
    rig = check_config_rig(cfg, rig)
    if rereference_s and cfg.force.kind != "model":
        raise ValueError("--rereference-s needs a force model (force.kind = 'model' or --model): it re-references the model's EMG")
    if rereference_s and cfg.force.session_gains:
        raise ValueError("force.session_gains is set in the config and --rereference-s asks to measure them: choose one")
    pipeline = build_pipeline(cfg)
    check_pipeline_rig(pipeline, rig)
    if rereference_s:
        _require_session_reference(pipeline)
    closers: list[Callable[[], None]] = []
    sinks: dict[str, Sink] = {}
    if sources is None:
        from myocollab.runtime.lsl import LSLSink, open_source

        lc = cfg.lsl
        sources = {}
        wanted = [("emg", lc.emg), ("angles", lc.angles)]
        if cfg.force.kind == "stream":
            wanted.append(("force", lc.force_sensor))
        try:
            for key, sc in wanted:
                src = open_source(sc.name, sc.type, sc.n_channels, lc.resolve_timeout_s, lc.time_correction_every_s)
                sources[key] = src
                closers.append(src.close)
                log.info("opened LSL stream '%s' (%s, %d ch, offset %.3f ms)", src.name, key, src.n_channels, src.offset_s * 1e3)
            check_stream_rate(sources["emg"], rig)
        except BaseException:
            for fn in closers:
                fn()
            raise
        if lc.force_outlet:
            sinks["force"] = LSLSink(lc.force_outlet, "Force", FORCE_NAMES, "N", 1.0 / cfg.cycle_s)
        if lc.velocity_outlet:
            sinks["velocity"] = LSLSink(lc.velocity_outlet, "Velocity", ("vx", "vy", "vz"), "m/s", 1.0 / cfg.cycle_s)
    robot = build_robot(cfg.robot, clock, rig)
    if rereference_s:
        try:
            cfg = _rereference(cfg, pipeline, sources, clock, robot, rereference_s, reference_progress)
        except BaseException:
            for fn in closers:
                fn()
            raise
    recorder = None
    if record_path is not None:
        recorder = SessionRecorder(
            record_path,
            {k: s.n_channels for k, s in sources.items()},
            config_to_json(cfg),
            cfg.cycle_s,
            cfg.record.flush_every_cycles,
            stream_names={k: s.name for k, s in sources.items()},
            rig_json=rig.to_json(),
        )
    loop = OnlineLoop(
        emg=sources["emg"],
        angles=sources.get("angles"),
        force_stream=sources.get("force"),
        force_source=pipeline.force_source,
        controller=pipeline.controller,
        robot=robot,
        clock=clock,
        cycle_s=cfg.cycle_s,
        classifier=pipeline.classifier,
        safety=SafetyLayer(cfg.safety),
        operator=operator,
        sinks=sinks,
        recorder=recorder,
    )
    return LiveSession(loop, pipeline, record_path, closers)


def _model_names(pipeline: Pipeline, n: int) -> tuple[str, ...]:
    """The paths of the pipeline's ``n`` force models (``force_model`` of its description, split
    like ``force.model_path``), or ``member 1``, ... when they are not known."""
    named = split_model_paths(str(pipeline.description.get("force_model", "")), "force.model_path")
    return named if len(named) == n else tuple(f"member {i + 1}" for i in range(n))


def _require_session_reference(pipeline: Pipeline) -> None:
    """Refuse ``--rereference-s`` for a model saved without the calibration's reference statistic,
    and for a seed ensemble whose members do not share one (the same statistic and feature
    settings: one calibration), since one gain per channel then re-references every member."""
    models = force_models(pipeline.force_source)
    names = _model_names(pipeline, len(models))
    if not models or any(getattr(m, "session_reference_", None) is None for m in models):
        bad = next((n for n, m in zip(names, models, strict=True) if getattr(m, "session_reference_", None) is None),
                   pipeline.description.get("force_model", ""))
        raise ValueError(
            f"--rereference-s: the force model {bad!r} was saved without a "
            "session reference; train it with `force train --rereference-s S` (its calibration starts with the "
            "standard reference movement)"
        )
    ref = models[0]
    for name, model in zip(names[1:], models[1:], strict=True):
        if (model.session_reference_.to_dict() != ref.session_reference_.to_dict()
                or model.spec_.feature_config != ref.spec_.feature_config):
            raise ValueError(
                f"--rereference-s: the seed ensemble's member {name!r} has another session reference or other feature "
                f"settings than {names[0]!r}: one set of gains cannot re-reference both; use members trained on one "
                "calibration with one reference movement (or re-reference a single model)"
            )


def _rereference(
    cfg: RuntimeConfig,
    pipeline: Pipeline,
    sources: dict[str, SampleSource],
    clock: Clock,
    robot: Any,
    reference_s: float,
    progress: Callable[[float], None] | None,
) -> RuntimeConfig:
    """The live reference movement (robot stopped), its gains into ``cfg.force.session_gains``
    and a re-referenced, warmed-up force source in ``pipeline``; returns the updated config."""
    from dataclasses import replace

    from myocollab.runtime.reference import ReferencedForceSource, record_reference, reference_gains

    model = force_models(pipeline.force_source)[0]  # a seed ensemble's members share the reference (checked)
    spec = model.spec_
    robot.stop()
    log.info("reference movement: perform the standard movement now (%.0f s); the robot stands still", reference_s)
    rec = record_reference(sources["emg"], sources.get("angles") if spec.n_angles else None, clock, reference_s,
                           cfg.emg_fs_hz, emg_names=spec.emg_names, angle_names=spec.angle_names, progress=progress)
    gains = reference_gains(model, rec, reference_s)
    log.info("session re-reference: gains %s", ", ".join(f"{n} {g:.3f}" for n, g in zip(spec.emg_names, gains, strict=True)))
    pipeline.force_source = ReferencedForceSource(pipeline.force_source, gains)
    return replace(cfg, force=replace(cfg.force, session_gains=tuple(float(g) for g in gains)))


def check_config_rig(cfg: RuntimeConfig, rig: Rig | None) -> Rig:
    """``rig`` checked against ``cfg``'s cycle, EMG rate and safety limits (``cfg.rig()`` when None)."""
    mine = cfg.rig(None if rig is None else rig.participant)
    if rig is None:
        return mine
    rig.check(mine, what="the runtime config", parts=("timing.control_cycle_s", "timing.emg_fs_hz", "limits"))
    return rig


def check_pipeline_rig(pipeline: Pipeline, rig: Rig) -> None:
    """Refuse a force model (every member of a seed ensemble) for another EMG rate, or a controller
    checkpoint for another cycle or limits."""
    models = force_models(pipeline.force_source)
    for name, model in zip(_model_names(pipeline, len(models)), models, strict=True):
        spec = getattr(model, "spec_", None)
        if spec is not None and float(spec.fs_hz) != rig.timing.emg_fs_hz:
            what = f"the force model (seed ensemble member {name!r})" if len(models) > 1 else "the force model"
            raise RigMismatch(
                f"{what} was made for another rig (timing.emg_fs_hz: the force model {float(spec.fs_hz):g} "
                f"vs this rig {rig.timing.emg_fs_hz:g}); refusing to use it"
            )
    agent_rig = getattr(getattr(pipeline.controller, "agent", None), "rig_", None)
    if isinstance(agent_rig, Rig):
        from myocollab.control.actor_critic import CONTROLLER_RIG_FIELDS

        rig.check(agent_rig, what="the controller checkpoint", parts=CONTROLLER_RIG_FIELDS)


def check_stream_rate(source: Any, rig: Rig) -> None:
    """Refuse an EMG stream whose nominal rate (LSL ``nominal_srate``; 0 = irregular, not checked)
    is not the rig's EMG rate (both named): the force model's filters assume that rate."""
    nominal = float(getattr(source, "nominal_srate_hz", 0.0) or 0.0)
    if nominal > 0 and nominal != rig.timing.emg_fs_hz:
        raise RigMismatch(
            f"EMG stream '{getattr(source, 'name', '?')}' is not on this rig (timing.emg_fs_hz: the stream's nominal "
            f"rate {nominal:g} vs this rig {rig.timing.emg_fs_hz:g}); refusing to run"
        )


def session_rig(log: SessionLog) -> Rig:
    """The rig a session log was recorded on (``rig_json``); for a log written before rigs were
    stored, the rig of its stored config (with a ``RigNotice``)."""
    from myocollab.runtime.config import config_from_dict

    what = f"session log {log.path}"
    raw = log.attrs.get("rig_json")
    if raw is None:
        return stored_rig(None, what=what, default=config_from_dict(log.config, where=f"{log.path}:config_json").rig())
    return stored_rig(str(raw), what=what)


def check_session_rig(log: SessionLog, rig: Rig) -> Rig:
    """Refuse a session log recorded on another timing or limits than ``rig`` (both values named); returns its rig."""
    stored = session_rig(log)
    rig.check(stored, what=f"session log {log.path}", parts=("timing", "limits"))
    return stored


def install_signal_stop(operator: OperatorStop) -> Callable[[], None]:
    """SIGINT/SIGTERM press the operator stop; a second signal raises KeyboardInterrupt.

    Returns a function that restores the previous handlers. Only callable from the main thread.
    """
    previous: dict[int, Any] = {}

    def handler(signum: int, frame: FrameType | None) -> None:
        if operator.triggered:
            raise KeyboardInterrupt(f"second signal {signum}")
        operator.trigger(f"signal {signal.Signals(signum).name}")

    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, handler)

    def restore() -> None:
        for sig, h in previous.items():
            signal.signal(sig, h)

    return restore


class KeyStop:
    """Presses the operator stop when ``q``, ``s`` or space is typed (interactive terminals only)."""

    KEYS = ("q", "s", " ")

    def __init__(self, operator: OperatorStop) -> None:
        self.operator = operator
        self._thread: threading.Thread | None = None
        self._done = threading.Event()
        self._old: Any = None

    def start(self) -> bool:
        """Start listening; False when stdin is not a terminal."""
        if not sys.stdin.isatty():
            return False
        import termios
        import tty

        fd = sys.stdin.fileno()
        self._old = termios.tcgetattr(fd)
        tty.setcbreak(fd)

        def listen() -> None:
            import select

            while not self._done.is_set():
                ready, _, _ = select.select([fd], [], [], 0.1)
                if ready:
                    ch = os.read(fd, 1).decode(errors="ignore").lower()
                    if ch in self.KEYS:
                        self.operator.trigger(f"key {ch!r}")

        self._thread = threading.Thread(target=listen, name="myocollab-keystop", daemon=True)
        self._thread.start()
        return True

    def stop(self) -> None:
        self._done.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._old is not None:
            import termios

            termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, self._old)
            self._old = None
