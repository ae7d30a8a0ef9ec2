"""Configuration of the online loop, parsed once at the edge (TOML or JSON file).

Everything the loop needs to know about rates, streams, models, safety and recording lives in
:class:`RuntimeConfig`, a frozen tree of small dataclasses with units in their field names. Each
field is checked when it is built, and file errors name the file and the offending key.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, TypeVar

from myocollab.config import (
    CONTROL_CYCLE_S,
    DEADBAND_DOWN_N,
    EMG_FS_HZ,
    F_STOP_N,
    PHYSICS_STEP_S,
    V_MAX_M_S,
    WATCHDOG_CYCLES,
    SafetyLimits,
)
from myocollab.rig import Rig, RigParticipant, Timing

#: Names used by ``myocollab stream simulate`` and the default configuration.
EMG_STREAM_NAME = "myocollab_emg"
ANGLE_STREAM_NAME = "myocollab_angles"
FORCE_SENSOR_STREAM_NAME = "myocollab_force_sensor"
FORCE_OUT_STREAM_NAME = "myocollab_force_est"
VELOCITY_OUT_STREAM_NAME = "myocollab_velocity_cmd"

#: Deadline-overrun policies understood by the safety layer (see ``docs/runtime.md``).
DEADLINE_POLICIES: tuple[str, ...] = ("stop-after", "ignore")
#: Controller kinds understood by :func:`myocollab.runtime.factory.build_controller`.
CONTROLLER_KINDS: tuple[str, ...] = ("adc", "actor_critic", "zero")
#: Force-source kinds understood by :func:`myocollab.runtime.factory.build_force_source`.
FORCE_KINDS: tuple[str, ...] = ("model", "stream")
#: Robot kinds understood by :func:`myocollab.runtime.factory.build_robot`.
ROBOT_KINDS: tuple[str, ...] = ("kinematic", "mujoco")


@dataclass(frozen=True)
class StreamConfig:
    """Where one input stream is found.

    Attributes
    ----------
    name : str
        LSL stream name to resolve (empty: resolve by ``type`` only).
    type : str
        LSL content type to resolve when ``name`` is empty.
    n_channels : int
        Channel count the loop expects; a stream with another count is refused.
    """

    name: str = EMG_STREAM_NAME
    type: str = "EMG"
    n_channels: int = 6

    def __post_init__(self) -> None:
        if not self.name and not self.type:
            raise ValueError("StreamConfig needs a name or a type to resolve the stream")
        if self.n_channels < 1:
            raise ValueError(f"StreamConfig.n_channels must be >= 1, got {self.n_channels}")


@dataclass(frozen=True)
class LSLConfig:
    """LSL inlets and outlets.

    Attributes
    ----------
    emg : StreamConfig
        EMG inlet (C channels, mV).
    angles : StreamConfig
        Joint-angle inlet (4 channels, degrees).
    force_sensor : StreamConfig
        Force-sensor inlet (N), used only when ``force.kind == "stream"`` (the simulator publishes its
        force-sensor reading).
    resolve_timeout_s : float
        How long to look for each stream before giving up, s.
    force_outlet : str
        Name of the outlet carrying the force estimate (empty: no outlet).
    velocity_outlet : str
        Name of the outlet carrying the commanded velocity (empty: no outlet).
    time_correction_every_s : float
        Period of the clock-offset refresh (``time_correction``), s.
    """

    emg: StreamConfig = field(default_factory=StreamConfig)
    angles: StreamConfig = field(
        default_factory=lambda: StreamConfig(name=ANGLE_STREAM_NAME, type="Angles", n_channels=4)
    )
    force_sensor: StreamConfig = field(
        default_factory=lambda: StreamConfig(name=FORCE_SENSOR_STREAM_NAME, type="Force", n_channels=3)
    )
    resolve_timeout_s: float = 5.0
    force_outlet: str = FORCE_OUT_STREAM_NAME
    velocity_outlet: str = VELOCITY_OUT_STREAM_NAME
    time_correction_every_s: float = 5.0

    def __post_init__(self) -> None:
        if not self.resolve_timeout_s > 0:
            raise ValueError(f"LSLConfig.resolve_timeout_s must be > 0, got {self.resolve_timeout_s}")
        if not self.time_correction_every_s > 0:
            raise ValueError(
                f"LSLConfig.time_correction_every_s must be > 0, got {self.time_correction_every_s}"
            )


def positive_gains(values: Any, what: str) -> tuple[float, ...]:
    """``values`` as a tuple of floats, each finite and > 0 (per-channel electrode gains).

    Raises
    ------
    ValueError
        Naming ``what`` and the first bad channel and value, or when ``values`` are not numbers.
    """
    try:
        gains = tuple(float(v) for v in values)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be a list of numbers, got {values!r}") from exc
    bad = [i for i, g in enumerate(gains) if not (math.isfinite(g) and g > 0)]
    if bad:
        raise ValueError(f"{what} must be finite and > 0; channel {bad[0]} has {gains[bad[0]]!r}")
    return gains


def split_model_paths(text: str, what: str) -> tuple[str, ...]:
    """The paths of a force-model value, ``"A"`` or a seed ensemble ``"A,B,C"`` (blanks around each
    path ignored; empty or blank text: none).

    Raises
    ------
    ValueError
        Naming ``what`` and ``text`` when a member is empty (``"A,,B"``, a trailing comma).
    """
    if not text.strip():
        return ()
    paths = tuple(p.strip() for p in text.split(","))
    if not all(paths):
        raise ValueError(f"{what} has an empty member in {text!r} (a seed ensemble names its models joined by commas, "
                         "'A,B,C')")
    return paths


@dataclass(frozen=True)
class ForceConfig:
    """Where the force estimate comes from.

    Attributes
    ----------
    kind : str
        ``"model"``: a saved force model (``model_path``) run by
        ``force.streaming.StreamingForceEstimator``; ``"stream"``: read a force stream from LSL
        (the simulator's true force; for testing the loop without a trained model).
    model_path : str
        Directory or file given to ``force.io.load_model`` (``kind == "model"``). Several,
        joined by commas (``"A,B,C"``, as ``assembly compare --force-model A,B,C``): a seed
        ensemble, the per-cycle mean of the models' streaming estimates
        (``force.ensemble.MeanForceSource``; an estimated-path deviation of issue 12, not in the
        paper). Blanks around each path are ignored; an empty member is refused. One path is the
        single model. See :attr:`model_paths`.
    session_gains : tuple of float
        Electrode gain per EMG channel of this session against the calibration (session
        re-reference, ``runtime.reference``): each EMG channel is divided by its gain before the
        model. Empty (default): none. ``runtime run --rereference-s S`` measures them at the start
        of the run and stores them here (so the session log replays with them).
    """

    kind: str = "stream"
    model_path: str = ""
    session_gains: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in FORCE_KINDS:
            raise ValueError(f"ForceConfig.kind must be one of {FORCE_KINDS}, got {self.kind!r}")
        gains = positive_gains(self.session_gains, "ForceConfig.session_gains")
        if gains and self.kind != "model":
            raise ValueError("ForceConfig.session_gains needs ForceConfig.kind 'model' (they re-reference the model's EMG)")
        object.__setattr__(self, "session_gains", gains)
        if not isinstance(self.model_path, str):
            raise ValueError("ForceConfig.model_path must be a string (a seed ensemble: the paths joined by commas, "
                             f"'A,B,C'), got {self.model_path!r}")
        paths = split_model_paths(self.model_path, "ForceConfig.model_path")
        if self.kind == "model" and not paths:
            raise ValueError("ForceConfig.model_path must be set when ForceConfig.kind is 'model'")

    @property
    def model_paths(self) -> tuple[str, ...]:
        """The force model paths of :attr:`model_path` in order (one: the single model; several: a
        seed ensemble; none when it is empty)."""
        return split_model_paths(self.model_path, "ForceConfig.model_path")


@dataclass(frozen=True)
class ControllerConfig:
    """Which controller turns (F, dF) into a velocity.

    Attributes
    ----------
    kind : str
        ``"adc"`` (adaptive admittance, the default), ``"actor_critic"`` (a saved
        imitation actor-critic directory in ``path``) or ``"zero"`` (always at rest).
    path : str
        Saved controller directory (``kind == "actor_critic"``).
    adc_kp_min_mm_s_n, adc_kp_max_mm_s_n : float
        ADC gain range (Eq. 28), mm/s per N. The defaults are a hand-set starting point for the
        simulator; fit them to demonstrations with ``AdaptiveAdmittanceController.from_demonstrations``.
    adc_f_min_n, adc_f_max_n : float
        ADC operator force range, N.
    force_max_n, dforce_max_n : float
        Preset maxima of the fuzzy sub-motion classifier (Eq. 22), N and N per cycle; an
        actor-critic checkpoint brings its own and overrides these.
    classify_submotion : bool
        Classify the sub-motion every cycle (logged and shown; the deployed controllers do not
        need it). It is the largest single cost of a cycle without a model (~0.25 ms here, see
        ``docs/results/runtime_bench.md``); switch it off for 1 ms cycles.
    descent_deadband_n : float
        Estimated-path deviation (issue 12, not in the paper; 0 = off, the default): the
        controller sees the force through :class:`~myocollab.control.deadband.DescentDeadband`
        of this lateral radius, N (``assembly compare --descent-deadband N``), on any kind.
    deadband_down_n : float
        The deadband's onset, N: it starts at a downward force of this many N and is full at
        twice it (``--deadband-down``; default 4). Setting it without ``descent_deadband_n`` is
        refused.
    policy_damping : float
        Estimated-path deviation (issue 12, not in the paper; 0 = off, the default), for
        ``kind == "actor_critic"`` only: this many times ADC's derivative term is added to the
        policy's command (:class:`~myocollab.control.damping.DampedController`,
        ``assembly compare --policy-damping S``), inside the deadband. Its ``k_d(F)`` comes from an
        ADC with the ``adc_*`` constants above, the same the ``"adc"`` kind uses: fit them to the
        demonstrations as for ADC (``AdaptiveAdmittanceController.from_demonstrations``; offline
        the damping uses the ADC row's fitted constants). Refused for ``"adc"`` (ADC's command
        already has the term) and ``"zero"``.
    """

    kind: str = "adc"
    path: str = ""
    adc_kp_min_mm_s_n: float = 0.5
    adc_kp_max_mm_s_n: float = 2.0
    adc_f_min_n: float = 1.0
    adc_f_max_n: float = 15.0
    force_max_n: float = 10.0
    dforce_max_n: float = 1.0
    classify_submotion: bool = True
    descent_deadband_n: float = 0.0
    deadband_down_n: float = DEADBAND_DOWN_N
    policy_damping: float = 0.0

    def __post_init__(self) -> None:
        for name in ("adc_kp_min_mm_s_n", "adc_kp_max_mm_s_n", "adc_f_max_n", "force_max_n", "dforce_max_n"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ControllerConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.adc_kp_min_mm_s_n > self.adc_kp_max_mm_s_n:
            raise ValueError("ControllerConfig.adc_kp_min_mm_s_n must be <= adc_kp_max_mm_s_n")
        if not 0 <= self.adc_f_min_n < self.adc_f_max_n:
            raise ValueError("ControllerConfig needs 0 <= adc_f_min_n < adc_f_max_n")
        if self.kind not in CONTROLLER_KINDS:
            raise ValueError(f"ControllerConfig.kind must be one of {CONTROLLER_KINDS}, got {self.kind!r}")
        if self.kind == "actor_critic" and not self.path:
            raise ValueError("ControllerConfig.path must be set when ControllerConfig.kind is 'actor_critic'")
        self._check_deviations()

    def _check_deviations(self) -> None:
        """Validate the estimated-path deviations by their owners' rules (``DescentDeadband``,
        ``damping.is_damping_scale``; imported only when a deviation is on) and store them as floats."""
        for name in ("descent_deadband_n", "deadband_down_n", "policy_damping"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"ControllerConfig.{name} must be a number, got {v!r}")
        if self.descent_deadband_n != 0:
            from myocollab.control.deadband import DescentDeadband

            try:
                DescentDeadband(self.descent_deadband_n)
            except ValueError:
                raise ValueError("ControllerConfig.descent_deadband_n must be 0 (off) or a finite number > 0, "
                                 f"got {self.descent_deadband_n!r}") from None
            try:
                DescentDeadband(1.0, down_n=self.deadband_down_n)
            except ValueError:
                raise ValueError(f"ControllerConfig.deadband_down_n must be a finite number > 0, got {self.deadband_down_n!r}") from None
        elif self.deadband_down_n != DEADBAND_DOWN_N:
            raise ValueError(
                f"ControllerConfig.deadband_down_n (= {self.deadband_down_n!r}) sets the descent deadband's onset: "
                "it needs descent_deadband_n > 0"
            )
        if self.policy_damping != 0:
            from myocollab.control.damping import is_damping_scale

            if not is_damping_scale(self.policy_damping):
                raise ValueError(
                    f"ControllerConfig.policy_damping must be 0 (off) or a finite number > 0, got {self.policy_damping!r}"
                )
            if self.kind != "actor_critic":
                raise ValueError(
                    f"ControllerConfig.policy_damping (= {self.policy_damping!r}) applies to kind 'actor_critic' only, "
                    f"got kind {self.kind!r} (" + ("ADC's command already has the derivative term)" if self.kind == "adc"
                                                   else "it commands rest)")
                )
        for name in ("descent_deadband_n", "deadband_down_n", "policy_damping"):
            object.__setattr__(self, name, float(getattr(self, name)))


@dataclass(frozen=True)
class SafetyConfig:
    """The safety layer's limits and policies.

    Attributes
    ----------
    v_max_m_s : float
        Per-axis velocity clamp, m/s.
    f_stop_n : float
        Estimated or contact force magnitude that stops motion (latched), N.
    watchdog_cycles : int
        Stop when no fresh EMG sample arrived for this many consecutive cycles.
    deadline_policy : str
        ``"stop-after"``: command zero velocity after ``max_consecutive_overruns`` late cycles in a
        row, resume after an on-time cycle; ``"ignore"``: count misses only.
    max_consecutive_overruns : int
        Late cycles in a row tolerated under ``"stop-after"``.
    """

    v_max_m_s: float = V_MAX_M_S
    f_stop_n: float = F_STOP_N
    watchdog_cycles: int = WATCHDOG_CYCLES
    deadline_policy: str = "stop-after"
    max_consecutive_overruns: int = 2

    def __post_init__(self) -> None:
        SafetyLimits(self.v_max_m_s, self.f_stop_n, self.watchdog_cycles)  # validates the three
        if self.v_max_m_s > V_MAX_M_S:
            raise ValueError(
                f"SafetyConfig.v_max_m_s must be <= {V_MAX_M_S} m/s (constraint C1), got {self.v_max_m_s}"
            )
        if self.deadline_policy not in DEADLINE_POLICIES:
            raise ValueError(
                f"SafetyConfig.deadline_policy must be one of {DEADLINE_POLICIES}, got {self.deadline_policy!r}"
            )
        if self.max_consecutive_overruns < 1:
            raise ValueError(
                f"SafetyConfig.max_consecutive_overruns must be >= 1, got {self.max_consecutive_overruns}"
            )

    @property
    def limits(self) -> SafetyLimits:
        """The cross-stage :class:`~myocollab.config.SafetyLimits` view."""
        return SafetyLimits(self.v_max_m_s, self.f_stop_n, self.watchdog_cycles)


@dataclass(frozen=True)
class RecordConfig:
    """Session recording.

    Attributes
    ----------
    path : str
        HDF5 file to write (empty: do not record). ``{time}`` is replaced by a UTC stamp.
    flush_every_cycles : int
        Flush the file every this many cycles (what survives a crash).
    """

    path: str = "runs/runtime/session_{time}.h5"
    flush_every_cycles: int = 20

    def __post_init__(self) -> None:
        if self.flush_every_cycles < 1:
            raise ValueError(f"RecordConfig.flush_every_cycles must be >= 1, got {self.flush_every_cycles}")


@dataclass(frozen=True)
class RobotConfig:
    """The robot the loop drives.

    Attributes
    ----------
    kind : str
        ``"kinematic"`` (an ideal velocity-tracking point, no hardware) or ``"mujoco"``
        (the assembly physics, ``sim.assembly.robot.MujocoRobot``).
    """

    kind: str = "kinematic"

    def __post_init__(self) -> None:
        if self.kind not in ROBOT_KINDS:
            raise ValueError(f"RobotConfig.kind must be one of {ROBOT_KINDS}, got {self.kind!r}")


@dataclass(frozen=True)
class RealtimeConfig:
    """How the loop's thread is scheduled (``[realtime]`` in the runtime configuration; applied by
    :class:`myocollab.runtime.realtime.realtime_scheduling`).

    Attributes
    ----------
    priority : int
        ``SCHED_FIFO`` priority, 1-99; 0 keeps the normal scheduler (the default).
    cpu : int
        Pin the loop's thread to this CPU (0-based); -1 does not pin.
    lock_memory : bool
        ``mlockall(MCL_CURRENT | MCL_FUTURE)`` while real-time (only when ``priority > 0``): no page
        fault mid-cycle, at the price of every mapped page becoming resident (a process that imported
        torch, the force registry and the simulator went from 289 to 806 MB resident here: ``VmRSS``
        of ``/proc/self/status`` before and inside ``realtime_scheduling(RealtimeConfig(priority=10,
        lock_memory=True))``). Off by default: no effect on
        the latencies was measurable on this project's machine (``docs/runtime.md``).
    required : bool
        Fail (:class:`~myocollab.runtime.realtime.RealtimeUnavailable`) instead of warning and running on the normal
        scheduler when the system refuses the priority, the CPU or the memory lock.
    """

    priority: int = 0
    cpu: int = -1
    lock_memory: bool = False
    required: bool = False

    def __post_init__(self) -> None:
        if not 0 <= self.priority <= 99:
            raise ValueError(f"RealtimeConfig.priority must be in 0..99 (0 = normal scheduler), got {self.priority}")
        if self.cpu < -1:
            raise ValueError(f"RealtimeConfig.cpu must be -1 (no pinning) or a CPU index >= 0, got {self.cpu}")

    @property
    def enabled(self) -> bool:
        return self.priority > 0


@dataclass(frozen=True)
class RuntimeConfig:
    """The whole online loop.

    Attributes
    ----------
    cycle_s : float
        Control cycle, s (paper: 0.05; down to 0.001).
    emg_fs_hz : float
        Nominal EMG rate, Hz (the force model's rate).
    lsl, force, controller, safety, record, robot, realtime
        Sub-configurations.
    view_every_cycles : int
        Refresh period of the live terminal view, cycles.
    ingest_s : float
        Pre-ingest interval, s: while waiting for the next cycle the loop pulls and consumes the
        samples that arrived every ``ingest_s`` (``OnlineLoop.run(ingest_s=...)``; same outputs,
        the cycle then handles only its last samples). 0 turns it off; it applies only to
        cycles of at least ``2 * ingest_s`` (:attr:`pre_ingest_s`).
    ingest_lead_s : float
        One more pre-ingest this long before each cycle (0: none), so the cycle handles at
        most this stretch of samples with its code recently used; in ``[0, ingest_s)``.
    warm_stages : bool
        With pre-ingest: after the last pre-ingest call before each cycle, run the classifier,
        a copy of the controller and a scratch safety layer on scratch inputs, so the cycle
        finds their code in the CPU caches (``OnlineLoop.run(warm_stages=...)``; outputs
        unchanged, its CPU time is ``warm_work_ms`` in the run summary; a warm-up that would not
        fit in the time left before the slot is skipped, ``warm_skipped``). Switch it off for a
        controller whose ``act`` draws from a global random state (the copy's calls would shift it).
    """

    cycle_s: float = CONTROL_CYCLE_S
    emg_fs_hz: float = EMG_FS_HZ
    lsl: LSLConfig = field(default_factory=LSLConfig)
    force: ForceConfig = field(default_factory=ForceConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    record: RecordConfig = field(default_factory=RecordConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    realtime: RealtimeConfig = field(default_factory=RealtimeConfig)
    view_every_cycles: int = 5
    ingest_s: float = 0.005
    ingest_lead_s: float = 0.0005
    warm_stages: bool = True

    def __post_init__(self) -> None:
        if not 0.001 - 1e-12 <= self.cycle_s <= 1.0:
            raise ValueError(f"RuntimeConfig.cycle_s must be in [0.001, 1.0] s, got {self.cycle_s}")
        if not self.emg_fs_hz > 0:
            raise ValueError(f"RuntimeConfig.emg_fs_hz must be > 0, got {self.emg_fs_hz}")
        if self.view_every_cycles < 1:
            raise ValueError(f"RuntimeConfig.view_every_cycles must be >= 1, got {self.view_every_cycles}")
        if not 0.0 <= self.ingest_s <= 1.0:
            raise ValueError(f"RuntimeConfig.ingest_s must be in [0, 1] s (0 = off), got {self.ingest_s}")
        if not isinstance(self.warm_stages, bool):
            raise ValueError(f"RuntimeConfig.warm_stages must be true or false, got {self.warm_stages!r}")
        if self.ingest_s and not 0.0 <= self.ingest_lead_s < self.ingest_s:
            raise ValueError(
                f"RuntimeConfig.ingest_lead_s must be in [0, ingest_s) = [0, {self.ingest_s:g}) s, got {self.ingest_lead_s}"
            )

    @property
    def pre_ingest_s(self) -> float:
        """The pre-ingest interval the loop uses: :attr:`ingest_s` when the cycle is at least
        twice as long, else 0 (off; a 1 ms cycle pulls once per cycle)."""
        return self.ingest_s if 0 < self.ingest_s <= 0.5 * self.cycle_s else 0.0

    def run_options(self) -> dict[str, Any]:
        """The scheduling keywords of :meth:`~myocollab.runtime.loop.OnlineLoop.run` this
        configuration sets: ``ingest_s`` (:attr:`pre_ingest_s`), ``ingest_lead_s``, ``warm_stages``."""
        return {"ingest_s": self.pre_ingest_s, "ingest_lead_s": self.ingest_lead_s, "warm_stages": self.warm_stages}

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (JSON-serialisable; sequences as lists, as JSON reads them back), the
        inverse of :func:`config_from_dict`."""
        return json.loads(json.dumps(asdict(self)))  # type: ignore[no-any-return]

    def rig(self, participant: RigParticipant | None = None) -> Rig:
        """The :class:`~myocollab.rig.Rig` of this loop: its cycle, EMG rate and safety limits.

        The physics step is the simulated world's default when it divides the cycle, else the
        cycle itself (a live loop has no physics; the stepped simulated robot advances one
        command per cycle). ``participant`` defaults to ``RigParticipant()``.
        """
        physics = PHYSICS_STEP_S if Timing.nests(self.cycle_s, PHYSICS_STEP_S) else self.cycle_s
        timing = Timing(emg_fs_hz=self.emg_fs_hz, angle_fs_hz=self.emg_fs_hz, control_cycle_s=self.cycle_s,
                        physics_step_s=physics)
        return Rig(timing, self.safety.limits, participant if participant is not None else RigParticipant())


T = TypeVar("T")


def _build(cls: type[T], data: dict[str, Any], where: str) -> T:
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a table, got {type(data).__name__}")
    known = {f.name: f for f in fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; known keys are {sorted(known)}")
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        sub = _SUBTABLES.get((cls.__name__, key))
        if sub is not None:
            kwargs[key] = _build(sub, value, f"{where}.{key}")
        else:
            kwargs[key] = value
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from exc


_SUBTABLES: dict[tuple[str, str], type] = {
    ("RuntimeConfig", "lsl"): LSLConfig,
    ("RuntimeConfig", "force"): ForceConfig,
    ("RuntimeConfig", "controller"): ControllerConfig,
    ("RuntimeConfig", "safety"): SafetyConfig,
    ("RuntimeConfig", "record"): RecordConfig,
    ("RuntimeConfig", "robot"): RobotConfig,
    ("RuntimeConfig", "realtime"): RealtimeConfig,
    ("LSLConfig", "emg"): StreamConfig,
    ("LSLConfig", "angles"): StreamConfig,
    ("LSLConfig", "force_sensor"): StreamConfig,
}


def config_from_dict(data: dict[str, Any], where: str = "config") -> RuntimeConfig:
    """Build a :class:`RuntimeConfig` from a nested dict; errors name the offending key path."""
    return _build(RuntimeConfig, data, where)


def load_config(path: str | Path) -> RuntimeConfig:
    """Read a TOML (``.toml``) or JSON (``.json``) runtime configuration.

    Raises
    ------
    FileNotFoundError
        When ``path`` does not exist.
    ValueError
        On a parse error or an invalid value; the message names the file and the key.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"runtime config not found: {path}")
    text = path.read_text(encoding="utf-8")
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: cannot parse: {exc}") from exc
    return config_from_dict(data, where=str(path))


def config_to_json(cfg: RuntimeConfig) -> str:
    """JSON text of ``cfg`` (stored in every session recording)."""
    assert is_dataclass(cfg)
    return json.dumps(cfg.to_dict(), sort_keys=True)
